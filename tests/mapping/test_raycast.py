"""Ray casting kernels: the warm-up that keeps their first-use cost out of the first drive."""

from __future__ import annotations

import math

import numpy as np

from mapping import raycast


def test_warm_up_leaves_both_ray_kernels_compiled_for_the_types_the_mapper_uses() -> None:
    raycast.warm_up()
    assert raycast._cast_many.signatures and raycast._accumulate.signatures
    # the real callers then run on the already compiled code (no new specialisation)
    before = (len(raycast._cast_many.signatures), len(raycast._accumulate.signatures))
    occupied = np.zeros((20, 30), dtype=np.bool_)
    occupied[:, 25] = True
    ranges = raycast.cast_ranges(occupied, 0.1, (0.0, 0.0), 1.0, 1.0, np.array([0.0, math.pi]), 5.0)
    assert np.allclose(ranges, [1.5, 5.0])  # the wall 1.5 m ahead; nothing behind (leaves the grid: max range)
    free, hit = raycast.accumulate_rays((20, 30), (10.0, 10.0), np.array([[10.5, 25.5]]), np.array([True]))
    assert hit[10, 25] == 1 and free[10, 11:25].sum() == 14
    assert (len(raycast._cast_many.signatures), len(raycast._accumulate.signatures)) == before
