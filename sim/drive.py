"""Pioneer-3DX differential drive: acceleration-limited velocities, exact arc integration,
and wheel odometry with encoder-like drift.

Odometry model: each wheel's travel is measured with a systematic scale error (drawn
once per robot, like a worn or mis-calibrated tyre) and a random error whose variance
grows with the distance rolled (Borenstein & Feng 1996, "Measurement and correction of
systematic odometry errors in mobile robots"). The odometry pose integrates the
measured wheel travel, so its error accumulates like a real robot's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from semnav.geometry import Pose2D, wrap_angle

__all__ = ["DriveConfig", "OdometryNoiseConfig", "integrate_arc", "ramp", "WheelOdometry"]


class OdometryNoiseConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    enabled: bool = True
    scale_sigma: float = Field(0.005, ge=0, description="per-wheel systematic scale error (fraction), drawn once")
    random_sigma_m_per_sqrt_m: float = Field(0.002, ge=0, description="random wheel error, m per sqrt(m) rolled")


class DriveConfig(BaseModel):
    """Pioneer-3DX body and drive limits (defaults from the paper, §V, and the P3-DX manual)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    footprint_radius_m: float = Field(0.26, gt=0)
    height_m: float = Field(0.5, gt=0, description="collisions are checked between the floor and this height")
    ground_clearance_m: float = Field(0.03, ge=0)
    wheel_base_m: float = Field(0.33, gt=0)
    max_v_mps: float = Field(0.35, gt=0)
    max_w_radps: float = Field(1.0, gt=0)
    max_acc_mps2: float = Field(0.5, gt=0)
    max_acc_radps2: float = Field(1.5, gt=0)
    physics_hz: float = Field(100.0, ge=100.0, le=2000.0)
    cmd_timeout_s: float = Field(1.0, gt=0, description="commands older than this are treated as stop")
    odometry_noise: OdometryNoiseConfig = OdometryNoiseConfig()


def ramp(current: float, target: float, max_step: float) -> float:
    """Move ``current`` towards ``target`` by at most ``max_step``."""
    return current + min(max(target - current, -max_step), max_step)


def integrate_arc(pose: Pose2D, v_mps: float, w_radps: float, dt_s: float) -> Pose2D:
    """Exact pose after driving at constant ``v``, ``w`` for ``dt_s`` (circular arc)."""
    th = pose.yaw_rad
    if abs(w_radps) < 1e-9:
        return Pose2D(pose.x_m + v_mps * dt_s * math.cos(th), pose.y_m + v_mps * dt_s * math.sin(th), th)
    th1 = th + w_radps * dt_s
    r = v_mps / w_radps
    return Pose2D(pose.x_m + r * (math.sin(th1) - math.sin(th)), pose.y_m - r * (math.cos(th1) - math.cos(th)),
                  wrap_angle(th1))


@dataclass
class WheelOdometry:
    """Integrates measured wheel travel into a pose in ``odom`` (starts at the origin)."""

    wheel_base_m: float
    noise: OdometryNoiseConfig
    rng: np.random.Generator
    pose: Pose2D = Pose2D(0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.noise.enabled:
            self.scale_l, self.scale_r = (1.0 + self.noise.scale_sigma * self.rng.standard_normal(2)).tolist()
        else:
            self.scale_l = self.scale_r = 1.0
        self._normals: list[float] = []  # drawn 256 at a time: the same sequence as two per step
        self._next = 0

    def step(self, d_left_m: float, d_right_m: float) -> tuple[float, float]:
        """Add the true travel of each wheel during one physics step; returns the measured (ds, dyaw)."""
        if self.noise.enabled:
            s = self.noise.random_sigma_m_per_sqrt_m
            k = self._next
            if k >= len(self._normals):
                self._normals, k = self.rng.standard_normal(256).tolist(), 0
            e0, e1 = self._normals[k], self._normals[k + 1]
            self._next = k + 2
            d_left_m = d_left_m * self.scale_l + s * math.sqrt(abs(d_left_m)) * e0
            d_right_m = d_right_m * self.scale_r + s * math.sqrt(abs(d_right_m)) * e1
        ds = (d_left_m + d_right_m) / 2
        dth = (d_right_m - d_left_m) / self.wheel_base_m
        self.pose = integrate_arc(self.pose, ds, dth, 1.0)
        return ds, dth
