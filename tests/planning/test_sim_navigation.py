"""The full stack on the simulator: particle-filter localization, costmap from rendered depth,
A*, DWA, on ``sim.SimRobot`` (wheel-odometry noise on). Ground truth is read only to judge."""

import math

import numpy as np
import pytest

from mapping.localization import LocalizationParams, ParticleFilter
from planning.astar import GlobalPlanner
from planning.costmap import Costmap
from planning.navigator import NavGoal, Navigator, NavigatorParams, NavState
from semnav.clock import NS_PER_S, SimClock
from semnav.geometry import Pose2D
from semnav.telemetry import MemoryTelemetry
from sim import SimConfig, SimRobot
from sim.camera import CameraConfig
from sim.gazebo import import_gazebo_world
from sim.world import load_world


@pytest.fixture(scope="module")
def small_house(shared_dir, tmp_path_factory):
    src = shared_dir / "worlds/aws-small-house"
    out = tmp_path_factory.mktemp("worlds") / "small_house"
    import_gazebo_world(src / "worlds/small_house.world", src / "models", out)
    return load_world(out)


def drive(world, start: Pose2D | None, goal: NavGoal, max_s: float, seed: int = 0):
    clock = SimClock()
    cfg = SimConfig(camera=CameraConfig(width=320, height=240), speaker_audio=False)
    robot = SimRobot(world, clock, np.random.default_rng(seed), cfg, start_pose=start)
    grid = world.occupancy_grid(resolution_m=0.05)
    start_pose = robot.ground_truth.pose  # the initial pose a person gives AMCL
    pf = ParticleFilter(grid, np.random.default_rng(seed + 1), LocalizationParams(), initial_pose=start_pose,
                        initial_std=(0.05, 0.05, 0.02))
    tel = MemoryTelemetry()
    nav = Navigator(robot, grid, tel, clock, NavigatorParams(), localizer=pf)
    nav.start(goal)
    fb = nav.poll()
    worst_err = 0.0
    for _ in range(int(max_s * 20)):
        clock.advance_ns(NS_PER_S // 20)
        robot.update(clock.now_ns())
        fb = nav.poll()
        gt = robot.ground_truth.pose
        worst_err = max(worst_err, math.hypot(fb.pose.x_m - gt.x_m, fb.pose.y_m - gt.y_m))
        if fb.done:
            break
    return fb, robot, nav, tel, worst_err


@pytest.mark.slow
def test_small_house_drive_through_the_doorway_without_collision(small_house):
    # from the living room, through the opening in the wall at x = -2.5 (y -2.78 .. 0.58), to the left room
    goal = Pose2D(-6.0, -1.0, math.pi)
    fb, robot, nav, tel, worst_err = drive(small_house, None, NavGoal(pose=goal), 90.0)
    gt = robot.ground_truth
    assert fb.state is NavState.SUCCEEDED, fb.message
    assert gt.collision_count == 0
    # the controller stops within its tolerance of the goal by the pose estimate; the true pose
    # is off by that plus the localization error
    tolerance = nav.controller.params.xy_goal_tolerance_m
    assert fb.pose.distance_to(goal) <= tolerance + 0.01
    assert gt.pose.distance_to(fb.pose) <= 0.08  # particle filter after ~10 m (median 0.03 m in bench_localization)
    traj = np.array([(x, y) for _, x, y, _ in gt.trajectory])
    crossing = traj[np.argmin(np.abs(traj[:, 0] + 2.5))]
    assert -2.78 < crossing[1] < 0.58
    assert worst_err < 0.15
    assert tel.on("/plan") and tel.on("/costmap") and tel.on("/tf")


@pytest.mark.slow
def test_apartment_drive_through_a_one_metre_door_to_the_bed():
    world = load_world("apartment")
    # living room -> bedroom through the 1.0 m door at y = 4, x 2.0 .. 3.0; target: the bed (an object)
    bed = world.objects_of("bed")[0]
    bx, by = bed.position_2d
    fb, robot, nav, _, _ = drive(world, Pose2D(2.0, 2.0, 0.0), NavGoal(target_xy=(bx, by), approach_radius_m=1.6),
                                 90.0)
    gt = robot.ground_truth
    assert fb.state is NavState.SUCCEEDED, fb.message
    assert gt.collision_count == 0
    assert gt.pose.distance_to(nav.goal) <= 0.10
    traj = np.array([(x, y) for _, x, y, _ in gt.trajectory])
    crossing = traj[np.argmin(np.abs(traj[:, 1] - 4.0))]
    assert 2.0 < crossing[0] < 3.0 and traj[-1, 1] > 4.2
    p = gt.pose
    facing = math.atan2(by - p.y_m, bx - p.x_m)
    assert abs(math.remainder(p.yaw_rad - facing, 2 * math.pi)) < 0.25


@pytest.mark.slow
def test_small_house_blocked_passage_is_seen_and_driven_around(small_house):
    """The map is the house as it was; in the simulated house a box now blocks the shortest way to the
    goal (the passage west of the big furniture block, between the wall at x = -2.5 and the block).
    The robot must see it with the rendered depth, replan and go round the east side. (Recovery
    itself is exercised on the simulator-free corridor test in test_navigator.py.)"""
    from sim.spec import PartSpec
    from sim.world import World

    grid = small_house.occupancy_grid(resolution_m=0.05)
    box = PartSpec(name="dropped_box", box=(1.9, 0.3, 0.8), pose=(-1.5, -2.9, 0.4, 0.0, 0.0, 0.0), color=(200, 60, 40))
    world = World.from_spec(small_house.spec.model_copy(update={"static": [*small_house.spec.static, box]}),
                            small_house.root)
    goal = Pose2D(0.5, -4.3, 0.0)
    first = GlobalPlanner().plan(Costmap(grid), small_house.spawn_pose, goal=goal)
    assert first.ok and first.path[:, 0].min() < -1.0 and first.path[:, 0].max() < 1.0  # planned west
    clock = SimClock()
    cfg = SimConfig(camera=CameraConfig(width=320, height=240), speaker_audio=False)
    robot = SimRobot(world, clock, np.random.default_rng(5), cfg)
    pf = ParticleFilter(grid, np.random.default_rng(6), LocalizationParams(), initial_pose=robot.ground_truth.pose,
                        initial_std=(0.05, 0.05, 0.02))
    nav = Navigator(robot, grid, None, clock, NavigatorParams(), localizer=pf)
    nav.start(NavGoal(pose=goal))
    fb = nav.poll()
    for _ in range(90 * 20):
        clock.advance_ns(NS_PER_S // 20)
        robot.update(clock.now_ns())
        fb = nav.poll()
        if fb.done:
            break
    gt = robot.ground_truth
    assert fb.succeeded, fb.message
    assert gt.collision_count == 0
    assert gt.pose.distance_to(goal) <= 0.10
    traj = np.array([(x, y) for _, x, y, _ in gt.trajectory])
    assert traj[:, 0].max() > 2.0  # it went round the block on the east side
    marked = np.argwhere(nav.costmap.obstacle_layer)
    mx, my = grid.grid_to_world(marked[:, 0], marked[:, 1])
    assert ((np.abs(my + 2.9) < 0.3) & (mx > -2.3) & (mx < -0.7)).sum() >= 5  # the box is in the obstacle layer
