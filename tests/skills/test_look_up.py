"""``look_up_object`` with several objects of the label: the nearest reachable one, by the navigator's path."""

from __future__ import annotations

import numpy as np
import py_trees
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


def _look_up(nearest: bool) -> list[float]:
    grid = _two_rooms()
    clock = SimClock()
    start = Pose2D(3.5, 0.5, 0.0)  # bottom right of the left room, next to the wall
    services = Services(clock=clock)
    nav = Navigator(KinematicRobot(grid, clock, start), grid, None, clock,
                    NavigatorParams(odom_in_map=(start.x_m, start.y_m, start.yaw_rad)))
    table = SemanticMap(SemanticMapParams(min_observations=2))
    # plant A across the wall (1.2 m away as the crow flies, ~7 m by the door), seen more often;
    # plant B in the robot's room, 3 m away
    a = MapObservation("potted plant", 0.9, np.array([4.7, 0.5, 0.4]))
    b = MapObservation("potted plant", 0.6, np.array([0.5, 2.0, 0.4]))
    for k in range(6):
        table.update([a, b] if k < 2 else [a], stamp_ns=k)
    services.provide("semantic_map", table)
    services.provide("navigator", nav)
    py_trees.blackboard.Blackboard.set("/target_label", "potted plant")
    skill = LookUpObject("look up", LookUpObject.Params(nearest=nearest))
    skill.setup(services=services)
    skill.tick_once()
    assert skill.status == Status.SUCCESS, skill.feedback_message
    return py_trees.blackboard.Blackboard.get("/object_xy")


def test_of_several_objects_the_nearest_reachable_is_looked_up():
    assert _look_up(nearest=True) == [0.5, 2.0]
    assert _look_up(nearest=False) == [4.7, 0.5]  # the most confident one, behind the wall
