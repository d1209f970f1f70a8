"""A layered 2-D costmap in the manner of Nav2's ``costmap_2d``.

Layers, combined by taking the maximum:

* **static**: the occupied (and, unless allowed, unknown) cells of the known map;
* **obstacle**: marks from live depth: points between ``min_obstacle_height_m`` and
  ``max_obstacle_height_m`` within ``obstacle_max_range_m`` mark their cell; every ray
  from the camera to a depth point (floor points included) clears the cells it crosses
  (``raytrace_max_range_m``), so obstacles that moved away disappear;
* **inflation**: around every lethal cell, cells within the robot's inscribed radius get
  ``INSCRIBED`` (the robot centre there collides) and cells up to ``inflation_radius_m``
  get ``252 * exp(-cost_scaling_factor * (d - inscribed_radius_m))`` as in Nav2's
  InflationLayer.

Cost values follow Nav2: 0 free, 1..252 inflated, 253 inscribed, 254 lethal,
255 unknown.
"""

from __future__ import annotations

import logging

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field
from scipy import ndimage

from mapping.grid import OccupancyGrid
from mapping.raycast import accumulate_rays, frame_points_in
from robot.interface import RGBDFrame

__all__ = ["Costmap", "CostmapParams", "FREE_COST", "INSCRIBED", "LETHAL", "NO_INFORMATION", "MAX_NON_OBSTACLE"]

log = logging.getLogger(__name__)

FREE_COST = 0
MAX_NON_OBSTACLE = 252
INSCRIBED = 253
LETHAL = 254
NO_INFORMATION = 255


