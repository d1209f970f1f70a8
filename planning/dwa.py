"""The Dynamic Window Approach local controller (Fox, Burgard and Thrun, 1997).

As in ROS ``dwa_local_planner``: velocity pairs (v, w) are sampled inside the dynamic
window (what the accelerations allow within one control period, clipped to the robot's
limits), each is rolled out at constant velocity for ``sim_time_s``, trajectories that
enter an inscribed or lethal costmap cell are discarded, and the rest are scored by

``path_distance_bias * d_path + goal_distance_bias * d_goal + occdist_scale * max_cost``

where ``d_path`` is the distance from the trajectory's end (and its forward point) to the
global path, ``d_goal`` the distance from its end to the local goal (the path point
``lookahead_m`` ahead of the robot) and ``max_cost`` the highest costmap cost along it.
Near the goal the speed is capped so the robot can stop in the remaining distance; within
``xy_goal_tolerance_m`` it stops and turns to the goal heading. When the path turns away
by more than ``rotate_to_path_rad`` it first turns in place (like Nav2's rotation shim).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from planning.costmap import INSCRIBED, LETHAL, NO_INFORMATION, Costmap
from robot.interface import VelocityLimits
from semnav.geometry import Pose2D, wrap_angle

__all__ = ["DWAParams", "DWAController", "ControlStatus", "ControlCommand"]


# the control period the controller accepts from its caller (a longer gap is a pause, not a rate)
MIN_PERIOD_S = 0.01
MAX_PERIOD_S = 0.25


class DWAParams(BaseModel):
    """Controller settings; velocity and acceleration limits default to the Pioneer-3DX's."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    max_v_mps: float = Field(0.35, gt=0.0)
    min_v_mps: float = Field(0.0, description="no reversing in normal driving (dwa min_vel_x)")
    max_w_radps: float = Field(1.0, gt=0.0)
    acc_v_mps2: float = Field(0.5, gt=0.0)
    acc_w_radps2: float = Field(1.5, gt=0.0)
    control_period_s: float = Field(0.05, gt=0.0, description="1 / controller rate")
    sim_time_s: float = Field(1.5, gt=0.0)
    sim_dt_s: float = Field(0.1, gt=0.0)
    v_samples: int = Field(9, ge=2, le=50)
    w_samples: int = Field(21, ge=3, le=100)
    path_distance_bias: float = Field(32.0, ge=0.0, description="per metre off the path (dwa: 32)")
    goal_distance_bias: float = Field(24.0, ge=0.0, description="per metre from the local goal (dwa: 24)")
    occdist_scale: float = Field(0.01, ge=0.0, description="per unit of costmap cost")
    heading_bias: float = Field(2.0, ge=0.0, description="per radian off the path direction")
    forward_point_distance_m: float = Field(0.325, ge=0.0)
    lookahead_m: float = Field(1.2, gt=0.0)
    min_lookahead_m: float = Field(0.3, ge=0.0, description="clear_line_lookahead never takes a nearer local goal")
    xy_goal_tolerance_m: float = Field(0.08, gt=0.0, description="arrived this close to the goal (Nav2: 0.25)")
    final_approach_m: float = Field(0.5, ge=0.0, description="head straight for the goal this close to it")
    yaw_goal_tolerance_rad: float = Field(0.15, gt=0.0)
    stateful_goal_check: bool = Field(True, description="once within xy tolerance only turn to the goal heading "
                                                        "(Nav2's stateful goal checker): localization jitter does "
                                                        "not send it driving again")
    track_when_stalled: bool = Field(True, description="in narrow passages, and when sampling finds no way forward, "
                                                       "track the path closely (turn in place, then a slow "
                                                       "pure-pursuit arc)")
    track_cost: int = Field(200, ge=1, le=255, description="a narrow passage: the robot's cell costs this much "
                                                          "(clearance within ~0.1 m of the inscribed radius)")
    track_lookahead_m: float = Field(0.25, gt=0.0, description="the tracker's carrot distance along the path")
    track_speed_mps: float = Field(0.12, gt=0.0, description="the tracker's speed")
    track_rotate_rad: float = Field(0.5, gt=0.0, description="the tracker turns in place beyond this heading error")
    track_hold_m: float = Field(0.6, ge=0.0, description="once sampling stalled, keep tracking until the robot has "
                                                        "moved this far (no back and forth between the two)")
    clear_line_lookahead: bool = Field(True, description="the local goal is the farthest path point within lookahead "
                                                         "that the robot sees along a collision-free line (no corner "
                                                         "cutting in narrow passages)")
    rotate_to_path_rad: float = Field(1.0, gt=0.0)
    rotate_in_place_radps: float = Field(0.8, gt=0.0)

    def within(self, limits: VelocityLimits) -> DWAParams:
        """These settings with velocity and acceleration limits no higher than ``limits``."""
        return self.model_copy(update={
            "max_v_mps": min(self.max_v_mps, limits.max_v_mps),
            "max_w_radps": min(self.max_w_radps, limits.max_w_radps),
            "acc_v_mps2": min(self.acc_v_mps2, limits.max_acc_mps2),
            "acc_w_radps2": min(self.acc_w_radps2, limits.max_acc_radps2),
            "rotate_in_place_radps": min(self.rotate_in_place_radps, limits.max_w_radps),
        })


