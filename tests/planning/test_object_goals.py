"""Goal poses for objects: line of sight, approach radius, the easiest of the nearest sides, narrow passages."""

import math

import numpy as np

from mapping.grid import OccupancyGrid
from planning.astar import GlobalPlanner, PlannerParams, approach_cells, search_to_any
from planning.costmap import Costmap, CostmapParams
from planning.navigator import NavigatorParams
from semnav.geometry import Pose2D

RES = 0.05
CM = CostmapParams(inscribed_radius_m=0.30, inflation_radius_m=0.55)


def _walls(h_m: float, w_m: float) -> np.ndarray:
    data = np.zeros((round(h_m / RES), round(w_m / RES)), np.int8)
    data[:2, :] = data[-2:, :] = 100
    data[:, :2] = data[:, -2:] = 100
    return data


def _box(data: np.ndarray, x0: float, y0: float, x1: float, y1: float) -> None:
    data[round(y0 / RES):round(y1 / RES), round(x0 / RES):round(x1 / RES)] = 100


def _couch_behind_wall() -> OccupancyGrid:
    """A living room (y < 4) and a bedroom (y > 4.1) joined by a door far to the right; a couch
    (2 x 0.9 m) stands in the living room against the wall, with a low table 0.4 m in front of it:
    the free floor nearest to the couch's centre is the bedroom's, behind the wall."""
    data = _walls(7.0, 8.0)
    _box(data, 0.0, 4.0, 6.5, 4.1)           # the wall, door from x = 6.5 to 7.9
    _box(data, 2.0, 3.1, 4.0, 4.0)           # couch, centre (3.0, 3.55)
    _box(data, 2.3, 2.2, 3.7, 2.7)           # table in front of it
    return OccupancyGrid(data, RES)


def test_object_goal_sees_the_object_not_the_wall_behind_it():
    cm = Costmap(_couch_behind_wall(), CM)
    start = Pose2D(1.0, 1.0, 0.0)
    couch = (3.0, 3.55)
    plan = GlobalPlanner().plan(cm, start, target_xy=couch, tolerance_m=2.0)
    assert plan.ok, plan.message
    g = plan.goal
    assert g.y_m < 4.0, f"goal {g} is behind the wall"
    assert math.hypot(g.x_m - couch[0], g.y_m - couch[1]) <= 2.0
    # it faces the couch
    assert abs(math.remainder(g.yaw_rad - math.atan2(couch[1] - g.y_m, couch[0] - g.x_m), 2 * math.pi)) < 1e-6
    # without the line-of-sight test the nearest free floor is in the bedroom
    blind = GlobalPlanner(PlannerParams(line_of_sight=False)).plan(cm, start, target_xy=couch, tolerance_m=2.0)
    assert blind.ok and blind.goal.y_m > 4.1


def test_a_point_on_a_bed_is_reached_from_the_floor_beside_the_bed():
    """The teddy bear on a 2 x 1.6 m bed: the floor nearest to it is ~1.3 m away, beyond the old 1 m radius."""
    data = _walls(6.0, 6.0)
    _box(data, 0.0, 4.3, 2.0, 5.9)           # bed in the top-left corner, against both walls
    cm = Costmap(OccupancyGrid(data, RES), CM)
    teddy = (0.9, 5.3)
    planner = GlobalPlanner()
    start = Pose2D(4.0, 1.0, 0.0)
    assert NavigatorParams().approach_radius_m >= 1.5
    plan = planner.plan(cm, start, target_xy=teddy, tolerance_m=NavigatorParams().approach_radius_m)
    assert plan.ok, plan.message
    d = math.hypot(plan.goal.x_m - teddy[0], plan.goal.y_m - teddy[1])
    assert 1.0 < d < 1.5  # beside the bed, as near the teddy as the floor allows
    assert not planner.plan(cm, start, target_xy=teddy, tolerance_m=1.0).ok


