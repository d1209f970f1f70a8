"""Cost-aware 8-connected A* on a grid, compiled with numba.

The search follows Hart, Nilsson and Raphael (1968) with the octile heuristic: moves to
the 8 neighbours cost their length (1 or sqrt(2) cells) times the multiplier of the
cell entered; a diagonal move is allowed only when both cells it passes between are free
(no corner cutting, the Moving AI benchmark rule). With all multipliers 1 the result is
the optimal octile path length. The heuristic is the octile distance times the smallest
multiplier, so it is consistent and every cell is expanded at most once.

Ties on ``f = g + h`` are broken towards the larger ``g`` (smaller ``h``), which keeps
the search narrow on open maps without changing the optimum.
"""

from __future__ import annotations

import enum
import logging
import math
from dataclasses import dataclass, field

import numba
import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field
from scipy import ndimage

from planning.costmap import INSCRIBED, LETHAL, NO_INFORMATION, Costmap
from semnav.geometry import Pose2D

log = logging.getLogger(__name__)

__all__ = ["GridPath", "astar_grid", "search_to_any", "octile_distance", "PlanStatus", "PlanResult",
           "PlannerParams", "GlobalPlanner", "resolve_goal", "approach_cells", "shortcut_path"]

SQRT2 = math.sqrt(2.0)
_DR = np.array([-1, 1, 0, 0, -1, -1, 1, 1], dtype=np.int64)
_DC = np.array([0, 0, -1, 1, -1, 1, -1, 1], dtype=np.int64)


@dataclass(frozen=True, eq=False)
class GridPath:
    """A path found on a grid.

    Attributes:
        cells: (N, 2) int64 (row, col) from start to goal; empty when none was found.
        cost: sum of move costs (cells; equals the octile length with unit multipliers);
            ``inf`` when no path exists.
        expanded: how many cells the search closed.
    """

    cells: NDArray[np.int64]
    cost: float
    expanded: int

    @property
    def found(self) -> bool:
        return bool(np.isfinite(self.cost))


def octile_distance(dr: float, dc: float) -> float:
    """Octile distance of a (row, col) offset, in cells."""
    a, b = abs(dr), abs(dc)
    return max(a, b) + (SQRT2 - 1.0) * min(a, b)


@numba.njit(cache=True, inline="always")
def _less(fa: float, ha: float, fb: float, hb: float) -> bool:
    return fa < fb or (fa == fb and ha < hb)