class CostmapParams(BaseModel):
    """Costmap settings (names as in Nav2 where there is one)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    inscribed_radius_m: float = Field(0.26, gt=0.0, description="robot radius; Pioneer-3DX ~0.26 m")
    inflation_radius_m: float = Field(0.55, gt=0.0)
    cost_scaling_factor: float = Field(3.0, gt=0.0, description="1/m, exponential decay rate")
    occupied_threshold: int = Field(65, ge=1, le=100, description="static cells >= this are lethal")
    unknown_is_lethal: bool = Field(True, description="unknown static cells block the planner")
    min_obstacle_height_m: float = Field(0.05, description="depth points below are floor")
    max_obstacle_height_m: float = Field(0.6, description="points above are overhangs the robot (0.5 m) passes under")
    obstacle_max_range_m: float = Field(3.0, gt=0.0)
    raytrace_max_range_m: float = Field(3.5, gt=0.0)
    pixel_stride: int = Field(4, ge=1, le=32, description="use every n-th depth pixel")


class Costmap:
    """Static + obstacle + inflation layers over one grid.

    Args:
        static_map: the known map; its resolution and origin are the costmap's.
        params: layer settings.
    """

    def __init__(self, static_map: OccupancyGrid, params: CostmapParams | None = None) -> None:
        self.params = params or CostmapParams()
        if self.params.inflation_radius_m < self.params.inscribed_radius_m:
            raise ValueError(f"inflation_radius_m ({self.params.inflation_radius_m}) must be >= "
                             f"inscribed_radius_m ({self.params.inscribed_radius_m})")
        self.grid = static_map
        self._static_lethal = static_map.data >= self.params.occupied_threshold
        self._unknown = static_map.data < 0
        self._obstacles = np.zeros(static_map.data.shape, dtype=np.bool_)
        self._costs: NDArray[np.uint8] | None = None
        self._clearance: NDArray[np.float64] | None = None

    # ----------------------------------------------------------------- geometry
    @property
    def resolution_m(self) -> float:
        return self.grid.resolution_m

    @property
    def shape(self) -> tuple[int, int]:
        return self.grid.data.shape  # type: ignore[return-value]

    def world_to_cell(self, x_m: float, y_m: float) -> tuple[int, int]:
        r, c = self.grid.world_to_grid(x_m, y_m)
        return int(r), int(c)

    def cell_to_world(self, row: int, col: int) -> tuple[float, float]:
        x, y = self.grid.grid_to_world(row, col)
        return float(x), float(y)

    def in_bounds(self, row: int, col: int) -> bool:
        return 0 <= row < self.shape[0] and 0 <= col < self.shape[1]

    # ----------------------------------------------------------------- layers
    @property
    def obstacle_layer(self) -> NDArray[np.bool_]:
        """Cells marked by live depth (read-only view)."""
        view = self._obstacles.view()
        view.flags.writeable = False
        return view

    def lethal_mask(self) -> NDArray[np.bool_]:
        lethal = self._static_lethal | self._obstacles
        if self.params.unknown_is_lethal:
            lethal = lethal | (self._unknown & ~self._obstacles)
        return lethal

    @property
    def costs(self) -> NDArray[np.uint8]:
        """(H, W) uint8 Nav2 costs of the combined layers (cached until a layer changes)."""
        if self._costs is None:
            self._costs = self._inflate()
        return self._costs

    @property
    def clearance(self) -> NDArray[np.float64]:
        """(H, W) metres from each cell centre to the nearest blocking cell's centre (0 on them).

        The inflation is a function of it; the controller uses it where the costs are flat
        (every cell within the inscribed radius costs ``INSCRIBED``).
        """
        if self._costs is None or self._clearance is None:
            self._costs = self._inflate()
        assert self._clearance is not None
        return self._clearance

    def clearances_at(self, x_m: NDArray[np.float64], y_m: NDArray[np.float64]) -> NDArray[np.float64]:
        """Vectorised :attr:`clearance` at world points; 0 outside the map."""
        r, c = self.grid.world_to_grid(x_m, y_m)
        ok = self.grid.in_bounds(r, c)
        out = np.zeros(np.shape(r), dtype=np.float64)
        out[ok] = self.clearance[r[ok], c[ok]]
        return out

    def _inflate(self) -> NDArray[np.uint8]:
        p = self.params
        lethal = self._static_lethal | self._obstacles
        blocking = lethal | (self._unknown if p.unknown_is_lethal else np.zeros_like(lethal))
        costs = np.zeros(lethal.shape, dtype=np.uint8)
        self._clearance = np.full(lethal.shape, np.inf)
        if blocking.any():
            dist_m = ndimage.distance_transform_edt(~blocking) * self.resolution_m
            self._clearance = dist_m
            decay = MAX_NON_OBSTACLE * np.exp(-p.cost_scaling_factor * (dist_m - p.inscribed_radius_m))
            infl = np.where(dist_m <= p.inflation_radius_m, np.minimum(decay, MAX_NON_OBSTACLE), 0.0)
            costs = infl.astype(np.uint8)
            costs[dist_m <= p.inscribed_radius_m] = INSCRIBED
        costs[lethal] = LETHAL
        if not p.unknown_is_lethal:
            costs[self._unknown & ~lethal & (costs == 0)] = NO_INFORMATION
        else:
            costs[self._unknown & ~lethal] = LETHAL
        return costs

    def cost_at(self, x_m: float, y_m: float) -> int:
        """Cost of the cell holding (x, y); LETHAL outside the map."""
        r, c = self.world_to_cell(x_m, y_m)
        if not self.in_bounds(r, c):
            return LETHAL
        return int(self.costs[r, c])

    def costs_at(self, x_m: NDArray[np.float64], y_m: NDArray[np.float64]) -> NDArray[np.uint8]:
        """Vectorised :meth:`cost_at`."""
        r, c = self.grid.world_to_grid(x_m, y_m)
        ok = self.grid.in_bounds(r, c)
        out = np.full(np.shape(r), LETHAL, dtype=np.uint8)
        out[ok] = self.costs[r[ok], c[ok]]
        return out

    def update_from_depth(self, frame: RGBDFrame, T_map_base: NDArray[np.float64]) -> int:
        """Mark and clear the obstacle layer from one depth frame.

        Args:
            frame: the RGB-D frame (its ``T_base_camera`` places the camera).
            T_map_base: 4x4 pose of ``base_link`` in ``map`` when the frame was taken.

        Returns:
            how many cells are marked after the update.
        """
        p = self.params
        pts, cam = frame_points_in(frame, T_map_base, stride=p.pixel_stride, max_m=p.raytrace_max_range_m + 1.0)
        if pts.shape[0] == 0:
            return int(self._obstacles.sum())
        d_xy = np.hypot(pts[:, 0] - cam[0], pts[:, 1] - cam[1])
        z = pts[:, 2]  # height above the floor (map z = 0)
        is_obstacle = (z >= p.min_obstacle_height_m) & (z <= p.max_obstacle_height_m)
        res, ox, oy = self.resolution_m, self.grid.origin.x_m, self.grid.origin.y_m
        # clearing: every ray up to raytrace range (points above the band still clear below them)
        clip = np.minimum(1.0, p.raytrace_max_range_m / np.maximum(d_xy, 1e-9))
        end_x = cam[0] + (pts[:, 0] - cam[0]) * clip
        end_y = cam[1] + (pts[:, 1] - cam[1]) * clip
        end_rc = np.stack([(end_y - oy) / res, (end_x - ox) / res], axis=1)
        mark = is_obstacle & (d_xy <= p.obstacle_max_range_m)
        free, hit = accumulate_rays(self.shape, ((cam[1] - oy) / res, (cam[0] - ox) / res), end_rc, mark)
        self._obstacles[(free > 0) & (hit == 0)] = False
        self._obstacles[hit > 0] = True
        self._obstacles &= ~self._static_lethal  # the static layer already has those
        self._costs = None
        return int(self._obstacles.sum())

    def mark_obstacles(self, x_m: NDArray[np.float64], y_m: NDArray[np.float64]) -> None:
        """Mark the cells holding these points (e.g. an obstacle reported by a bumper)."""
        r, c = self.grid.world_to_grid(np.atleast_1d(x_m), np.atleast_1d(y_m))
        ok = self.grid.in_bounds(r, c)
        self._obstacles[r[ok], c[ok]] = True
        self._costs = None

    def clear(self, keep_around: tuple[float, float] | None = None, keep_radius_m: float = 0.0) -> None:
        """Forget the obstacles seen by depth (the static layer stays): the recovery action.

        With ``keep_around`` (x, y) and ``keep_radius_m`` > 0, marks within that radius stay,
        like Nav2's ClearCostmapExceptRegion: a forward-looking camera cannot re-see what is
        beside or behind the robot, so that memory is kept.
        """
        if keep_around is None or keep_radius_m <= 0:
            self._obstacles[:] = False
        else:
            rr, cc = np.nonzero(self._obstacles)
            x, y = self.grid.grid_to_world(rr, cc)
            far = np.hypot(np.asarray(x) - keep_around[0], np.asarray(y) - keep_around[1]) > keep_radius_m
            self._obstacles[rr[far], cc[far]] = False
        self._costs = None
        log.info("costmap cleared (kept marks within %.2f m)", keep_radius_m)

    def as_grid(self) -> OccupancyGrid:
        """The combined costs as an OccupancyGrid (0..100, -1 unknown), e.g. to draw or publish."""
        c = self.costs.astype(np.int16)
        data = np.where(c == NO_INFORMATION, -1, np.round(c * 100 / LETHAL)).astype(np.int8)
        return OccupancyGrid(data, self.resolution_m, self.grid.origin)