def test_of_equally_near_sides_the_goal_is_the_one_easy_to_reach():
    """A fridge against the east wall: its west side (0.60 m from its centre) lies in a pocket behind
    a partition, its south side (0.67 m) in the open in front of the robot. Both are 'at the fridge'
    (within goal_slack_m); the goal is the one that is cheaper to get to."""
    data = _walls(6.0, 6.0)
    _box(data, 5.2, 3.1, 6.0, 3.9)            # fridge, centre (5.6, 3.5)
    _box(data, 0.0, 3.9, 5.2, 4.0)            # a wall along its north side
    _box(data, 4.0, 2.1, 4.1, 3.9)            # the partition west of it
    cm = Costmap(OccupancyGrid(data, RES), CM)
    fridge, start = (5.6, 3.5), Pose2D(5.0, 1.0, 0.0)
    plan = GlobalPlanner().plan(cm, start, target_xy=fridge, tolerance_m=2.0)
    nearest = GlobalPlanner(PlannerParams(goal_slack_m=0.0)).plan(cm, start, target_xy=fridge, tolerance_m=2.0)
    assert plan.ok and nearest.ok, (plan.message, nearest.message)
    assert nearest.goal.x_m < 5.2 < plan.goal.x_m and plan.goal.y_m < 3.1  # west side vs south side
    assert plan.length_m < 0.8 * nearest.length_m
    d_nearest = math.hypot(nearest.goal.x_m - fridge[0], nearest.goal.y_m - fridge[1])
    d = math.hypot(plan.goal.x_m - fridge[0], plan.goal.y_m - fridge[1])
    assert d <= d_nearest + PlannerParams().goal_slack_m + 1e-9


def test_a_wider_way_round_is_taken_over_a_narrow_passage():
    """Two ways from left to right: a 0.70 m gap straight ahead, and a 1.2 m gap 3 m aside."""
    data = _walls(8.0, 6.0)
    _box(data, 2.9, 0.0, 3.1, 8.0)            # a wall across the room at x = 3
    data[round(2.65 / RES):round(3.35 / RES), round(2.9 / RES):round(3.1 / RES)] = 0  # 0.70 m gap at y = 3
    data[round(5.4 / RES):round(6.6 / RES), round(2.9 / RES):round(3.1 / RES)] = 0    # 1.2 m gap at y = 6
    cm = Costmap(OccupancyGrid(data, RES), CM)
    start, goal = Pose2D(1.0, 3.0, 0.0), Pose2D(5.0, 3.0, 0.0)

    def crossing_y(params: PlannerParams) -> float:
        plan = GlobalPlanner(params).plan(cm, start, goal=goal)
        assert plan.ok, plan.message
        return float(plan.path[np.argmin(np.abs(plan.path[:, 0] - 3.0)), 1])

    assert crossing_y(PlannerParams()) > 5.4
    assert abs(crossing_y(PlannerParams(narrow_weight=0.0)) - 3.0) < 0.2


def test_approach_cells_and_search_to_any_on_a_tiny_grid():
    lethal = np.zeros((9, 9), bool)
    lethal[4, 4] = True                       # the object
    lethal[:, 7] = True                       # a wall to its right
    traversable = ~lethal
    cells, dist, sees = approach_cells(traversable, lethal, (0, 0), (4.5, 4.5), 4.0, see_through_cells=0.0)
    assert sees and len(cells) > 0
    assert not (cells[:, 1] == 8).any()       # behind the wall: not reachable from the start
    # the cheapest of several goals, each with an extra cost for ending there
    goals = np.array([[0, 6], [6, 0]])
    path = search_to_any(lethal, (0, 0), goals, np.array([0.0, 3.0]), np.ones((9, 9)))
    assert tuple(path.cells[-1]) == (0, 6) and path.cost == 6.0
    path = search_to_any(lethal, (0, 0), goals, np.array([3.0, 0.0]), np.ones((9, 9)))
    assert tuple(path.cells[-1]) == (6, 0)


def test_an_object_goal_keeps_a_margin_from_obstacles_where_the_floor_allows():
    """A box against a wall, in a 0.65 m gap between the wall and a bench: the cells just outside
    the inscribed radius would do, but with a margin the goal is taken where the robot has that
    much more room (at the inscribed radius it can touch: the grid is coarser than that)."""
    data = _walls(5.0, 6.0)
    _box(data, 2.0, 4.0, 6.0, 4.1)           # wall across the room's top at y = 4.0
    _box(data, 2.6, 2.95, 3.9, 3.35)         # a bench below it: a 0.65 m gap from y = 3.35 to 4.0
    _box(data, 3.2, 3.85, 3.3, 4.0)          # the target: a small box against the wall, in the gap
    cm = Costmap(OccupancyGrid(data, RES), CM)
    target, start = (3.25, 3.9), Pose2D(1.0, 1.0, 0.0)

    def goal_clearance(margin: float) -> float:
        plan = GlobalPlanner(PlannerParams(goal_margin_m=margin)).plan(cm, start, target_xy=target, tolerance_m=1.5)
        assert plan.ok, plan.message
        return float(cm.clearance[cm.world_to_cell(plan.goal.x_m, plan.goal.y_m)])

    tight, roomy = goal_clearance(0.0), goal_clearance(0.10)  # the gap's middle row is 0.35 m from both sides
    assert tight < CM.inscribed_radius_m + 0.10 <= roomy
