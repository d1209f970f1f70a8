"""``look_up_object`` with several objects of the label: the nearest reachable one, by the navigator's path;
weakly supported entries and rejected candidates are skipped."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from mapping.grid import OccupancyGrid
from mapping.semantic import MapObservation, SemanticMap, SemanticMapParams
from orchestrator.services import Services
from planning.navigator import Navigator, NavigatorParams
from semnav.clock import SimClock
from semnav.geometry import Pose2D
from skills.semantic import LookUpObject
from tests.planning.nav_kinematic import KinematicRobot


def _two_rooms() -> OccupancyGrid:
    """Two 4 x 4 m rooms joined by a door at the top of the wall between them."""
    data = np.zeros((80, 170), np.int8)
    data[:2, :] = data[-2:, :] = 100
    data[:, :2] = data[:, -2:] = 100
    data[:, 84:86] = 100
    data[60:78, 84:86] = 0  # door from y = 3.0 to 3.9
    return OccupancyGrid(data, 0.05)


def _services(entries: list[tuple[float, float, int]]) -> Services:
    """The two rooms, the robot at (3.5, 0.5), and D holding potted plants at (x, y) seen n times each."""
    grid = _two_rooms()
    clock = SimClock()
    start = Pose2D(3.5, 0.5, 0.0)  # bottom right of the left room, next to the wall
    services = Services(clock=clock)
    nav = Navigator(KinematicRobot(grid, clock, start), grid, None, clock,
                    NavigatorParams(odom_in_map=(start.x_m, start.y_m, start.yaw_rad)))
    table = SemanticMap(SemanticMapParams(min_observations=2))
    for k in range(max(n for _, _, n in entries)):
        table.update([MapObservation("potted plant", 0.9 if n > 2 else 0.6, np.array([x, y, 0.4]))
                      for x, y, n in entries if k < n], stamp_ns=k)
    services.provide("semantic_map", table)
    services.provide("navigator", nav)
    py_trees.blackboard.Blackboard.set("/target_label", "potted plant")
    return services


def _run(services: Services, **params: object) -> LookUpObject:
    skill = LookUpObject("look up", LookUpObject.Params(**params))
    skill.setup(services=services)
    skill.tick_once()
    return skill


def _look_up(nearest: bool) -> list[float]:
    # plant A across the wall (1.2 m away as the crow flies, ~7 m by the door), seen 6 times;
    # plant B in the robot's room, 3 m away, seen twice
    skill = _run(_services([(4.7, 0.5, 6), (0.5, 2.0, 2)]), nearest=nearest, min_relative_observations=0.0)
    assert skill.status == Status.SUCCESS, skill.feedback_message
    return py_trees.blackboard.Blackboard.get("/object_xy")


def test_of_several_objects_the_nearest_reachable_is_looked_up():
    assert _look_up(nearest=True) == [0.5, 2.0]
    assert _look_up(nearest=False) == [4.7, 0.5]  # the most confident one, behind the wall


def test_an_entry_seen_far_less_often_than_the_best_is_not_a_candidate():
    services = _services([(4.7, 0.5, 20), (0.5, 2.0, 4)])  # B: 4 views against A's 20
    assert _run(services).status == Status.SUCCESS  # default: at least 1/4 of the most-seen
    assert py_trees.blackboard.Blackboard.get("/object_xy") == pytest.approx([4.7, 0.5])
    _run(services, min_relative_observations=0.2)
    assert py_trees.blackboard.Blackboard.get("/object_xy") == [0.5, 2.0]


def test_the_next_candidate_skips_the_rejected_ones_and_fails_when_none_is_left():
    services = _services([(4.7, 0.5, 6), (0.5, 2.0, 6)])
    assert _run(services).status == Status.SUCCESS
    assert py_trees.blackboard.Blackboard.get("/object_xy") == [0.5, 2.0]  # the nearer one first
    py_trees.blackboard.Blackboard.set("/rejected_xy", [])
    nxt = _run(services, reject_current=True)
    assert nxt.status == Status.SUCCESS, nxt.feedback_message
    assert py_trees.blackboard.Blackboard.get("/object_xy") == pytest.approx([4.7, 0.5])
    assert py_trees.blackboard.Blackboard.get("/rejected_xy") == [[0.5, 2.0]]
    assert "1 rejected" in nxt.feedback_message
    last = _run(services, reject_current=True)
    assert last.status == Status.FAILURE and "no other 'potted plant'" in last.feedback_message
    assert py_trees.blackboard.Blackboard.get("/object_xy") is None
    assert py_trees.blackboard.Blackboard.get("/object_found") is False
    assert np.allclose(py_trees.blackboard.Blackboard.get("/rejected_xy"), [[0.5, 2.0], [4.7, 0.5]])


def test_the_next_candidate_stops_after_max_tried_rejections():
    services = _services([(4.7, 0.5, 6), (0.5, 2.0, 6), (2.0, 3.5, 6)])
    assert _run(services).status == Status.SUCCESS
    py_trees.blackboard.Blackboard.set("/rejected_xy", [])
    assert _run(services, reject_current=True, max_tried=2).status == Status.SUCCESS  # 1 rejected: one more
    stop = _run(services, reject_current=True, max_tried=2)  # 2 rejected although D has a third
    assert stop.status == Status.FAILURE and "tried 2 'potted plant' entries" in stop.feedback_message
    assert py_trees.blackboard.Blackboard.get("/object_found") is False
    assert py_trees.blackboard.Blackboard.get("/object_xy") is None
