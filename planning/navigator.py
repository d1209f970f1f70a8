"""The navigation facade the skills call: ``start(goal)``, ``poll()``, ``cancel()``.

One :meth:`Navigator.poll` is one control step and never blocks: it reads odometry and
the newest depth frame, updates localization (when a localizer is given) and the
costmap's obstacle layer, replans when due (every ``replan_period_s``, like Nav2's
default 1 Hz, and at once when the path ahead becomes blocked), runs the DWA
controller, sends the velocity, checks progress and publishes ``/plan``, ``/costmap``,
``/robot/pose`` and ``/tf``.

It does not run recoveries by itself: when it fails (no path, stuck, no safe
trajectory) it stops the robot and reports the reason; the behaviour tree
(``trees/navigate.yaml``) runs the recoveries (:meth:`Navigator.recovery`) and starts it
again, which replans. Nav2's default tree works the same way.

Frames: the pose in ``map`` is ``T_map_odom ∘ odometry``; ``T_map_odom`` comes from the
localizer, or is fixed (``NavigatorParams.odom_in_map``, identity by default: a map made
by a mapping tour from the same start).
"""

from __future__ import annotations

import enum
import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from mapping import raycast
from mapping.grid import OccupancyGrid
from mapping.localization import LocalizationParams, ParticleFilter
from planning.astar import GlobalPlanner, PlannerParams, PlanResult, PlanStatus
from planning.costmap import INSCRIBED, NO_INFORMATION, Costmap, CostmapParams
from planning.dwa import MAX_PERIOD_S, ControlStatus, DWAController, DWAParams
from planning.progress import OscillationDetector, ProgressChecker, ProgressParams
from planning.recovery import BackUp, ClearCostmap, RecoveryAction, RotateInPlace, Wait
from robot.interface import Odometry, RGBDFrame, Robot
from semnav.channels import cost_grid, frame_transforms, pose_in_frame, poses_in_frame
from semnav.clock import NS_PER_S, Clock
from semnav.geometry import Pose2D, se3_from_pose2d
from semnav.telemetry import NullTelemetry, Telemetry

__all__ = ["NavState", "NavFailure", "NavGoal", "NavFeedback", "NavigatorParams", "Navigator"]

log = logging.getLogger(__name__)


class NavState(enum.Enum):
    IDLE = "idle"
    PLANNING = "planning"
    DRIVING = "driving"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    CANCELLED = "cancelled"


class NavFailure(enum.Enum):
    """Why navigation gave up; the value is what skills write to ``nav_failure``."""

    PLANNING = "planning"      # no path / no reachable goal pose
    STUCK = "stuck"            # progress checker or oscillation
    CONTROLLER = "controller"  # no collision-free trajectory for controller_patience_s
    TIMEOUT = "timeout"        # goal_timeout_s passed


@dataclass(frozen=True, slots=True)
class NavGoal:
    """Where to go: a pose, or a point to approach (it may lie inside an object).

    With ``target_xy`` the goal is a reachable free pose within ``approach_radius_m``
    of the point that sees it, facing it (the "go to the fridge" goal; see
    :meth:`planning.astar.GlobalPlanner.plan`).
    """

    pose: Pose2D | None = None
    target_xy: tuple[float, float] | None = None
    approach_radius_m: float = 2.0

    def __post_init__(self) -> None:
        if (self.pose is None) == (self.target_xy is None):
            raise ValueError("a NavGoal needs exactly one of pose or target_xy")
        if not self.approach_radius_m >= 0:
            raise ValueError(f"approach_radius_m must be >= 0, got {self.approach_radius_m}")


@dataclass(frozen=True, slots=True)
class NavFeedback:
    """What :meth:`Navigator.poll` reports."""

    state: NavState
    distance_remaining_m: float
    message: str
    failure: NavFailure | None
    pose: Pose2D

    @property
    def done(self) -> bool:
        return self.state in (NavState.SUCCEEDED, NavState.FAILED, NavState.CANCELLED)

    @property
    def succeeded(self) -> bool:
        return self.state is NavState.SUCCEEDED

    @property
    def distance_left_m(self) -> float:
        return self.distance_remaining_m

    @property
    def reason(self) -> str | None:
        """The failure as a string (``"planning"``, ``"stuck"``, ...), None unless failed."""
        if self.failure is not None:
            return self.failure.value
        return "cancelled" if self.state is NavState.CANCELLED else None


