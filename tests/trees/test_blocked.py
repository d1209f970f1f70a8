"""A corridor blocked mid-route: navigation fails, the recovery subtree runs, and the robot still arrives."""

from __future__ import annotations

from typing import Any

from py_trees.common import Status

from evaluation.ground_truth import GroundTruthSpace, goal_of_object, ground_truth_grid
from sim.collision import CollisionField
from sim.spec import PartSpec
from sim.world import World
from tests.trees.conftest import TREES

LIVING_ROOM = (3.0, 1.9, 0.0)

# the navigation part of the mission, sent to the dining table as look_up_object would
NAVIGATE = TREES / "navigate.yaml"


def _with_door_blocked(world: World) -> World:
    """The apartment with a crate closing the living-room/kitchen door (the tour's map has no crate)."""
    crate = PartSpec(name="crate", box=(0.4, 1.2, 0.8), pose=(6.0, 2.0, 0.4, 0.0, 0.0, 0.0), color=(160, 120, 60))
    spec = world.spec.model_copy(update={"static": [*world.spec.static, crate]})
    return World.from_spec(spec, world.root)


def _open_door(robot: Any, world: World) -> None:
    """Someone takes the crate away (the simulator has no moving obstacles, so swap its world)."""
    d = robot.config.drive
    robot.world = world
    robot._field = CollisionField(world, d.ground_clearance_m, d.height_m)
    robot._renderer = None


def test_blocked_door_triggers_recovery_and_still_arrives(mission: Any, apartment: World) -> None:
    table = next(o for o in apartment.objects if o.name == "dining_table")  # the kitchen table, behind the door
    m = mission(None, LIVING_ROOM, world=_with_door_blocked(apartment), tree=NAVIGATE,
                blackboard={"target_label": "dining table", "object_xy": list(table.position_2d)})
    status = m.run(90.0, until=lambda mm: mm.node("round-robin").status == Status.RUNNING)
    assert status == Status.RUNNING, m.history[-1]
    failed = m.first("drive", "FAILURE")
    assert failed is not None and m.bb("nav_failure") in ("planning", "stuck", "controller")
    assert m.node("clear_costmap").status == Status.SUCCESS  # the recovery subtree is running
    _open_door(m.robot, apartment)
    status = m.run(150.0)
    assert status == Status.SUCCESS, m.history[-1]
    assert m.bb("recoveries") >= 1
    assert m.first("drive", "SUCCESS") > failed
    space = GroundTruthSpace(ground_truth_grid(apartment), 0.26)
    end = m.robot.ground_truth.pose
    assert goal_of_object(space, table).distance_m(end.x_m, end.y_m) < 0.5
    assert m.robot.ground_truth.collision_count == 0
