"""Frontier detection used by the mapping tour."""

from __future__ import annotations

import numpy as np

from mapping.grid import OccupancyGrid
from semnav.geometry import Pose2D
from skills.tour import frontier_targets


def test_frontiers_are_free_cells_beside_unknown() -> None:
    data = np.full((40, 60), -1, dtype=np.int8)
    data[5:35, 5:30] = 0            # a known free room
    data[5:35, 5] = 100             # its left wall
    grid = OccupancyGrid(data, 0.1, Pose2D(1.0, 2.0, 0.0))
    targets = frontier_targets(grid, min_cells=3)
    assert targets, "the open sides of the room are frontiers"
    for x, y, size in targets:
        row, col = grid.world_to_grid(x, y)
        assert grid.data[row, col] == 0 and size >= 3
        assert (grid.data[max(row - 1, 0):row + 2, max(col - 1, 0):col + 2] == -1).any()


def test_fully_known_map_has_no_frontier() -> None:
    data = np.zeros((20, 20), dtype=np.int8)
    data[0] = data[-1] = data[:, 0] = data[:, -1] = 100
    assert frontier_targets(OccupancyGrid(data, 0.05)) == []


def _two_rooms_with_a_narrow_door() -> OccupancyGrid:
    """Two 3 x 3 m rooms side by side (0.05 m cells), joined by a 0.7 m door in the wall at x = 3 m."""
    data = np.zeros((60, 120), dtype=np.int8)
    data[0] = data[-1] = data[:, 0] = data[:, -1] = 100
    data[:, 60] = 100
    data[25:39, 60] = 0  # the door: 14 cells = 0.7 m
    data[:, 90] = 100    # a third room, sealed off
    return OccupancyGrid(data, 0.05)


def test_coverage_goes_through_a_door_narrower_than_the_point_clearance() -> None:
    from skills.tour import coverage_waypoints

    grid = _two_rooms_with_a_narrow_door()
    points = coverage_waypoints(grid, (1.0, 1.5), spacing_m=1.5, min_clearance_m=0.5, passage_clearance_m=0.3)
    xs = [x for x, _ in points]
    assert any(x < 3.0 for x in xs) and any(3.0 < x < 4.5 for x in xs), "both connected rooms are covered"
    assert all(x < 4.5 for x in xs), "the sealed room is not reachable"
    free = grid.free_mask()
    for x, y in points:
        r, c = grid.world_to_grid(x, y)
        assert free[r, c]
    # the first room is finished before the robot goes through the door
    sides = [x > 3.0 for x in xs]
    assert sides == sorted(sides)


def test_coverage_with_the_old_connectivity_misses_the_room_behind_the_door() -> None:
    from skills.tour import coverage_waypoints

    grid = _two_rooms_with_a_narrow_door()
    points = coverage_waypoints(grid, (1.0, 1.5), spacing_m=1.5, min_clearance_m=0.5, passage_clearance_m=0.5)
    assert all(x < 3.0 for x in (p[0] for p in points))