@numba.njit(cache=True)
def _search(blocked, mult, h_scale, s_r, s_c, g_r, g_c, dr, dc, goal_cost):  # pragma: no cover - compiled
    """A* to the goal cells (``goal_cost`` finite: the cost of ending there), heuristic towards (g_r, g_c).

    With one goal (cost 0) and ``h_scale`` the smallest multiplier this is plain A*; with a
    set of goals and ``h_scale`` 0 it is Dijkstra that returns the goal of least
    ``g + goal_cost`` (it stops once no cheaper one can be popped).
    """
    height, width = blocked.shape
    n = height * width
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    cap = 1024
    heap_f = np.empty(cap)
    heap_h = np.empty(cap)
    heap_v = np.empty(cap, dtype=np.int64)
    size = 0
    start = s_r * width + s_c
    goal = -1
    best_total = np.inf
    sq2m1 = math.sqrt(2.0) - 1.0

    g[start] = 0.0
    ar, ac = abs(s_r - g_r), abs(s_c - g_c)
    h0 = (max(ar, ac) + sq2m1 * min(ar, ac)) * h_scale
    heap_f[0], heap_h[0], heap_v[0] = h0, h0, start
    size = 1
    expanded = 0
    while size > 0:
        # pop the minimum
        cur = heap_v[0]
        size -= 1
        if size > 0:
            lf, lh, lv = heap_f[size], heap_h[size], heap_v[size]
            i = 0
            while True:
                child = 2 * i + 1
                if child >= size:
                    break
                if child + 1 < size and _less(heap_f[child + 1], heap_h[child + 1], heap_f[child], heap_h[child]):
                    child += 1
                if _less(heap_f[child], heap_h[child], lf, lh):
                    heap_f[i], heap_h[i], heap_v[i] = heap_f[child], heap_h[child], heap_v[child]
                    i = child
                else:
                    break
            heap_f[i], heap_h[i], heap_v[i] = lf, lh, lv
        if closed[cur]:
            continue
        if g[cur] >= best_total:
            break  # no goal popped from here on can end cheaper
        closed[cur] = True
        expanded += 1
        if goal_cost[cur] < np.inf:
            total = g[cur] + goal_cost[cur]
            if total < best_total:
                best_total = total
                goal = cur
            if h_scale > 0.0:
                break
        r = cur // width
        c = cur - r * width
        gc = g[cur]
        for k in range(8):
            nr = r + dr[k]
            nc = c + dc[k]
            if nr < 0 or nr >= height or nc < 0 or nc >= width:
                continue
            if blocked[nr, nc]:
                continue
            step = 1.0
            if k >= 4:
                if blocked[r, nc] or blocked[nr, c]:
                    continue
                step = math.sqrt(2.0)
            nb = nr * width + nc
            if closed[nb]:
                continue
            ng = gc + step * mult[nr, nc]
            if ng < g[nb]:
                g[nb] = ng
                parent[nb] = cur
                ar, ac = abs(nr - g_r), abs(nc - g_c)
                hh = (max(ar, ac) + sq2m1 * min(ar, ac)) * h_scale
                ff = ng + hh
                if size == cap:
                    cap *= 2
                    nf = np.empty(cap)
                    nh = np.empty(cap)
                    nv = np.empty(cap, dtype=np.int64)
                    nf[:size] = heap_f[:size]
                    nh[:size] = heap_h[:size]
                    nv[:size] = heap_v[:size]
                    heap_f, heap_h, heap_v = nf, nh, nv
                i = size
                size += 1
                while i > 0:
                    par = (i - 1) // 2
                    if _less(ff, hh, heap_f[par], heap_h[par]):
                        heap_f[i], heap_h[i], heap_v[i] = heap_f[par], heap_h[par], heap_v[par]
                        i = par
                    else:
                        break
                heap_f[i], heap_h[i], heap_v[i] = ff, hh, nb
    if goal < 0:
        return np.empty(0, dtype=np.int64), np.inf, expanded
    count = 1
    v = goal
    while v != start:
        v = parent[v]
        count += 1
    out = np.empty(count, dtype=np.int64)
    v = goal
    for j in range(count - 1, -1, -1):
        out[j] = v
        v = parent[v]
    return out, g[goal], expanded


