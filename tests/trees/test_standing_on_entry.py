"""The mission when D puts the object where the robot stands: it cannot be there, so try the next entry."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from py_trees.common import Status

from mapping.semantic import MapObservation

LIVING_ROOM = (3.0, 1.9, 0.0)  # in the living room, facing the coffee table


def test_an_entry_under_the_robot_is_forgotten_and_the_next_one_is_reached(mission: Any) -> None:
    m = mission("Hi robot, can you take me to the dining table?", LIVING_ROOM)
    table = m.services.get("semantic_map")
    real = table.query("dining table")
    for k in range(real.n_observations):  # a false "table" in the free floor where the robot stands
        table.update([MapObservation("dining table", 0.9, np.array([LIVING_ROOM[0], LIVING_ROOM[1], 0.3]))],
                     stamp_ns=k)
    status = m.run(120.0)
    assert status == Status.SUCCESS, m.history[-1]
    rejected = m.first("verify_object", "FAILURE")
    retried = m.first("next candidate", "SUCCESS")
    assert None not in (rejected, retried) and rejected <= retried
    assert "I am standing where D has the dining table" in m.history[rejected]["verify_object"][1]
    assert all(math.dist(e.xy, LIVING_ROOM[:2]) > 0.3 for e in table.entries("dining table", include_tentative=True))
    assert m.said()[-2:] == ["That was not it. I know another dining table, please follow me.",
                             "Here is the dining table."]
    assert m.robot.ground_truth.collision_count == 0