class ControlStatus(enum.Enum):
    DRIVING = "driving"
    ROTATING = "rotating"
    ARRIVED = "arrived"
    NO_VALID_TRAJECTORY = "no_valid_trajectory"


@dataclass(frozen=True, slots=True)
class ControlCommand:
    """One control step's output: body velocities and why."""

    v_mps: float
    w_radps: float
    status: ControlStatus
    distance_to_goal_m: float


def dynamic_window(v: float, w: float, p: DWAParams) -> tuple[float, float, float, float]:
    """(v_min, v_max, w_min, w_max) reachable within one control period."""
    dt = p.control_period_s
    return (max(p.min_v_mps, v - p.acc_v_mps2 * dt), min(p.max_v_mps, v + p.acc_v_mps2 * dt),
            max(-p.max_w_radps, w - p.acc_w_radps2 * dt), min(p.max_w_radps, w + p.acc_w_radps2 * dt))


def rollout(pose: Pose2D, v: NDArray[np.float64], w: NDArray[np.float64], sim_time_s: float,
            dt_s: float) -> NDArray[np.float64]:
    """(N, K, 3) poses of constant-velocity trajectories (exact arcs), K = sim_time / dt."""
    k = max(1, int(round(sim_time_s / dt_s)))
    t = dt_s * np.arange(1, k + 1)[None, :]
    v = v[:, None]
    w = w[:, None]
    th = pose.yaw_rad + w * t
    straight = np.abs(w) < 1e-6
    w_safe = np.where(straight, 1.0, w)
    x = np.where(straight, pose.x_m + v * t * math.cos(pose.yaw_rad),
                 pose.x_m + v / w_safe * (np.sin(th) - math.sin(pose.yaw_rad)))
    y = np.where(straight, pose.y_m + v * t * math.sin(pose.yaw_rad),
                 pose.y_m - v / w_safe * (np.cos(th) - math.cos(pose.yaw_rad)))
    return np.stack([x, y, th], axis=-1)


