"""Ground truth that only evaluation may use: free space, goal positions, shortest paths.

All of it comes from the world's ground-truth occupancy grid (collision geometry), never
from what the robot mapped. The robot is a disc: a cell is a valid robot position when
its centre lies farther than the footprint radius from every occupied or unknown cell
(the configuration space).

* The *goal positions* of an object are the valid robot positions nearest to the
  object's centre that see it (no wall between; within ``slack_m`` of the nearest one, so
  that symmetric objects like a table have all their equally near sides counted).
* The *shortest path* (SPL's ``l_i``) is the 8-connected geodesic distance (diagonals
  sqrt(2), no corner cutting: the Moving AI rule) through valid positions from the start
  to the nearest goal position.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.sparse.csgraph import dijkstra

from mapping.grid import OccupancyGrid, free_space_graph
from semnav.geometry import Pose2D

__all__ = ["GroundTruthSpace", "ObjectGoal", "OBSTACLE_HEIGHT_M", "ground_truth_grid", "goal_of_object"]

OBSTACLE_HEIGHT_M = 0.6
"""Geometry from the floor up to this height blocks the robot (0.5 m tall; a table top at 0.75 m
does not): the same band the navigation's mapper and costmap use."""


def ground_truth_grid(world: object, resolution_m: float = 0.05) -> OccupancyGrid:
    """The world's ground-truth occupancy between the floor and :data:`OBSTACLE_HEIGHT_M`."""
    return world.occupancy_grid(resolution_m=resolution_m, z_min_m=0.05, z_max_m=OBSTACLE_HEIGHT_M)  # type: ignore[attr-defined]


@dataclass(frozen=True)
class ObjectGoal:
    """The goal positions of one object: cell indices (flat) and their (x, y)."""

    cells: NDArray[np.int64]
    xy: NDArray[np.float64]

    def distance_m(self, x_m: float, y_m: float) -> float:
        """Distance from a point to the nearest goal position (the navigation error)."""
        return float(np.min(np.hypot(self.xy[:, 0] - x_m, self.xy[:, 1] - y_m)))


def goal_of_object(space: GroundTruthSpace, obj: object) -> ObjectGoal:
    """:meth:`GroundTruthSpace.object_goal` for a ``sim.world.WorldObject`` (its box; on furniture or not)."""
    cx, cy, cz = obj.center_m  # type: ignore[attr-defined]
    sx, sy, sz = obj.size_m  # type: ignore[attr-defined]
    on_furniture = cz - sz / 2 > 0.1
    return space.object_goal((cx, cy), half_extent_xy=(sx / 2, sy / 2), ignore_m=0.35 if on_furniture else 0.05)


