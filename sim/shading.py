"""Access to the numba kernels of the simulated camera (:mod:`sim.kernels`): block-adaptive ray
casting, texture lookup, Lambert shading, masks and the sensor noise.

:mod:`sim.kernels` imports numba; this module imports it when the first kernel is asked
for and turns a missing numba into a clear error.
"""

from __future__ import annotations

import functools
from types import ModuleType
from typing import Any

from semnav.errors import MissingDependencyError

__all__ = ["kernels", "depth_noise_kernel", "grain_kernel"]


def kernels() -> ModuleType:
    """The module of compiled kernels, :mod:`sim.kernels` (numba is imported here)."""
    return _kernels()


@functools.cache
def _kernels() -> ModuleType:
    try:
        import numba  # noqa: F401
    except ImportError as exc:
        raise MissingDependencyError("numba", purpose="shading the simulated camera images") from exc
    from sim import kernels

    return kernels


def depth_noise_kernel() -> Any:
    """The compiled D435 depth-noise kernel (see :func:`sim.camera.apply_depth_noise`)."""
    return _kernels().depth_noise


def grain_kernel() -> Any:
    """The colour-noise kernel (see :meth:`sim.robot.SimRobot.rgbd`):
    ``f(color, seed, sigma, out)`` writes ``clip(color + round(sigma * N(0, 1)))`` into ``out``,
    one draw per pixel (luminance) hashed from (seed, pixel), at 16-bit resolution."""
    kern = _kernels()

    def add_grain(color: Any, seed: Any, sigma: Any, out: Any) -> None:
        lut, k_min = _grain_table(float(sigma))
        kern.add_grain(color, seed, lut, k_min, out)

    return add_grain


@functools.lru_cache(maxsize=8)
def _grain_table(sigma: float) -> Any:
    return _kernels().grain_table(sigma)
