"""Ground-truth shortest paths, goal positions and start sampling."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from evaluation.ground_truth import GroundTruthSpace
from mapping.grid import OccupancyGrid


def _movingai(path: Path) -> np.ndarray:
    lines = path.read_text().splitlines()
    h = int(lines[1].split()[1])
    rows = lines[4:4 + h]
    return np.array([[ch not in ".GS" for ch in row] for row in rows])


def test_shortest_paths_match_moving_ai_optima(shared_dir: Path) -> None:
    blocked = _movingai(shared_dir / "data/movingai/arena.map")
    # our grids have row 0 at the lowest y; a Moving AI row r is simply grid row r here
    grid = OccupancyGrid(np.where(blocked, 100, 0).astype(np.int8), 1.0)
    space = GroundTruthSpace(grid, robot_radius_m=0.0)
    scen = (shared_dir / "data/movingai/arena.map.scen").read_text().splitlines()[1:]
    checked = 0
    for line in scen[::7]:
        f = line.split("\t")
        sx, sy, gx, gy, optimal = int(f[4]), int(f[5]), int(f[6]), int(f[7]), float(f[8])
        goal = space.object_goal((gx + 0.5, gy + 0.5), slack_m=0.0)
        assert goal.distance_m(gx + 0.5, gy + 0.5) == 0.0
        assert space.shortest_path_m((sx + 0.5, sy + 0.5), [goal]) == pytest.approx(optimal, abs=1e-4)  # 4 decimals
        checked += 1
    assert checked > 10


def test_goal_positions_keep_the_robot_clear_of_the_object() -> None:
    data = np.zeros((100, 100), dtype=np.int8)
    data[0] = data[-1] = data[:, 0] = data[:, -1] = 100
    data[45:55, 40:60] = 100  # a 1.0 x 0.5 m table at the centre (x 2.0..3.0, y 2.25..2.75)
    grid = OccupancyGrid(data, 0.05)
    space = GroundTruthSpace(grid, robot_radius_m=0.26, reachable_from=(0.5, 0.5))
    goal = space.object_goal((2.5, 2.5))
    gaps = np.minimum(np.abs(goal.xy[:, 1] - 2.5) - 0.25, np.inf)
    assert np.all(gaps > 0.26) and np.all(gaps < 0.26 + 0.05 + 0.15 + 1e-9)
    # both long sides of the symmetric table are goal positions
    assert (goal.xy[:, 1] > 2.5).any() and (goal.xy[:, 1] < 2.5).any()
    length = space.shortest_path_m((0.5, 2.5), [goal])
    assert 1.0 < length < math.hypot(2.0, 0.6) + 0.5


def test_every_side_of_a_table_with_its_extent_is_a_goal() -> None:
    data = np.zeros((100, 100), dtype=np.int8)
    data[0] = data[-1] = data[:, 0] = data[:, -1] = 100
    data[45:55, 40:60] = 100  # the same 1.0 x 0.5 m table
    space = GroundTruthSpace(OccupancyGrid(data, 0.05), robot_radius_m=0.26, reachable_from=(0.5, 0.5))
    goal = space.object_goal((2.5, 2.5), half_extent_xy=(0.5, 0.25))
    # nearness counts to the table's edge: beside its short ends (x < 2.0, x > 3.0) too
    assert (goal.xy[:, 0] < 2.0).any() and (goal.xy[:, 0] > 3.0).any() and (goal.xy[:, 1] > 2.75).any()
    assert goal.distance_m(1.65, 2.5) < 0.1  # 0.35 m before the short end


def test_random_starts_are_free_and_reproducible() -> None:
    data = np.zeros((60, 60), dtype=np.int8)
    data[0] = data[-1] = data[:, 0] = data[:, -1] = 100
    data[:, 30] = 100  # a wall cutting off the right half
    grid = OccupancyGrid(data, 0.05)
    space = GroundTruthSpace(grid, robot_radius_m=0.26, reachable_from=(0.5, 0.5))
    a = [space.sample_start(np.random.default_rng(4)) for _ in range(2)]
    assert a[0] == a[1]
    for p in (space.sample_start(np.random.default_rng(s)) for s in range(30)):
        assert space.is_free(p.x_m, p.y_m) and p.x_m < 1.5 - 0.26
    with pytest.raises(ValueError, match="not free space"):
        GroundTruthSpace(grid, robot_radius_m=0.26, reachable_from=(1.5, 0.5))


def test_goal_positions_see_the_object_not_through_a_wall() -> None:
    data = np.zeros((100, 100), dtype=np.int8)
    data[0] = data[-1] = data[:, 0] = data[:, -1] = 100
    data[60:62, :] = 100            # a wall at y 3.0..3.1 between two rooms
    data[60:62, 90:98] = 0          # with a door at x 4.5..4.9
    data[52:60, 40:60] = 100        # a couch against the wall, south side (y 2.6..3.0)
    grid = OccupancyGrid(data, 0.05)
    space = GroundTruthSpace(grid, robot_radius_m=0.26, reachable_from=(0.5, 0.5))
    goal = space.object_goal((2.5, 2.8), half_extent_xy=(0.5, 0.2))
    assert np.all(goal.xy[:, 1] < 3.0)  # the room side, though the far side of the wall is as near