def astar_grid(blocked: NDArray[np.bool_], start_rc: tuple[int, int], goal_rc: tuple[int, int],
               multiplier: NDArray[np.float64] | None = None) -> GridPath:
    """Shortest 8-connected path on a grid, without corner cutting.

    Args:
        blocked: (H, W) bool, True where the robot centre may not be.
        start_rc, goal_rc: (row, col) cells; both must be in bounds and not blocked.
        multiplier: (H, W) float >= 1, the cost factor of entering each cell; ``None``
            means unit costs (plain octile distances).

    Returns:
        The path and its cost in cells (times the multipliers).

    Raises:
        ValueError: when the shapes differ, a multiplier is below 1, or the start or goal
            is outside the grid or blocked.
    """
    blocked = np.ascontiguousarray(blocked, dtype=np.bool_)
    if blocked.ndim != 2:
        raise ValueError(f"blocked must be 2-D, got shape {blocked.shape}")
    if multiplier is None:
        mult = np.ones(blocked.shape)
        h_scale = 1.0
    else:
        mult = np.ascontiguousarray(multiplier, dtype=np.float64)
        if mult.shape != blocked.shape:
            raise ValueError(f"multiplier shape {mult.shape} differs from blocked shape {blocked.shape}")
        free_mult = mult[~blocked]
        h_scale = float(free_mult.min()) if free_mult.size else 1.0
        if h_scale < 1.0 - 1e-12 or not np.isfinite(h_scale):
            raise ValueError(f"cell cost multipliers must be finite and >= 1, found {h_scale}")
    h, w = blocked.shape
    for name, (r, c) in (("start", start_rc), ("goal", goal_rc)):
        if not (0 <= r < h and 0 <= c < w):
            raise ValueError(f"{name} cell {(r, c)} is outside the {h}x{w} grid")
        if blocked[r, c]:
            raise ValueError(f"{name} cell {(r, c)} is blocked")
    goal_cost = np.full(h * w, np.inf)
    goal_cost[int(goal_rc[0]) * w + int(goal_rc[1])] = 0.0
    flat, cost, expanded = _search(blocked, mult, h_scale, int(start_rc[0]), int(start_rc[1]),
                                   int(goal_rc[0]), int(goal_rc[1]), _DR, _DC, goal_cost)
    cells = np.stack([flat // w, flat % w], axis=1) if flat.size else np.empty((0, 2), np.int64)
    return GridPath(cells.astype(np.int64), float(cost), int(expanded))


def search_to_any(blocked: NDArray[np.bool_], start_rc: tuple[int, int], goal_cells: NDArray[np.int64],
                  goal_costs: NDArray[np.float64], multiplier: NDArray[np.float64]) -> GridPath:
    """The cheapest path to any of ``goal_cells`` ((N, 2) row, col), ending there costing ``goal_costs`` more.

    Dijkstra from the start (it stops as soon as no goal can end cheaper), so the goal it
    returns minimises path cost + goal cost: e.g. the approach pose of an object that is
    easiest to get to. ``GridPath.cost`` is the path cost alone.
    """
    blocked = np.ascontiguousarray(blocked, dtype=np.bool_)
    h, w = blocked.shape
    goal_cost = np.full(h * w, np.inf)
    if goal_cells.shape[0]:
        goal_cost[goal_cells[:, 0] * w + goal_cells[:, 1]] = np.asarray(goal_costs, dtype=np.float64)
    flat, cost, expanded = _search(blocked, np.ascontiguousarray(multiplier, dtype=np.float64), 0.0,
                                   int(start_rc[0]), int(start_rc[1]), 0, 0, _DR, _DC, goal_cost)
    cells = np.stack([flat // w, flat % w], axis=1) if flat.size else np.empty((0, 2), np.int64)
    return GridPath(cells.astype(np.int64), float(cost), int(expanded))


# --------------------------------------------------------------------------- planner on a costmap


class PlanStatus(enum.Enum):
    """Why a plan was (not) made."""

    OK = "ok"
    START_OUTSIDE_MAP = "start_outside_map"
    START_IN_OBSTACLE = "start_in_obstacle"
    GOAL_OUTSIDE_MAP = "goal_outside_map"
    GOAL_IN_OBSTACLE = "goal_in_obstacle"
    NO_REACHABLE_GOAL = "no_reachable_goal"
    NO_PATH = "no_path"


@dataclass(frozen=True, eq=False)
class PlanResult:
    """The global planner's answer.

    Attributes:
        path: (N, 3) poses (x_m, y_m, yaw_rad) in ``map`` from start to goal; empty on failure.
        cost: the A* cost of the raw cell path (cells x multipliers); ``inf`` on failure.
        status: ``OK`` or the reason it failed.
        message: a sentence a person can read.
        goal: the goal actually planned to (differs from the request when it was resolved
            to the nearest reachable pose); ``None`` on failure.
        length_m: metric length of ``path``.
        expanded: cells the search closed.
    """

    path: NDArray[np.float64]
    cost: float
    status: PlanStatus
    message: str
    goal: Pose2D | None = None
    length_m: float = math.inf
    expanded: int = 0
    cells: NDArray[np.int64] = field(default_factory=lambda: np.empty((0, 2), np.int64))

    @property
    def ok(self) -> bool:
        return self.status is PlanStatus.OK


class PlannerParams(BaseModel):
    """Global planner settings."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    cost_weight: float = Field(3.0, ge=0.0, description="multiplier = 1 + cost_weight * cost/252")
    narrow_cost: int = Field(210, ge=1, le=252,
                             description="cells this costly (within ~6 cm of the inscribed radius) are a narrow "
                                         "passage")
    narrow_weight: float = Field(15.0, ge=0.0, description="extra multiplier there: take a wider way if there is one")
    smooth: bool = True
    goal_tolerance_m: float = Field(0.5, ge=0.0, description="how far a blocked goal may move")
    start_escape_m: float = Field(0.35, ge=0.0, description="how far a blocked start may move")
    waypoint_spacing_m: float = Field(0.05, gt=0.0)
    line_of_sight: bool = Field(True, description="object goals: the pose must see the object (no other obstacle "
                                                  "between)")
    see_through_margin_m: float = Field(0.05, ge=0.0,
                                        description="object goals: obstacle cells this far beyond the object's own "
                                                    "depth still count as the object")
    goal_slack_m: float = Field(0.10, ge=0.0,
                                description="object goals: poses this much farther than the nearest one are as good")
    goal_cost_weight: float = Field(10.0, ge=0.0,
                                    description="object goals: a goal cell's cost/252 adds this many cells of path")
    goal_margin_m: float = Field(0.05, ge=0.0,
                                 description="object goals: poses at least this much farther from obstacles than the "
                                             "robot's radius are taken when there are any (a cell just outside the "
                                             "inscribed radius can still touch: the grid is coarser than that)")


@numba.njit(cache=True)
def _segment_cost(blocked, mult, r0, c0, r1, c1):  # pragma: no cover - compiled
    """Cost of the straight segment between two cell centres; inf if it touches a blocked cell."""
    dr = r1 - r0
    dc = c1 - c0
    length = math.sqrt(dr * dr + dc * dc)
    n = int(math.ceil(length * 4.0)) + 1
    total = 0.0
    for i in range(n + 1):
        t = i / n
        rr = r0 + 0.5 + dr * t
        cc = c0 + 0.5 + dc * t
        # sample a small cross so that the segment never slips between two diagonal cells
        for k in range(5):
            er = 0.0
            ec = 0.0
            if k == 1:
                er = 0.49
            elif k == 2:
                er = -0.49
            elif k == 3:
                ec = 0.49
            elif k == 4:
                ec = -0.49
            r = int(math.floor(rr + er))
            c = int(math.floor(cc + ec))
            if r < 0 or c < 0 or r >= blocked.shape[0] or c >= blocked.shape[1] or blocked[r, c]:
                return np.inf
        r = int(math.floor(rr))
        c = int(math.floor(cc))
        total += mult[r, c] * (length / n if i > 0 else 0.0)
    return total


@numba.njit(cache=True)
def _shortcut(blocked, mult, cells, cum_cost):  # pragma: no cover - compiled
    n = cells.shape[0]
    keep = np.zeros(n, dtype=np.bool_)
    keep[0] = True
    keep[n - 1] = True
    anchor = 0
    j = 1
    while j < n - 1:
        c = _segment_cost(blocked, mult, cells[anchor, 0], cells[anchor, 1], cells[j + 1, 0], cells[j + 1, 1])
        if c <= (cum_cost[j + 1] - cum_cost[anchor]) * (1.0 + 1e-9) + 1e-9:
            j += 1
        else:
            keep[j] = True
            anchor = j
            j += 1
    return keep


def shortcut_path(blocked: NDArray[np.bool_], multiplier: NDArray[np.float64],
                  cells: NDArray[np.int64]) -> NDArray[np.int64]:
    """Drop waypoints of a cell path where a straight segment is free and no costlier.

    A greedy line-of-sight pass (as in Theta*-style post-smoothing): from each kept
    waypoint, the segment is extended while it crosses no blocked cell and its cost along
    the multipliers does not exceed that of the cell path it replaces.
    """
    if cells.shape[0] <= 2:
        return cells
    steps = np.diff(cells, axis=0)
    step_len = np.where(np.abs(steps).sum(axis=1) == 2, SQRT2, 1.0)
    cum = np.concatenate([[0.0], np.cumsum(step_len * multiplier[cells[1:, 0], cells[1:, 1]])])
    keep = _shortcut(np.ascontiguousarray(blocked), np.ascontiguousarray(multiplier),
                     np.ascontiguousarray(cells), cum)
    return cells[keep]


def _densify(xy: NDArray[np.float64], spacing_m: float) -> NDArray[np.float64]:
    out = [xy[:1]]
    for a, b in zip(xy[:-1], xy[1:], strict=True):
        n = max(1, int(math.ceil(np.hypot(*(b - a)) / spacing_m)))
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a + (b - a) * t)
    return np.concatenate(out, axis=0)


def _with_headings(xy: NDArray[np.float64], final_yaw: float) -> NDArray[np.float64]:
    yaw = np.empty(xy.shape[0])
    if xy.shape[0] > 1:
        d = np.diff(xy, axis=0)
        yaw[:-1] = np.arctan2(d[:, 1], d[:, 0])
    yaw[-1] = final_yaw
    return np.column_stack([xy, yaw])


def resolve_goal(traversable: NDArray[np.bool_], start_rc: tuple[int, int], target_rc: tuple[float, float],
                 tolerance_cells: float, costs: NDArray[np.uint8] | None = None) -> tuple[int, int] | None:
    """The traversable cell nearest to ``target_rc`` within tolerance that the start can reach.

    Reachability is 4-connectivity of the traversable cells: with no corner cutting every
    diagonal move can be replaced by two straight ones, so the components are the same.
    Among equally near cells the one with the lower cost wins.

    Returns:
        (row, col), or None when no reachable traversable cell lies within the tolerance.
    """
    window = _reachable_window(traversable, start_rc, target_rc, tolerance_cells)
    if window is None:
        return None
    rr, cc, d, ok = window
    if not ok.any():
        return None
    score = d + (0.0 if costs is None else costs[rr, cc] / 252.0 * 1e-3)
    score = np.where(ok, score, np.inf)
    i = int(np.argmin(score))
    return int(rr.flat[i]), int(cc.flat[i])


def _reachable_window(
    traversable: NDArray[np.bool_], start_rc: tuple[int, int], target_rc: tuple[float, float], radius_cells: float
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], NDArray[np.bool_]] | None:
    """Rows, cols and distances (cells) of the window around ``target_rc``, and which of its cells
    the start can reach within ``radius_cells``; None when the start is blocked or the window empty."""
    labels, _ = ndimage.label(traversable)
    lab = labels[start_rc]
    if lab == 0:
        return None
    h, w = traversable.shape
    tr, tc = target_rc
    k = int(math.ceil(radius_cells)) + 1
    r0, r1 = max(0, int(tr) - k), min(h, int(tr) + k + 1)
    c0, c1 = max(0, int(tc) - k), min(w, int(tc) + k + 1)
    if r0 >= r1 or c0 >= c1:
        return None
    rr, cc = np.mgrid[r0:r1, c0:c1]
    d = np.hypot(rr + 0.5 - tr, cc + 0.5 - tc)
    return rr, cc, d, (labels[r0:r1, c0:c1] == lab) & (d <= radius_cells)


@numba.njit(cache=True, inline="always")
def _lethal_on(lethal: NDArray[np.bool_], tr: float, tc: float, ur: float, uc: float, along: float) -> bool:
    """Is the cell ``along`` cells from the target in direction (ur, uc) lethal (beyond the map: yes)?"""
    h, w = lethal.shape
    ir = int(np.floor(tr + ur * along))
    ic = int(np.floor(tc + uc * along))
    if ir < 0 or ir >= h or ic < 0 or ic >= w:
        return True
    return bool(lethal[ir, ic])


@numba.njit(cache=True)
def _line_of_sight(lethal: NDArray[np.bool_], tr: float, tc: float, ur: NDArray[np.float64],
                   uc: NDArray[np.float64], dist: NDArray[np.float64], t: NDArray[np.float64],
                   see_through: float) -> NDArray[np.bool_]:
    """For each candidate (unit direction (ur, uc) from the target, ``dist`` cells away): does it see the target?

    Samples each segment at the fractions ``t``. The target's own obstacle is taken to reach as
    far towards the candidate as it reaches behind the target (its depth along the line),
    plus ``see_through`` cells; any lethal sample beyond that hides the target.
    """
    n_cand, n = dist.shape[0], t.shape[0]
    sees = np.empty(n_cand, np.bool_)
    for i in range(n_cand):
        depth = 0.0  # 0 when the target stands in free space
        if _lethal_on(lethal, tr, tc, -ur[i], -uc[i], dist[i] * t[0]):
            depth = dist[i] * t[n - 1]
            for j in range(n):
                if not _lethal_on(lethal, tr, tc, -ur[i], -uc[i], dist[i] * t[j]):
                    depth = dist[i] * t[j]
                    break
        allowed = depth + see_through
        ok = True
        for j in range(n):
            along = dist[i] * t[j]
            if along > allowed and _lethal_on(lethal, tr, tc, ur[i], uc[i], along):
                ok = False
                break
        sees[i] = ok
    return sees


def approach_cells(traversable: NDArray[np.bool_], lethal: NDArray[np.bool_], start_rc: tuple[int, int],
                   target_rc: tuple[float, float], radius_cells: float, *, line_of_sight: bool = True,
                   see_through_cells: float = 2.0) -> tuple[NDArray[np.int64], NDArray[np.float64], bool]:
    """Cells a robot could stand on to be at an object: traversable, reachable, within the radius, seeing it.

    A cell sees the target when the straight line from the target to the cell meets no
    lethal cell beyond the target's own obstacle. The obstacle's extent on the cell's side
    is taken to be what it is on the other side of the target (the same line continued
    behind it; an object is about as deep on both sides of its centre), plus
    ``see_through_cells``. So a couch standing against a wall is seen from the room, not
    from behind the wall (there the line crosses the wall too); a teddy bear on a bed is
    seen across the bed, which extends as far behind it.

    Args:
        traversable: cells the robot centre may occupy.
        lethal: obstacle cells (the static map and live obstacles, unknown if lethal).
        start_rc: the robot's cell; candidates must be connected to it.
        target_rc: (row, col) of the target, fractional.
        radius_cells: the approach radius.

    Returns:
        ((N, 2) cells, their distances to the target in cells, whether they see it).
        Without any reachable cell that sees the target, the reachable cells within the
        radius are returned with False (the caller may still go as near as possible).
    """
    empty = (np.empty((0, 2), np.int64), np.empty(0), False)
    window = _reachable_window(traversable, start_rc, target_rc, radius_cells)
    if window is None:
        return empty
    rr, cc, d, ok = window
    tr, tc = target_rc
    rows, cols, dist = rr[ok], cc[ok], d[ok]
    if rows.size == 0:
        return empty
    cells = np.stack([rows, cols], axis=1).astype(np.int64)
    if not line_of_sight:
        return cells, dist, True
    # sample every segment target -> candidate, and its mirror behind the target, at a quarter cell
    n = max(2, int(math.ceil(radius_cells * 4)) + 1)
    t = np.linspace(0.0, 1.0, n)
    ur, uc = (rows + 0.5 - tr) / np.maximum(dist, 1e-9), (cols + 0.5 - tc) / np.maximum(dist, 1e-9)
    sees = _line_of_sight(lethal, float(tr), float(tc), ur, uc, dist.astype(np.float64), t, float(see_through_cells))
    if not sees.any():
        return cells, dist, False
    return cells[sees], dist[sees], True


class GlobalPlanner:
    """A* on a :class:`planning.costmap.Costmap`, with smoothing and goal resolution.

    Cells of cost >= INSCRIBED (and unknown ones when the costmap says so) are blocked;
    the others cost ``1 + cost_weight * cost / 252`` per cell length, so the path keeps
    away from walls as far as the inflation reaches.
    """

    def __init__(self, params: PlannerParams | None = None) -> None:
        self.params = params or PlannerParams()

    def layers(self, costmap: Costmap) -> tuple[NDArray[np.bool_], NDArray[np.float64], NDArray[np.uint8]]:
        """(blocked, per-cell cost multiplier, raw costs) that the search runs on."""
        p = self.params
        costs = costmap.costs
        blocked = (costs >= INSCRIBED) & (costs != NO_INFORMATION)
        c = np.where(costs == NO_INFORMATION, 252, np.minimum(costs, 252)).astype(np.float64)
        narrow = (costs >= p.narrow_cost) & (costs <= 252)
        return blocked, 1.0 + p.cost_weight * c / 252.0 + p.narrow_weight * narrow, costs

    def plan(self, costmap: Costmap, start: Pose2D, goal: Pose2D | None = None, *,
             target_xy: tuple[float, float] | None = None, tolerance_m: float | None = None) -> PlanResult:
        """Plan from ``start`` to ``goal``, or to the nearest reachable pose near ``target_xy``.

        Args:
            costmap: the layered costmap.
            start: the robot's pose in ``map``.
            goal: the goal pose; if it is blocked it is moved to the nearest reachable cell
                within ``tolerance_m`` (keeping its yaw).
            target_xy: instead of ``goal``, a point to approach (it may lie inside an
                object): the goal becomes a reachable cell within ``tolerance_m`` of it
                that sees it, facing the point (see :meth:`_approach`: among the nearest
                such cells, the one easiest to reach).
            tolerance_m: defaults to ``params.goal_tolerance_m``.
        """
        if (goal is None) == (target_xy is None):
            raise ValueError("give exactly one of goal or target_xy")
        tol_m = self.params.goal_tolerance_m if tolerance_m is None else tolerance_m
        blocked, mult, costs = self.layers(costmap)
        traversable = ~blocked
        res = costmap.resolution_m
        sr, sc = costmap.world_to_cell(start.x_m, start.y_m)
        if not costmap.in_bounds(sr, sc):
            return _fail(PlanStatus.START_OUTSIDE_MAP,
                         f"the start ({start.x_m:.2f}, {start.y_m:.2f}) is outside the map")
        escaped = bool(blocked[sr, sc])
        if escaped:
            esc = _nearest_free(traversable, (sr, sc), self.params.start_escape_m / res)
            if esc is None:
                return _fail(PlanStatus.START_IN_OBSTACLE,
                             f"the start ({start.x_m:.2f}, {start.y_m:.2f}) is inside an obstacle or its inflation "
                             f"and no free cell lies within {self.params.start_escape_m:.2f} m")
            sr, sc = esc
        tx, ty = (goal.x_m, goal.y_m) if goal is not None else target_xy  # type: ignore[misc]
        gr, gc = costmap.world_to_cell(tx, ty)
        target_rc = ((ty - costmap.grid.origin.y_m) / res, (tx - costmap.grid.origin.x_m) / res)
        if goal is not None and not costmap.in_bounds(gr, gc):
            return _fail(PlanStatus.GOAL_OUTSIDE_MAP, f"the goal ({tx:.2f}, {ty:.2f}) is outside the map")
        found_path = None
        goal_rc: tuple[int, int] | None = None
        if goal is not None and not blocked[gr, gc]:
            found_path = astar_grid(blocked, (sr, sc), (gr, gc), mult)
            goal_rc = (gr, gc) if found_path.found else None
        exact_goal = goal_rc is not None
        if goal_rc is None and target_xy is not None:
            found_path = self._approach(costmap, blocked, mult, costs, (sr, sc), target_rc, tol_m / res)
            if found_path is not None:
                goal_rc = (int(found_path.cells[-1, 0]), int(found_path.cells[-1, 1]))
        elif goal_rc is None:
            goal_rc = resolve_goal(traversable, (sr, sc), target_rc, tol_m / res, costs)
            if goal_rc is not None:
                found_path = astar_grid(blocked, (sr, sc), goal_rc, mult)
        if goal_rc is None or found_path is None:
            status = PlanStatus.GOAL_IN_OBSTACLE if (costmap.in_bounds(gr, gc) and blocked[gr, gc]) \
                else PlanStatus.NO_REACHABLE_GOAL
            return _fail(status, f"no reachable free pose lies within {tol_m:.2f} m of ({tx:.2f}, {ty:.2f})")
        gx, gy = costmap.cell_to_world(*goal_rc)
        if goal is not None:
            final_yaw = goal.yaw_rad
        else:
            final_yaw = math.atan2(ty - gy, tx - gx) if math.hypot(ty - gy, tx - gx) > 1e-6 else start.yaw_rad
        if not found_path.found:
            return _fail(PlanStatus.NO_PATH, f"no collision-free path from ({start.x_m:.2f}, {start.y_m:.2f}) "
                                             f"to ({gx:.2f}, {gy:.2f})", expanded=found_path.expanded)
        cells = found_path.cells
        if self.params.smooth:
            cells = shortcut_path(blocked, mult, cells)
        xs, ys = costmap.grid.grid_to_world(cells[:, 0], cells[:, 1])
        xy = np.column_stack([xs, ys]).astype(np.float64)
        if not escaped:
            xy[0] = (start.x_m, start.y_m)
        if exact_goal and goal is not None:
            xy[-1] = (goal.x_m, goal.y_m)
        xy = _densify(xy, self.params.waypoint_spacing_m) if self.params.smooth else xy
        poses = _with_headings(xy, final_yaw)
        length = float(np.hypot(*np.diff(xy, axis=0).T).sum()) if xy.shape[0] > 1 else 0.0
        return PlanResult(poses, found_path.cost, PlanStatus.OK, f"path of {length:.2f} m",
                          Pose2D(float(poses[-1, 0]), float(poses[-1, 1]), final_yaw), length,
                          found_path.expanded, found_path.cells)


    def _approach(self, costmap: Costmap, blocked: NDArray[np.bool_], mult: NDArray[np.float64],
                  costs: NDArray[np.uint8], start_rc: tuple[int, int], target_rc: tuple[float, float],
                  radius_cells: float) -> GridPath | None:
        """The path to the approach pose of a target point (an object), or None when there is none.

        The candidates are :func:`approach_cells` (seeing the object when any reachable
        cell does); those within ``goal_slack_m`` of the nearest are equally "at the
        object", and among them the search takes the one that is cheapest to reach plus
        ``goal_cost_weight`` cells per unit of its own cost (a pose with room around it),
        plus the extra distance.
        """
        p = self.params
        res = costmap.resolution_m
        lethal = costs == LETHAL
        cells, dist, sees = approach_cells(~blocked, lethal, start_rc, target_rc, radius_cells,
                                           line_of_sight=p.line_of_sight,
                                           see_through_cells=p.see_through_margin_m / res)
        if cells.shape[0] == 0:
            return None
        if not sees:
            log.info("no reachable pose within %.2f m sees the target; going as near as possible", radius_cells * res)
        roomy = costmap.clearance[cells[:, 0], cells[:, 1]] >= costmap.params.inscribed_radius_m + p.goal_margin_m
        if roomy.any():
            cells, dist = cells[roomy], dist[roomy]
        near = dist <= dist.min() + p.goal_slack_m / res
        cells, dist = cells[near], dist[near]
        c = np.minimum(costs[cells[:, 0], cells[:, 1]], 252).astype(np.float64)
        extra = (dist - dist.min()) + p.goal_cost_weight * c / 252.0
        path = search_to_any(blocked, start_rc, cells, extra, mult)
        return path if path.found else None


def _fail(status: PlanStatus, message: str, expanded: int = 0) -> PlanResult:
    return PlanResult(np.empty((0, 3)), math.inf, status, message, expanded=expanded)


def _nearest_free(traversable: NDArray[np.bool_], rc: tuple[int, int], radius_cells: float) -> tuple[int, int] | None:
    h, w = traversable.shape
    k = int(math.ceil(radius_cells))
    r0, r1, c0, c1 = max(0, rc[0] - k), min(h, rc[0] + k + 1), max(0, rc[1] - k), min(w, rc[1] + k + 1)
    rr, cc = np.mgrid[r0:r1, c0:c1]
    d = np.hypot(rr - rc[0], cc - rc[1])
    d = np.where(traversable[r0:r1, c0:c1] & (d <= radius_cells), d, np.inf)
    if not np.isfinite(d).any():
        return None
    i = int(np.argmin(d))
    return int(rr.flat[i]), int(cc.flat[i])
