"""The mission when D's nearest entry of the label is wrong: look on arrival, forget it, try the next one."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from py_trees.common import Status

from evaluation.ground_truth import GroundTruthSpace, goal_of_object, ground_truth_grid
from mapping.semantic import MapObservation

WEST_ROOM = (1.5, 2.2, math.pi)  # living room, facing its west wall
FALSE_TV = (0.05, 2.2)  # bare wall between the bookshelf and the clock: no tv there (D says at 0.4 m)


def test_a_wrong_entry_is_forgotten_on_arrival_and_the_next_one_is_reached(mission: Any, apartment: Any) -> None:
    # "television", not "tv": whisper's reading of espeak's short "the tv" depends on the CPU ("nothing, wee"
    # then a repeat on one, "the team we" -> bus on another); this test is about D's candidates, not speech
    m = mission("Hi robot, can you take me to the television?", WEST_ROOM)
    table = m.services.get("semantic_map")
    true_tv = table.query("tv")
    for k in range(true_tv.n_observations // 2):  # a false detection seen half as often, nearer to the robot
        table.update([MapObservation("tv", 0.9, np.array([*FALSE_TV, 0.4]))], stamp_ns=k)
    false_id = next(e.id for e in table.entries("tv") if math.dist(e.xy, FALSE_TV) < 0.1)
    status = m.run(150.0)
    assert status == Status.SUCCESS, m.history[-1]
    found = m.first("look_up_object", "SUCCESS")
    assert "(0.05, 2.20)" in m.history[found]["look_up_object"][1]  # the nearer, wrong one first
    rejected = m.first("verify_object", "FAILURE")
    retried = m.first("next candidate", "SUCCESS")
    confirmed = m.first("verify_object", "SUCCESS")
    assert None not in (rejected, retried, confirmed) and found < rejected <= retried < confirmed
    assert f"forgot entry #{false_id}" in m.history[rejected]["verify_object"][1]
    assert f"({true_tv.xy[0]:.2f}, {true_tv.xy[1]:.2f})" in m.history[retried]["next candidate"][1]
    assert all(math.dist(e.xy, FALSE_TV) > 0.5 for e in table.entries("tv", include_tentative=True))
    # the real tv stands above the camera's view at its goal pose: nothing contradicts D there
    assert "not in view from here" in m.history[confirmed]["verify_object"][1]
    assert m.said()[-3:] == ["Found it! Please follow me.", "That was not it. I know another tv, please follow me.",
                             "Here is the tv."]
    space = GroundTruthSpace(ground_truth_grid(apartment), 0.26)
    end = m.robot.ground_truth.pose
    assert min(goal_of_object(space, t).distance_m(end.x_m, end.y_m) for t in apartment.objects_of("tv")) < 0.5
    assert m.robot.ground_truth.collision_count == 0