class DWAController:
    """Follows a global path on a costmap (see the module docstring).

    Args:
        params: settings (use :meth:`DWAParams.within` to respect a robot's limits).
    """

    def __init__(self, params: DWAParams | None = None) -> None:
        self.params = params or DWAParams()
        self._path = np.empty((0, 3))
        self._goal: Pose2D | None = None
        self._progress_index = 0
        self._rotating = False
        self._xy_reached = False
        self._track_anchor: Pose2D | None = None

    def use_period(self, period_s: float) -> None:
        """Run as if called every ``period_s`` (clamped to 10-250 ms) from now on."""
        dt = round(min(max(float(period_s), MIN_PERIOD_S), MAX_PERIOD_S), 3)
        if dt != self.params.control_period_s:
            self.params = self.params.model_copy(update={"control_period_s": dt})

    def set_path(self, path: NDArray[np.float64], goal: Pose2D) -> None:
        """Follow ``path`` ((N, 3) x, y, yaw in ``map``) to ``goal``.

        A replan to (nearly) the same goal keeps the goal checker's state.
        """
        if path.ndim != 2 or path.shape[0] == 0 or path.shape[1] < 2:
            raise ValueError(f"path must be a non-empty (N, 2|3) array, got shape {path.shape}")
        old = self._goal
        if old is None or math.hypot(old.x_m - goal.x_m, old.y_m - goal.y_m) > 0.5 * self.params.xy_goal_tolerance_m:
            self._xy_reached = False
        self._path = np.asarray(path, dtype=np.float64)
        self._goal = goal
        self._progress_index = 0

    @property
    def goal(self) -> Pose2D | None:
        return self._goal

    def remaining_path_m(self, pose: Pose2D) -> float:
        """Length of the path left from the robot's nearest point, plus the distance to it."""
        if self._path.shape[0] == 0:
            return 0.0
        i = self._nearest_index(pose)
        seg = np.hypot(*np.diff(self._path[i:, :2], axis=0).T).sum() if i < self._path.shape[0] - 1 else 0.0
        return float(seg + math.hypot(self._path[i, 0] - pose.x_m, self._path[i, 1] - pose.y_m))

    def _nearest_index(self, pose: Pose2D) -> int:
        # search forward from the last progress, within a window, so loops in the path do not confuse it
        lo = self._progress_index
        hi = min(self._path.shape[0], lo + 200)
        d = np.hypot(self._path[lo:hi, 0] - pose.x_m, self._path[lo:hi, 1] - pose.y_m)
        i = lo + int(np.argmin(d))
        if d.min() > 1.0:  # lost track (e.g. after a recovery): search all
            d_all = np.hypot(self._path[:, 0] - pose.x_m, self._path[:, 1] - pose.y_m)
            i = int(np.argmin(d_all))
        self._progress_index = i
        return i

    def compute(self, pose: Pose2D, v_mps: float, w_radps: float, costmap: Costmap,
                period_s: float | None = None) -> ControlCommand:
        """One control step from the robot's pose in ``map`` and its current velocities.

        ``period_s`` is how often the caller actually runs the controller (the time between
        its steps); the dynamic window spans what the accelerations reach in that time.
        Without it the controller keeps the period it last had (``control_period_s`` at first).
        """
        if self._goal is None:
            raise RuntimeError("DWAController.compute called before set_path")
        if period_s is not None:
            self.use_period(period_s)
        p = self.params
        goal = self._goal
        d_goal = math.hypot(goal.x_m - pose.x_m, goal.y_m - pose.y_m)
        if d_goal <= p.xy_goal_tolerance_m:
            self._xy_reached = p.stateful_goal_check
        if d_goal <= p.xy_goal_tolerance_m or self._xy_reached:
            err = wrap_angle(goal.yaw_rad - pose.yaw_rad)
            if abs(err) <= p.yaw_goal_tolerance_rad:
                return ControlCommand(0.0, 0.0, ControlStatus.ARRIVED, d_goal)
            return ControlCommand(0.0, self._turn_rate(err, w_radps), ControlStatus.ROTATING, d_goal)
        if d_goal <= p.final_approach_m:
            cmd = self._approach(pose, v_mps, w_radps, costmap, d_goal)
            if cmd is not None:
                return cmd
        i = self._nearest_index(pose)
        anchor = self._track_anchor
        holding = anchor is not None and anchor.distance_to(pose) < p.track_hold_m
        if not holding:
            self._track_anchor = None
        if p.track_when_stalled and (holding or costmap.cost_at(pose.x_m, pose.y_m) >= p.track_cost):
            # in a narrow passage, or shortly after sampling stalled: follow the path closely (it turns
            # in place itself, towards its own carrot; the rotate-to-path below aims elsewhere and the
            # two would take turns)
            tracked = self._track(pose, v_mps, w_radps, costmap, i, d_goal)
            if tracked is not None:
                self._rotating = False
                return tracked
            self._track_anchor = None
        local = self._local_goal(i, pose, costmap)
        heading_err = wrap_angle(math.atan2(local[1] - pose.y_m, local[0] - pose.x_m) - pose.yaw_rad)
        # turn in place when the path turns away, until roughly aligned (hysteresis)
        limit = 0.25 * p.rotate_to_path_rad if self._rotating else p.rotate_to_path_rad
        self._rotating = abs(heading_err) > limit and d_goal > 2 * p.xy_goal_tolerance_m
        if self._rotating:
            if abs(v_mps) > 0.05:  # brake first
                return ControlCommand(max(0.0, v_mps - p.acc_v_mps2 * p.control_period_s), 0.0,
                                      ControlStatus.ROTATING, d_goal)
            return ControlCommand(0.0, self._turn_rate(heading_err, w_radps), ControlStatus.ROTATING, d_goal)
        cmd = self._sample(pose, v_mps, w_radps, costmap, local, i, d_goal)
        stalled = cmd.status is ControlStatus.NO_VALID_TRAJECTORY or (
            cmd.status is ControlStatus.DRIVING and cmd.v_mps < 0.03 and abs(cmd.w_radps) < 0.1)
        if stalled and p.track_when_stalled:
            tracked = self._track(pose, v_mps, w_radps, costmap, i, d_goal)
            if tracked is not None:
                self._track_anchor = pose  # keep tracking until it has moved track_hold_m
                self._rotating = False
                return tracked
        if cmd.status is ControlStatus.DRIVING and cmd.v_mps < 0.05 and abs(heading_err) > 0.3:
            # creeping at a heading that does not lead to the path: turn towards it in place instead
            # (a circular robot can always turn where it stands)
            self._rotating = True
            return ControlCommand(0.0, self._turn_rate(heading_err, w_radps), ControlStatus.ROTATING, d_goal)
        return cmd

    def _track(self, pose: Pose2D, v_now: float, w_now: float, costmap: Costmap, i: int,
               d_goal: float) -> ControlCommand | None:
        """Close path tracking for where the sampling finds nothing: narrow doors and corridors.

        Constant-velocity roll-outs of ``sim_time_s`` cannot follow a path that turns inside
        a passage barely wider than the robot, so every one of them leaves it and DWA
        stalls. Here the robot follows the path itself: it turns in place towards the path
        point ``track_lookahead_m`` ahead until roughly facing it (a disc robot can always
        turn where it stands), then drives the pure-pursuit arc to that point slowly, if
        the arc up to the point is admissible, else to a nearer path point (a corner is
        taken in short steps). None when no such motion exists.
        """
        p = self.params
        errs = []
        for k, ahead in enumerate((p.track_lookahead_m, 0.6 * p.track_lookahead_m, 0.3 * p.track_lookahead_m)):
            carrot = self._point_along(i, ahead)
            dx, dy = carrot[0] - pose.x_m, carrot[1] - pose.y_m
            dist = math.hypot(dx, dy)
            if dist < 1e-3:
                continue
            err = wrap_angle(math.atan2(dy, dx) - pose.yaw_rad)
            errs.append(err)
            if k == 0 and abs(err) > p.track_rotate_rad:
                if abs(v_now) > 0.05:
                    return ControlCommand(max(0.0, v_now - p.acc_v_mps2 * p.control_period_s), 0.0,
                                          ControlStatus.ROTATING, d_goal)
                return ControlCommand(0.0, self._turn_rate(err, w_now), ControlStatus.ROTATING, d_goal)
            if abs(err) > p.track_rotate_rad:
                continue
            # the arc to the carrot; a nearer carrot when that one cuts a corner
            curvature = 2.0 * math.sin(err) / dist
            for v in (p.track_speed_mps, 0.5 * p.track_speed_mps):
                v = max(min(v, v_now + p.acc_v_mps2 * p.control_period_s), 0.02)
                w = float(np.clip(v * curvature, -p.max_w_radps, p.max_w_radps))
                traj = rollout(pose, np.array([v]), np.array([w]), max(p.sim_dt_s, dist / v), p.sim_dt_s)
                costs = costmap.costs_at(traj[..., 0], traj[..., 1]).astype(np.int16)
                costs = np.where(costs == NO_INFORMATION, 128, costs)
                if self._admissible(pose, traj, costs, costmap)[0]:
                    return ControlCommand(v, w, ControlStatus.DRIVING, d_goal)
        if errs and abs(errs[-1]) > 0.1:  # no arc is free: face the nearest carrot exactly, then try again
            return ControlCommand(0.0, self._turn_rate(errs[-1], w_now), ControlStatus.ROTATING, d_goal)
        return None

    def _point_along(self, i: int, distance_m: float) -> NDArray[np.float64]:
        path = self._path
        seg = np.hypot(*np.diff(path[i:, :2], axis=0).T)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        j = min(i + int(np.searchsorted(cum, distance_m)), path.shape[0] - 1)
        return path[j, :2]

    def _approach(self, pose: Pose2D, v_now: float, w_now: float, costmap: Costmap,
                  d_goal: float) -> ControlCommand | None:
        """Final approach: head for the goal point directly (sampling DWA dithers over the last centimetres).

        Returns None when the direct motion is not collision-free (DWA takes over).
        """
        p = self.params
        goal = self._goal
        assert goal is not None
        err = wrap_angle(math.atan2(goal.y_m - pose.y_m, goal.x_m - pose.x_m) - pose.yaw_rad)
        if abs(err) > 0.35:
            if abs(v_now) > 0.05:
                return ControlCommand(max(0.0, v_now - p.acc_v_mps2 * p.control_period_s), 0.0,
                                      ControlStatus.ROTATING, d_goal)
            return ControlCommand(0.0, self._turn_rate(err, w_now), ControlStatus.ROTATING, d_goal)
        v_cap = math.sqrt(max(0.0, 2.0 * p.acc_v_mps2 * 0.8 * max(0.0, d_goal - 0.5 * p.xy_goal_tolerance_m)))
        v = min(p.max_v_mps, v_cap, v_now + p.acc_v_mps2 * p.control_period_s)
        v = max(v, min(0.05, v_cap))
        step = p.acc_w_radps2 * p.control_period_s
        w = float(np.clip(2.0 * err, max(-p.max_w_radps, w_now - step), min(p.max_w_radps, w_now + step)))
        t = min(p.sim_time_s, d_goal / max(v, 1e-3))
        traj = rollout(pose, np.array([v]), np.array([w]), max(t, p.sim_dt_s), p.sim_dt_s)
        costs = costmap.costs_at(traj[..., 0], traj[..., 1])
        if ((costs >= INSCRIBED) & (costs != NO_INFORMATION)).any():
            return None
        return ControlCommand(v, w, ControlStatus.DRIVING, d_goal)

    @staticmethod
    def _admissible(pose: Pose2D, traj: NDArray[np.float64], costs: NDArray[np.int16],
                    costmap: Costmap) -> NDArray[np.bool_]:
        """Trajectories that keep out of inscribed cells.

        When the robot already stands in one (the estimate drifted within the inscribed
        radius of an obstacle, still short of touching it), a trajectory is also admissible
        if it never comes closer to any obstacle than the robot is now and touches no
        lethal cell: it can drive out instead of freezing where every roll-out starts in
        collision.
        """
        valid = (costs < INSCRIBED).all(axis=1)
        here = costmap.cost_at(pose.x_m, pose.y_m)
        if here < INSCRIBED or here == NO_INFORMATION:
            return valid
        now = float(costmap.clearances_at(np.array([pose.x_m]), np.array([pose.y_m]))[0])
        clear = costmap.clearances_at(traj[..., 0], traj[..., 1])
        escape = (clear.min(axis=1) >= now - 1e-6) & (clear.min(axis=1) > 0) & (costs < LETHAL).all(axis=1)
        return valid | escape

    def _turn_rate(self, err: float, w_now: float) -> float:
        p = self.params
        # turn no faster than lets it stop on the target heading
        w_stop = math.sqrt(2.0 * p.acc_w_radps2 * abs(err) * 0.8)
        target = math.copysign(min(p.rotate_in_place_radps, w_stop, p.max_w_radps), err)
        step = p.acc_w_radps2 * p.control_period_s
        return float(np.clip(target, w_now - step, w_now + step))

    def _local_goal(self, i: int, pose: Pose2D | None = None, costmap: Costmap | None = None) -> NDArray[np.float64]:
        """The path point ``lookahead_m`` ahead of path index ``i``; with ``clear_line_lookahead`` the
        farthest point up to there that the straight line from the robot reaches without
        touching an inscribed cell (so the goal term does not pull the robot across a corner)."""
        path = self._path
        seg = np.hypot(*np.diff(path[i:, :2], axis=0).T)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        j = min(i + int(np.searchsorted(cum, self.params.lookahead_m)), path.shape[0] - 1)
        if pose is None or costmap is None or not self.params.clear_line_lookahead or j <= i:
            return path[j, :2]
        cand = np.arange(j, i, -max(1, (j - i) // 12))  # farthest first
        n = 24
        t = np.linspace(0.0, 1.0, n)[None, :]
        xs = pose.x_m + (path[cand, 0][:, None] - pose.x_m) * t
        ys = pose.y_m + (path[cand, 1][:, None] - pose.y_m) * t
        start_clear = float(costmap.clearances_at(np.array([pose.x_m]), np.array([pose.y_m]))[0])
        clear = costmap.clearances_at(xs, ys)
        need = min(costmap.params.inscribed_radius_m, start_clear - 1e-6)
        ok = (clear > need).all(axis=1)
        k = int(np.argmax(ok)) if ok.any() else len(cand) - 1
        # never nearer than min_lookahead_m along the path, so the goal term keeps pulling forward
        j_min = min(i + int(np.searchsorted(cum, self.params.min_lookahead_m)), path.shape[0] - 1)
        return path[max(int(cand[k]), j_min), :2]

    def _sample(self, pose: Pose2D, v_now: float, w_now: float, costmap: Costmap, local: NDArray[np.float64],
                i: int, d_goal: float) -> ControlCommand:
        p = self.params
        v_lo, v_hi, w_lo, w_hi = dynamic_window(v_now, w_now, p)
        # speed that still lets it stop before the goal
        v_cap = math.sqrt(max(0.0, 2.0 * p.acc_v_mps2 * 0.8 * max(0.0, d_goal - 0.5 * p.xy_goal_tolerance_m)))
        v_hi = max(min(v_hi, v_cap), v_lo) if v_cap >= v_lo else v_lo
        vs = np.linspace(v_lo, v_hi, p.v_samples)
        ws = np.linspace(w_lo, w_hi, p.w_samples)
        if w_lo < 0.0 < w_hi:
            ws = np.union1d(ws, [0.0])
        V, W = np.meshgrid(vs, ws, indexing="ij")
        V, W = V.ravel(), W.ravel()
        traj = rollout(pose, V, W, p.sim_time_s, p.sim_dt_s)
        costs = costmap.costs_at(traj[..., 0], traj[..., 1]).astype(np.int16)
        unknown = costs == NO_INFORMATION
        costs = np.where(unknown, 128, costs)
        valid = self._admissible(pose, traj, costs, costmap)
        # a trajectory that stops short of an obstacle is still fine if it can brake in time:
        # DWA's admissible velocities (v <= sqrt(2 * d * acc)) are enforced by the roll-out check
        if not valid.any():
            return ControlCommand(0.0, 0.0, ControlStatus.NO_VALID_TRAJECTORY, d_goal)
        end = traj[:, -1, :]
        # near the goal a fixed forward point would overshoot it and make stopping short look best
        fp = min(p.forward_point_distance_m, 0.5 * d_goal)
        fwd = end[:, :2] + fp * np.stack([np.cos(end[:, 2]), np.sin(end[:, 2])], axis=1)
        window = self._path[i: i + 400, :2]
        d_path_end, j_end = _min_dist(end[:, :2], window)
        d_path_fwd, _ = _min_dist(fwd, window)
        # heading along the path where the trajectory ends (the alignment critic)
        path_dir = window[np.minimum(j_end + 1, window.shape[0] - 1)] - window[np.maximum(j_end - 1, 0)]
        align = np.abs(np.angle(np.exp(1j * (end[:, 2] - np.arctan2(path_dir[:, 1], path_dir[:, 0])))))
        # closest approach to the local goal: a trajectory that would pass it (and brake there) is not penalised
        d_local = np.hypot(traj[..., 0] - local[0], traj[..., 1] - local[1]).min(axis=1)
        d_local_fwd = np.hypot(fwd[:, 0] - local[0], fwd[:, 1] - local[1])
        score = (p.path_distance_bias * 0.5 * (d_path_end + d_path_fwd)
                 + p.goal_distance_bias * 0.5 * (d_local + d_local_fwd)
                 + p.occdist_scale * costs.max(axis=1)
                 + p.heading_bias * align
                 - 1e-3 * V)  # on a tie, the faster one
        score = np.where(valid, score, np.inf)
        k = int(np.argmin(score))
        return ControlCommand(float(V[k]), float(W[k]), ControlStatus.DRIVING, d_goal)


def _min_dist(points: NDArray[np.float64], path: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Distance from each point to the nearest path point, and that point's index in ``path``."""
    step = max(1, path.shape[0] // 80)
    sub = path[::step]
    d = np.hypot(points[:, None, 0] - sub[None, :, 0], points[:, None, 1] - sub[None, :, 1])
    k = d.argmin(axis=1)
    return d[np.arange(points.shape[0]), k], (k * step).astype(np.int64)
