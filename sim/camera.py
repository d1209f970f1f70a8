"""The simulated RealSense D435i: configuration, intrinsics, mount, and the depth noise.

The colour camera is a pinhole of ``width`` x ``height`` pixels with the D435i's colour
field of view (69.4 x 42.5 degrees); depth is rendered along the same rays, so it is
aligned to colour as ``rs2::align`` would give it. Pixel centres lie at integer
coordinates (OpenCV convention): ``cx = (width - 1) / 2``.

Depth noise follows the D435's stereo error model (Intel, "Tuning depth cameras for best
performance", 2019): RMS error = subpixel * z^2 / (focal_px * baseline_m), i.e. it grows
with the square of the distance (about 4 mm at 1 m, 3.6 cm at 3 m with the defaults);
values are quantised to 1 mm; pixels are missing (0.0) below the minimum range, beyond
the maximum range, at depth discontinuities, at grazing angles and at random.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from robot.interface import CameraIntrinsics
from sim.world import pose6_matrix

__all__ = ["CameraConfig", "DepthNoiseConfig", "apply_depth_noise", "R_BODY_OPTICAL"]

#: rotation taking ``camera_color_optical`` (z forward, x right, y down) to the camera body (x forward, z up)
R_BODY_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


class DepthNoiseConfig(BaseModel):
    """D435-like depth errors; ``enabled: false`` gives exact depth."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    enabled: bool = True
    subpixel: float = Field(0.08, ge=0, description="stereo matching error, pixels (RMS)")
    depth_focal_px: float = Field(447.0, gt=0, description="focal length of the depth imager at 848 px")
    baseline_m: float = Field(0.050, gt=0)
    quantum_m: float = Field(0.001, ge=0, description="depth unit")
    edge_jump_ratio: float = Field(0.05, gt=0, description="relative depth jump that makes an edge")
    edge_dropout: float = Field(0.6, ge=0, le=1, description="probability an edge pixel is missing")
    grazing_cos: float = Field(0.12, ge=0, le=1, description="surfaces seen at |cos| below this are missing")
    random_dropout: float = Field(0.002, ge=0, le=1)

    def sigma_m(self, z_m: NDArray[np.float32] | float) -> NDArray[np.float32] | float:
        """RMS depth error at distance ``z_m``."""
        return self.subpixel * np.square(z_m) / (self.depth_focal_px * self.baseline_m)


class CameraConfig(BaseModel):
    """The camera on the robot. Mount: pose of the camera body (x forward, z up) in base_link."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    width: int = Field(640, ge=16, le=4096)
    height: int = Field(480, ge=16, le=4096)
    hfov_deg: float = Field(69.4, gt=1, lt=170)
    vfov_deg: float = Field(42.5, gt=1, lt=170)
    rate_hz: float = Field(5.0, gt=0, le=90)
    min_range_m: float = Field(0.28, ge=0)
    max_range_m: float = Field(8.0, gt=0)
    mount_xyz_m: tuple[float, float, float] = (0.12, 0.0, 0.45)
    mount_rpy_rad: tuple[float, float, float] = (0.0, 0.12, 0.0)
    color_noise: float = Field(2.0, ge=0, description="sigma of the colour noise, 0..255 units")
    noise: DepthNoiseConfig = DepthNoiseConfig()

    def intrinsics(self) -> CameraIntrinsics:
        fx = (self.width / 2) / math.tan(math.radians(self.hfov_deg) / 2)
        fy = (self.height / 2) / math.tan(math.radians(self.vfov_deg) / 2)
        return CameraIntrinsics(self.width, self.height, fx, fy, (self.width - 1) / 2, (self.height - 1) / 2)

    def T_base_camera(self) -> NDArray[np.float64]:
        """4x4: ``camera_color_optical`` -> ``base_link``."""
        T = pose6_matrix((*self.mount_xyz_m, *self.mount_rpy_rad))
        T[:3, :3] = T[:3, :3] @ R_BODY_OPTICAL
        return T


def apply_depth_noise(depth_m: NDArray[np.float32], cos_incidence: NDArray[np.float32], cfg: CameraConfig,
                      rng: np.random.Generator) -> NDArray[np.float32]:
    """Exact depth (0 = no hit) -> what a D435 would report (0 = missing).

    Per pixel: missing if outside [min_range, max_range], seen at a grazing angle, at
    random (``random_dropout``) or, with probability ``edge_dropout``, next to a depth
    jump; otherwise z + N(0, sigma(z)) quantised to ``quantum_m``. One integer drawn from
    ``rng`` seeds the frame: each pixel's uniform and normal come from a 64-bit hash of
    (seed, pixel) (SplitMix64; normals from a tabulated quantile function, the tails
    exact, see :func:`sim.kernels._quantile_tables`), several times faster than drawing
    two full-frame arrays from ``rng``.
    """
    from sim.shading import depth_noise_kernel

    n = cfg.noise
    depth = np.ascontiguousarray(depth_m, dtype=np.float32)
    cos_inc = np.ascontiguousarray(cos_incidence, dtype=np.float32)
    out = np.empty_like(depth)
    if not n.enabled:
        valid = (depth >= cfg.min_range_m) & (depth <= cfg.max_range_m)
        return np.where(valid, depth, np.float32(0.0)).astype(np.float32)
    seed = np.uint64(rng.integers(2**63))  # the per-pixel draws are hashes of (seed, pixel)
    depth_noise_kernel()(depth, cos_inc, seed, np.float32(cfg.min_range_m), np.float32(cfg.max_range_m),
                         np.float32(n.subpixel / (n.depth_focal_px * n.baseline_m)), np.float32(n.edge_jump_ratio),
                         np.float32(n.edge_dropout), np.float32(n.grazing_cos),
                         np.float32(1.0 - n.random_dropout), np.float32(n.quantum_m), out)
    return out