class GroundTruthSpace:
    """The configuration space of a disc robot on a ground-truth grid.

    Args:
        grid: ground-truth occupancy (:func:`ground_truth_grid`).
        robot_radius_m: footprint radius.
        clearance_m: extra margin for random start poses.
        reachable_from: keep only the free space connected to this point (the robot's
            spawn), so that no start or goal lies in a closed-off pocket.
    """

    def __init__(self, grid: OccupancyGrid, robot_radius_m: float, clearance_m: float = 0.1,
                 reachable_from: tuple[float, float] | None = None) -> None:
        self.grid = grid
        res = grid.resolution_m
        blocked = ~grid.free_mask()
        dist_m = ndimage.distance_transform_edt(~blocked) * res
        self._occupied = grid.occupied_mask()
        self.free = dist_m > robot_radius_m
        if reachable_from is not None:
            labels, _ = ndimage.label(self.free, structure=np.ones((3, 3), bool))
            r, c = grid.world_to_grid(*reachable_from)
            if not (bool(grid.in_bounds(r, c)) and labels[r, c] > 0):
                raise ValueError(f"the point {reachable_from} is not free space of the ground-truth grid")
            self.free = labels == labels[r, c]
        self.start_ok = self.free & (dist_m > robot_radius_m + clearance_m)
        self._graph = free_space_graph(self.free)

    def cell_of(self, x_m: float, y_m: float) -> int | None:
        """Flat index of the cell holding (x, y), or None when outside the grid."""
        r, c = self.grid.world_to_grid(x_m, y_m)
        if not bool(self.grid.in_bounds(r, c)):
            return None
        return int(r) * self.grid.width + int(c)

    def is_free(self, x_m: float, y_m: float) -> bool:
        cell = self.cell_of(x_m, y_m)
        return cell is not None and bool(self.free.flat[cell])

    def object_goal(self, center_xy: tuple[float, float], slack_m: float = 0.15,
                    half_extent_xy: tuple[float, float] = (0.0, 0.0), ignore_m: float = 0.05) -> ObjectGoal:
        """The valid robot positions nearest to an object (to its box) that can see it.

        A position sees the object when the straight line from it to the nearest point of
        the object's box (centre +- ``half_extent_xy``) crosses no occupied cell farther than
        ``ignore_m`` from the box: the far side of a wall is not "at" the couch against it.
        Objects standing on furniture pass a larger ``ignore_m`` (the furniture under them
        does not hide them). Without any such position, the nearest valid positions count.
        """
        rows, cols = np.nonzero(self.free)
        x, y = self.grid.grid_to_world(rows, cols)
        # nearness to the object's box, not its centre: every side of a table is "at" the table
        d = np.hypot(np.maximum(np.abs(x - center_xy[0]) - half_extent_xy[0], 0.0),
                     np.maximum(np.abs(y - center_xy[1]) - half_extent_xy[1], 0.0))
        order = np.argsort(d, kind="stable")
        keep: list[int] = []
        d_min = math.inf
        for k in order[:20_000]:
            if d[k] > d_min + slack_m:
                break
            if self._sees(x[k], y[k], center_xy, half_extent_xy, ignore_m):
                d_min = min(d_min, float(d[k]))
                keep.append(int(k))
        if not keep:
            keep = [int(k) for k in order if d[k] <= d[order[0]] + slack_m]
        idx = np.array(keep, dtype=np.int64)
        return ObjectGoal(rows[idx] * self.grid.width + cols[idx], np.stack([x[idx], y[idx]], axis=1))

    def _sees(self, x: float, y: float, c: tuple[float, float], half: tuple[float, float], ignore_m: float) -> bool:
        res = self.grid.resolution_m
        tx = min(max(x, c[0] - half[0]), c[0] + half[0])  # nearest point of the box
        ty = min(max(y, c[1] - half[1]), c[1] + half[1])
        n = max(2, int(math.hypot(tx - x, ty - y) / (res / 2)))
        t = np.linspace(0.0, 1.0, n)
        px, py = x + t * (tx - x), y + t * (ty - y)
        far = (np.abs(px - c[0]) > half[0] + ignore_m) | (np.abs(py - c[1]) > half[1] + ignore_m)
        r, cc = self.grid.world_to_grid(px[far], py[far])
        inside = self.grid.in_bounds(r, cc)
        return not bool(self._occupied[r[inside], cc[inside]].any())

    def shortest_path_m(self, start_xy: tuple[float, float], goals: list[ObjectGoal]) -> float:
        """Geodesic distance from the start to the nearest goal position of any of ``goals`` (inf if none)."""
        start = self.cell_of(*start_xy)
        if start is None or not self.free.flat[start]:
            r, c = np.nonzero(self.free)
            x, y = self.grid.grid_to_world(r, c)
            k = int(np.argmin(np.hypot(x - start_xy[0], y - start_xy[1])))
            start = int(r[k]) * self.grid.width + int(c[k])
        dist = dijkstra(self._graph, indices=start, directed=False)
        best = min((float(np.min(dist[g.cells])) for g in goals), default=math.inf)
        return best * self.grid.resolution_m

    def sample_start(self, rng: np.random.Generator) -> Pose2D:
        """A random pose on a free cell with clearance (uniform over such cells), random heading."""
        rows, cols = np.nonzero(self.start_ok)
        if rows.size == 0:
            raise ValueError("the ground-truth grid has no free cell with room for the robot")
        k = int(rng.integers(rows.size))
        x, y = self.grid.grid_to_world(rows[k], cols[k])
        return Pose2D(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
