"""The local controller where it used to freeze: inside the inscribed radius, at the goal, in narrow bends."""

import math

import numpy as np
import pytest

from mapping.grid import OccupancyGrid
from planning.costmap import INSCRIBED, Costmap, CostmapParams
from planning.dwa import ControlStatus, DWAController, DWAParams
from planning.navigator import NavGoal, Navigator, NavigatorParams, NavState
from semnav.clock import SimClock
from semnav.geometry import Pose2D
from tests.planning.nav_kinematic import KinematicRobot, run

RES = 0.05
CM = CostmapParams(inscribed_radius_m=0.30, inflation_radius_m=0.55)


def _room() -> OccupancyGrid:
    data = np.zeros((80, 120), np.int8)
    data[:2, :] = data[-2:, :] = 100
    data[:, :2] = data[:, -2:] = 100
    return OccupancyGrid(data, RES)


def _straight_path(y: float, x0: float, x1: float) -> np.ndarray:
    xs = np.arange(x0, x1, 0.05)
    return np.column_stack([xs, np.full_like(xs, y), np.zeros_like(xs)])


def test_inside_the_inscribed_radius_it_drives_out_instead_of_freezing():
    cm = Costmap(_room(), CM)
    pose = Pose2D(2.0, 0.33, 0.3)  # 0.25 m from the wall's cells: inside the 0.30 m inscribed radius
    assert cm.cost_at(pose.x_m, pose.y_m) >= INSCRIBED
    ctl = DWAController(DWAParams(track_when_stalled=False))
    ctl.set_path(_straight_path(1.0, 2.0, 5.0), Pose2D(5.0, 1.0, 0.0))
    cmd = ctl.compute(pose, 0.0, 0.0, cm)
    assert cmd.status is ControlStatus.DRIVING and cmd.v_mps > 0.0, cmd
    # what it chose never comes nearer the wall than the robot is now
    from planning.dwa import rollout

    traj = rollout(pose, np.array([cmd.v_mps]), np.array([cmd.w_radps]), 1.5, 0.1)[0]
    now = cm.clearances_at(np.array([pose.x_m]), np.array([pose.y_m]))[0]
    assert cm.clearances_at(traj[:, 0], traj[:, 1]).min() >= now - 1e-9


@pytest.mark.parametrize("stateful", [True, False])
def test_goal_checker_is_stateful_so_localization_jitter_does_not_restart_driving(stateful):
    cm = Costmap(_room(), CM)
    goal = Pose2D(3.0, 2.0, math.pi / 2)
    ctl = DWAController(DWAParams(stateful_goal_check=stateful))
    ctl.set_path(_straight_path(2.0, 1.0, 3.0), goal)
    at = ctl.compute(Pose2D(2.95, 2.0, 0.0), 0.0, 0.0, cm)   # within xy tolerance: turn to the goal heading
    assert at.status is ControlStatus.ROTATING and at.v_mps == 0.0
    jitter = ctl.compute(Pose2D(2.88, 2.02, 0.6), 0.0, 0.0, cm)  # the estimate jumps 0.12 m away
    assert jitter.v_mps == 0.0
    if stateful:  # still turning to the goal heading (counter-clockwise)
        assert jitter.status is ControlStatus.ROTATING and jitter.w_radps > 0.0
    else:  # turning back to face the goal point (clockwise), to drive there again
        assert jitter.w_radps < 0.0


def _narrow_bend() -> OccupancyGrid:
    """An L-shaped corridor 0.70 m wide (free width): 4 m east, then 2.5 m north."""
    data = np.full((100, 120), 100, np.int8)
    data[round(1.0 / RES):round(1.7 / RES), round(0.5 / RES):round(4.7 / RES)] = 0
    data[round(1.0 / RES):round(4.5 / RES), round(4.0 / RES):round(4.7 / RES)] = 0
    return OccupancyGrid(data, RES)


@pytest.mark.parametrize("track", [True, False])
def test_turns_through_a_narrow_bend_without_collision(track):
    world = _narrow_bend()
    clock = SimClock()
    start = Pose2D(0.9, 1.35, 0.0)
    robot = KinematicRobot(world, clock, start, radius_m=0.26)
    params = NavigatorParams(odom_in_map=(start.x_m, start.y_m, start.yaw_rad),
                             controller=DWAParams(track_when_stalled=track))
    nav = Navigator(robot, world, None, clock, params)
    goal = Pose2D(4.35, 4.0, math.pi / 2)
    nav.start(NavGoal(pose=goal))
    fb = run(nav, robot, clock, 60.0)
    assert robot.collisions == 0
    if track:
        assert fb.state is NavState.SUCCEEDED, fb.message
        assert robot.pose.distance_to(goal) <= 0.10
    else:  # sampling alone cannot follow the bend
        assert fb.state is NavState.FAILED, fb.message


@pytest.mark.parametrize("period_s", [0.05, 0.1, 0.2])
def test_the_dynamic_window_spans_the_callers_control_period(period_s):
    """Called every 0.1 s (the tree's 10 Hz), the robot may gain acc * 0.1 per step, not acc * 0.05."""
    cm = Costmap(_room(), CM)
    ctl = DWAController(DWAParams(track_when_stalled=False))
    ctl.set_path(_straight_path(2.0, 1.0, 5.0), Pose2D(5.0, 2.0, 0.0))
    cmd = ctl.compute(Pose2D(1.0, 2.0, 0.0), 0.0, 0.0, cm, period_s=period_s)
    assert cmd.status is ControlStatus.DRIVING
    assert cmd.v_mps == pytest.approx(ctl.params.acc_v_mps2 * period_s, abs=1e-9)
    assert ctl.params.control_period_s == period_s
    again = ctl.compute(Pose2D(1.0, 2.0, 0.0), 0.0, 0.0, cm)  # no period given: the last one holds
    assert again.v_mps == pytest.approx(cmd.v_mps)
    ctl.use_period(5.0)  # a pause, not a rate: clamped
    assert ctl.params.control_period_s == 0.25
