"""Simulation-only ground truth: true pose, collisions, object table, instance/class masks.

Only evaluation and training code may use this (ARCHITECTURE.md): runtime code sees the
world through the :class:`robot.interface.Robot` methods alone.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from semnav.geometry import Pose2D
from sim.render import Lighting, RenderResult
from sim.world import World, WorldObject

if TYPE_CHECKING:
    from sim.robot import SimRobot

__all__ = ["GroundTruth"]


class GroundTruth:
    """What really happened to a :class:`sim.robot.SimRobot`.

    Attributes:
        collision_count: bumper contacts so far (a contact counts once until the robot is free again).
        stall_count: contacts the robot kept pushing into for a second or more.
        trajectory: (stamp_ns, x_m, y_m, yaw_rad) of every physics step.
    """

    def __init__(self, robot: SimRobot) -> None:
        self._robot = robot
        self.collision_count = 0
        self.stall_count = 0
        self.distance_m = 0.0
        self.trajectory: list[tuple[int, float, float, float]] = []
        self._last_frame: tuple[int, RenderResult] | None = None
        self._record(robot._t_ns, robot._pose)

    def _record(self, stamp_ns: int, pose: Pose2D) -> None:
        if self.trajectory:
            _, x, y, _ = self.trajectory[-1]
            self.distance_m += math.hypot(pose.x_m - x, pose.y_m - y)
        self.trajectory.append((stamp_ns, pose.x_m, pose.y_m, pose.yaw_rad))

    @property
    def world(self) -> World:
        return self._robot.world

    @property
    def objects(self) -> list[WorldObject]:
        return self._robot.world.objects

    @property
    def pose(self) -> Pose2D:
        """The true pose of ``base_link`` in ``map``."""
        return self._robot._pose

    @property
    def in_contact(self) -> bool:
        return self._robot._in_contact

    def T_map_odom(self) -> Pose2D:
        """The true ``odom`` frame in ``map`` (what a perfect localisation would publish)."""
        return self.pose.compose(self._robot.odometry().pose.inverse())

    def trajectory_array(self) -> NDArray[np.float64]:
        """(N, 4): stamp_s, x, y, yaw of every physics step."""
        a = np.array(self.trajectory, dtype=np.float64)
        a[:, 0] /= 1e9
        return a

    def last_frame_masks(self) -> RenderResult | None:
        """The exact render behind the last frame ``rgbd()`` returned: instance/class masks, depth."""
        return None if self._last_frame is None else self._last_frame[1]

    def render(self, pose: Pose2D | None = None, lighting: Lighting | None = None) -> RenderResult:
        """Render the robot's camera from ``pose`` in ``map`` (now, by default)."""
        return self._robot._render(pose or self.pose, lighting)

    def _render_frame(self, pose: Pose2D) -> RenderResult:
        return self._robot._render(pose)