class NavigatorParams(BaseModel):
    """Everything the navigator's parts are configured with."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    costmap: CostmapParams = CostmapParams()
    planner: PlannerParams = PlannerParams()
    controller: DWAParams = DWAParams()
    progress: ProgressParams = ProgressParams()
    safety_margin_m: float = Field(0.04, ge=0.0, description="inscribed radius = footprint radius + this, at least")
    replan_period_s: float = Field(1.0, gt=0.0, description="replan this often while driving (Nav2: 1 Hz)")
    blocked_lookahead_m: float = Field(2.5, gt=0.0, description="replan at once if the path is blocked this far ahead")
    controller_patience_s: float = Field(3.0, gt=0.0, description="fail after this long without a safe trajectory")
    goal_timeout_s: float = Field(0.0, ge=0.0, description="0 = no limit")
    approach_radius_m: float = Field(2.0, ge=0.0,
                                     description="for start((x, y)) goals: how far from the point the pose may be "
                                                 "(an object on a bed is more than 1 m from the floor beside it)")
    depth_update_hz: float = Field(5.0, gt=0.0, description="depth frames folded into the costmap/localizer")
    read_camera: bool = Field(True, description="call robot.rgbd() each poll (else feed frames with observe_frame)")
    odom_in_map: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="fixed map->odom without localizer")
    pose_publish_hz: float = Field(10.0, gt=0.0)
    costmap_publish_period_s: float = Field(2.0, gt=0.0)
    clear_keep_radius_m: float = Field(0.75, ge=0.0, description="clear_costmap keeps marks this close")
    explore_refresh_s: float = Field(1.0, gt=0.0, description="exploring: rebuild the costmap from the live grid")


class Navigator:
    """Plans and drives to goals (see the module docstring).

    Args:
        robot: the robot to drive.
        static_map: the known map (a mapping tour's, or map_server's).
        telemetry: where ``/plan``, ``/costmap``, ``/robot/pose``, ``/tf`` go.
        clock: the run's clock (the robot's by default).
        params: settings; velocity limits are capped to the robot's.
        localizer: a :class:`mapping.localization.ParticleFilter` (or anything with
            ``predict(odom)``, ``correct(frame)``, ``T_map_odom() -> Pose2D``); without one
            the map->odom transform is fixed.
    """

    def __init__(self, robot: Robot, static_map: OccupancyGrid, telemetry: Telemetry | None = None,
                 clock: Clock | None = None, params: NavigatorParams | None = None, localizer: Any = None) -> None:
        self.robot = robot
        self.clock = clock or robot.clock
        self.telemetry = telemetry or NullTelemetry()
        self.params = p = params or NavigatorParams()
        self.localizer = localizer
        self._mapper: Any = None
        # the robot centre may not come closer to an obstacle than its footprint plus a margin
        inscribed = max(p.costmap.inscribed_radius_m, robot.footprint_radius_m + p.safety_margin_m)
        self._costmap_params = p.costmap.model_copy(update={
            "inscribed_radius_m": inscribed,
            "inflation_radius_m": max(p.costmap.inflation_radius_m, inscribed + 0.05)})
        self.costmap = Costmap(static_map, self._costmap_params)
        self.planner = GlobalPlanner(p.planner)
        self.controller = DWAController(p.controller.within(robot.limits))
        self._last_control_ns: int | None = None
        self.progress = ProgressChecker(p.progress)
        self.oscillation = OscillationDetector(p.progress)
        self._fixed_map_odom = Pose2D(*p.odom_in_map)
        self._state = NavState.IDLE
        self._goal: NavGoal | None = None
        self._plan: PlanResult | None = None
        self._failure: NavFailure | None = None
        self._message = "idle"
        self._last_plan_ns = -1
        self._no_traj_since_ns: int | None = None
        self._start_ns = 0
        self._next_depth_ns = 0
        self._next_pose_pub_ns = 0
        self._next_costmap_pub_ns = 0
        self._next_refresh_ns = 0
        self._last_frame: RGBDFrame | None = None
        self._untaken: RGBDFrame | None = None
        self._odom = robot.odometry()
        self._stuck = False

    @classmethod
    def localized(cls, robot: Robot, static_map: OccupancyGrid, rng: np.random.Generator, *,
                  clock: Clock | None = None, telemetry: Telemetry | None = None,
                  params: NavigatorParams | None = None, initial_pose: Pose2D | None = None,
                  localization: Any = None) -> Navigator:
        """A navigator localized by a :class:`mapping.localization.ParticleFilter` on ``static_map``.

        ``initial_pose`` (map) defaults to ``odom_in_map ∘ odometry`` now, i.e. where the
        robot is if the map was made from the same start.
        """
        p = params or NavigatorParams()
        start = initial_pose or Pose2D(*p.odom_in_map).compose(robot.odometry().pose)
        pf = ParticleFilter(static_map, rng, localization or LocalizationParams(), initial_pose=start,
                            initial_std=(0.05, 0.05, 0.02))
        pf.predict(robot.odometry())
        return cls(robot, static_map, telemetry=telemetry, clock=clock, params=p, localizer=pf)

    @classmethod
    def exploring(cls, robot: Robot, mapper: Any, *, clock: Clock | None = None, telemetry: Telemetry | None = None,
                  params: NavigatorParams | None = None) -> Navigator:
        """A navigator on a grid being built (``mapper.grid()``, refreshed every ``explore_refresh_s``).

        Unknown cells are passable (at the highest non-lethal cost) so that frontiers can be
        reached; the mapper already holds what depth saw, so this navigator does not read
        the camera (whoever integrates frames into the mapper does).
        """
        p = params or NavigatorParams()
        p = p.model_copy(update={"costmap": p.costmap.model_copy(update={"unknown_is_lethal": False}),
                                 "read_camera": False})
        nav = cls(robot, mapper.grid(), telemetry=telemetry, clock=clock, params=p)
        nav._mapper = mapper
        return nav

    # ------------------------------------------------------------------ queries
    @property
    def state(self) -> NavState:
        return self._state

    @property
    def goal(self) -> Pose2D | None:
        """The goal pose actually driven to (a ``target_xy`` resolved to a free pose), once planned."""
        return self._plan.goal if self._plan is not None and self._plan.ok else None

    @property
    def plan(self) -> PlanResult | None:
        return self._plan

    def T_map_odom(self) -> Pose2D:
        if self.localizer is not None:
            return self.localizer.T_map_odom()
        return self._fixed_map_odom

    def pose(self) -> Pose2D:
        """The robot's pose in ``map`` now."""
        return self.T_map_odom().compose(self.robot.odometry().pose)

    def path_length_m(self, target_xy: tuple[float, float]) -> float | None:
        """Length of the path from the robot to the approach pose of ``target_xy`` now, None if unreachable.

        The same goal selection as :meth:`start` with that point (for choosing the nearest of
        several objects of one label).
        """
        result = self.planner.plan(self.costmap, self.pose(), target_xy=(float(target_xy[0]), float(target_xy[1])),
                                   tolerance_m=self.params.approach_radius_m)
        return result.length_m if result.ok else None

    def path_length_bound_m(self, target_xy: tuple[float, float]) -> float:
        """A lower bound of :meth:`path_length_m`: the straight distance to the nearest pose its
        goal selection may pick (within ``approach_radius_m`` of the point)."""
        pose = self.pose()
        return max(0.0, math.hypot(target_xy[0] - pose.x_m, target_xy[1] - pose.y_m) - self.params.approach_radius_m)

    def warm_up(self) -> None:
        """Plan once around the robot and cast a few rays, so that the first goal does not pay
        for loading the compiled kernels (0.3-0.8 s each on first use, 2 s on a fresh install,
        inside the response time)."""
        raycast.warm_up()  # the costmap's and the localizer's ray casts, run on the first camera frame
        pose = self.pose()
        self.planner.plan(self.costmap, pose, target_xy=(pose.x_m + 1.0, pose.y_m),
                          tolerance_m=self.params.approach_radius_m)

    def is_stuck(self) -> bool:
        """True when the last goal failed because the robot made no progress (or oscillated)."""
        return self._stuck

    @property
    def last_frame(self) -> RGBDFrame | None:
        """The newest camera frame the navigator read."""
        return self._last_frame

    def take_frame(self) -> RGBDFrame | None:
        """The newest frame read by the navigator and not yet taken (for skills that also need frames)."""
        f, self._untaken = self._untaken, None
        return f

    # ------------------------------------------------------------------ commands
    def start(self, goal: NavGoal | Pose2D | tuple[float, float] | list[float]) -> None:
        """Drive to ``goal`` (a NavGoal, a Pose2D, or an (x, y) point to approach).

        While already driving, this moves the goal (:meth:`update_goal`).
        """
        g = self._as_goal(goal)
        if self._state in (NavState.DRIVING, NavState.PLANNING) and self._goal is not None:
            self.update_goal(g)
            return
        self._goal = g
        self._failure = None
        self._stuck = False
        self._start_ns = self.clock.now_ns()
        self._no_traj_since_ns = None
        pose = self.pose()
        self.progress.reset(pose, self._start_ns)
        self.oscillation.reset()
        self._state = NavState.PLANNING
        self._message = "planning"
        self._replan(pose, self._start_ns, initial=True)

    def update_goal(self, goal: NavGoal | Pose2D | tuple[float, float] | list[float]) -> None:
        """Move the goal (e.g. the object estimate moved) and replan, keeping the progress checker."""
        self._goal = self._as_goal(goal)
        if self._state in (NavState.DRIVING, NavState.PLANNING):
            self._replan(self.pose(), self.clock.now_ns(), initial=self._state is NavState.PLANNING, resolve=True)

    def cancel(self) -> None:
        """Stop the robot and drop the goal."""
        if self._state in (NavState.DRIVING, NavState.PLANNING):
            self.robot.stop()
            self._state = NavState.CANCELLED
            self._message = "cancelled"

    def recovery(self, kind: str, **kwargs: Any) -> RecoveryAction:
        """A started recovery action of ``kind`` (clear_costmap, rotate, back_up, wait) on this robot."""
        self.cancel()
        makers = {
            "clear_costmap": lambda: ClearCostmap(self.costmap, self.pose,
                                                  kwargs.get("keep_radius_m", self.params.clear_keep_radius_m)),
            "rotate": lambda: RotateInPlace(self.robot, self.clock, **kwargs),
            "back_up": lambda: BackUp(self.robot, self.clock, self.costmap, self.pose, **kwargs),
            "wait": lambda: Wait(self.robot, self.clock, **kwargs),
        }
        if kind not in makers:
            raise ValueError(f"unknown recovery '{kind}'; known: {', '.join(makers)}")
        action = _Sensing(makers[kind](), self._sense)
        action.start()
        return action

    def observe_frame(self, frame: RGBDFrame) -> None:
        """Fold a frame read by someone else into localization and the costmap (rate-limited)."""
        self._last_frame = frame
        now = self.clock.now_ns()
        if now < self._next_depth_ns:
            return
        self._next_depth_ns = now + int(NS_PER_S / self.params.depth_update_hz)
        if self.localizer is not None:
            self.localizer.correct(frame)
        self.costmap.update_from_depth(frame, se3_from_pose2d(self._map_pose(self._odom)))

    # ------------------------------------------------------------------ the step
    def _sense(self) -> tuple[int, Odometry]:
        """Read odometry and the camera; update localization, the costmap and telemetry."""
        now = self.clock.now_ns()
        odom = self.robot.odometry()
        self._odom = odom
        if self.localizer is not None:
            self.localizer.predict(odom)
        if self.params.read_camera:
            frame = self.robot.rgbd()
            if frame is not None:
                self._untaken = frame
                self.observe_frame(frame)
        if self._mapper is not None and now >= self._next_refresh_ns:
            self._next_refresh_ns = now + int(self.params.explore_refresh_s * NS_PER_S)
            self.costmap = Costmap(self._mapper.grid(), self._costmap_params)
        self._publish(self._map_pose(odom), odom, now)
        return now, odom

    def poll(self) -> NavFeedback:
        """One control step (see the module docstring); never blocks."""
        now, odom = self._sense()
        pose = self._map_pose(odom)
        if self._state is NavState.PLANNING:
            self._replan(pose, now, initial=True)
        if self._state is NavState.DRIVING:
            self._drive(pose, odom, now)
        return self._feedback(pose)

    def _drive(self, pose: Pose2D, odom: Odometry, now: int) -> None:
        p = self.params
        if p.goal_timeout_s > 0 and now - self._start_ns > p.goal_timeout_s * NS_PER_S:
            self._fail(NavFailure.TIMEOUT, f"the goal was not reached within {p.goal_timeout_s:.0f} s")
            return
        if now - self._last_plan_ns >= p.replan_period_s * NS_PER_S or self._path_blocked(pose):
            self._replan(pose, now, initial=False)
            if self._state is not NavState.DRIVING:
                return
        # the controller's window spans the time between its steps here (the tree's tick, not a fixed 20 Hz)
        last, self._last_control_ns = self._last_control_ns, now
        period_s = (now - last) / NS_PER_S if last is not None and 0 < now - last <= MAX_PERIOD_S * NS_PER_S else None
        cmd = self.controller.compute(pose, odom.v_mps, odom.w_radps, self.costmap, period_s=period_s)
        if cmd.status is ControlStatus.ARRIVED:
            self.robot.stop()
            self._state = NavState.SUCCEEDED
            self._message = f"arrived, {cmd.distance_to_goal_m:.2f} m from the goal"
            log.info("navigation succeeded: %s", self._message)
            return
        if cmd.status is ControlStatus.NO_VALID_TRAJECTORY:
            self.robot.stop()
            self._no_traj_since_ns = self._no_traj_since_ns if self._no_traj_since_ns is not None else now
            if now - self._no_traj_since_ns > p.controller_patience_s * NS_PER_S:
                self._fail(NavFailure.CONTROLLER, "no collision-free trajectory for "
                                                  f"{p.controller_patience_s:.0f} s: an obstacle is too close")
                return
            self._message = "no collision-free trajectory; waiting for a replan"
        else:
            self._no_traj_since_ns = None
            self.robot.send_velocity(cmd.v_mps, cmd.w_radps)
            self._message = f"{cmd.status.value}, {self.controller.remaining_path_m(pose):.2f} m left"
        if not self.progress.check(pose, now):
            self._stuck = True
            self._fail(NavFailure.STUCK, f"stuck: moved less than {p.progress.required_movement_radius_m:.2f} m in "
                                         f"{p.progress.movement_time_allowance_s:.0f} s")
            return
        if self.oscillation.update(cmd.v_mps, cmd.w_radps, pose, now):
            self._stuck = True
            self._fail(NavFailure.STUCK, "stuck: oscillating without getting anywhere")

    # ------------------------------------------------------------------ helpers
    def _as_goal(self, goal: NavGoal | Pose2D | tuple[float, float] | list[float]) -> NavGoal:
        if isinstance(goal, NavGoal):
            return goal
        if isinstance(goal, Pose2D):
            return NavGoal(pose=goal, approach_radius_m=self.params.planner.goal_tolerance_m)
        if len(goal) != 2:
            raise ValueError(f"a goal point must be (x, y), got {goal!r}")
        return NavGoal(target_xy=(float(goal[0]), float(goal[1])), approach_radius_m=self.params.approach_radius_m)

    def _map_pose(self, odom: Odometry) -> Pose2D:
        return self.T_map_odom().compose(odom.pose)

    def _replan(self, pose: Pose2D, now: int, *, initial: bool, resolve: bool = False) -> None:
        g = self._goal
        assert g is not None
        self._last_plan_ns = now
        goal, target, tol = g.pose, g.target_xy, g.approach_radius_m
        prev = self._plan.goal if self._plan is not None and self._plan.ok else None
        if not (initial or resolve) and prev is not None and self.costmap.cost_at(prev.x_m, prev.y_m) < INSCRIBED:
            # keep the pose a target was resolved to while it stays free, so the goal does not wander
            goal, target, tol = prev, None, 0.0
        result = self.planner.plan(self.costmap, pose, goal, target_xy=target, tolerance_m=tol)
        if result.ok:
            self._plan = result
            self.controller.set_path(result.path, result.goal)  # type: ignore[arg-type]
            self._state = NavState.DRIVING
            self.telemetry.publish("/plan", poses_in_frame(result.path[:, :3], now), now)
            return
        # a failed periodic replan keeps the old path unless that one is blocked now
        if not initial and self._plan is not None and not self._path_blocked(pose):
            log.debug("replan failed (%s), keeping the current path", result.message)
            return
        self._fail(NavFailure.PLANNING, result.message)
        if result.status is PlanStatus.START_IN_OBSTACLE:
            self._message = f"{result.message}; a recovery (back up) may free it"

    def _path_blocked(self, pose: Pose2D) -> bool:
        if self._plan is None or not self._plan.ok:
            return False
        path = self._plan.path
        d = np.hypot(path[:, 0] - pose.x_m, path[:, 1] - pose.y_m)
        i = int(np.argmin(d))
        seg = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path[i:, :2], axis=0).T))])
        ahead = path[i: i + int(np.searchsorted(seg, self.params.blocked_lookahead_m)) + 1]
        # skip the first 0.3 m: the robot itself may sit in an inflated cell
        ahead = ahead[np.hypot(ahead[:, 0] - pose.x_m, ahead[:, 1] - pose.y_m) > 0.3]
        if ahead.shape[0] == 0:
            return False
        c = self.costmap.costs_at(ahead[:, 0], ahead[:, 1])
        return bool(((c >= INSCRIBED) & (c != NO_INFORMATION)).any())

    def _fail(self, failure: NavFailure, message: str) -> None:
        self.robot.stop()
        self._state = NavState.FAILED
        self._failure = failure
        self._message = message
        log.info("navigation failed (%s): %s", failure.value, message)

    def _feedback(self, pose: Pose2D) -> NavFeedback:
        if self._state is NavState.DRIVING:
            left = self.controller.remaining_path_m(pose)
        elif self.goal is not None:
            left = math.hypot(self.goal.x_m - pose.x_m, self.goal.y_m - pose.y_m)
        else:
            left = math.inf if self._state is NavState.FAILED else 0.0
        return NavFeedback(self._state, float(left), self._message, self._failure, pose)

    def _publish(self, pose: Pose2D, odom: Odometry, now: int) -> None:
        if now >= self._next_pose_pub_ns:
            self._next_pose_pub_ns = now + int(NS_PER_S / self.params.pose_publish_hz)
            self.telemetry.publish("/robot/pose", pose_in_frame(pose, now), now)
            T_bc = self._last_frame.T_base_camera if self._last_frame is not None else None
            self.telemetry.publish("/tf", frame_transforms(now, odom_base=odom.pose, map_odom=self.T_map_odom(),
                                                           T_base_camera=T_bc), now)
        if now >= self._next_costmap_pub_ns:
            self._next_costmap_pub_ns = now + int(self.params.costmap_publish_period_s * NS_PER_S)
            cm = self.costmap
            self.telemetry.publish("/costmap", cost_grid(cm.costs, cm.resolution_m, cm.grid.origin, now), now)


class _Sensing(RecoveryAction):
    """A recovery action that keeps the navigator's sensing (costmap, localization) running while it acts."""

    def __init__(self, inner: RecoveryAction, sense: Any) -> None:
        super().__init__()
        self.inner, self._sense_fn = inner, sense
        self.name = inner.name

    @property
    def status(self):  # type: ignore[override]
        return self.inner.status

    def start(self) -> None:
        self._sense_fn()
        self.inner.start()

    def poll(self):  # type: ignore[override]
        self._sense_fn()
        return self.inner.poll()

    def cancel(self) -> None:
        self.inner.cancel()
