"""A* on a costmap (the thesis's Algorithm 2), compiled, 8-connected and cost-aware.

Cost model
----------
Every traversable cell gets a weight ``w(c) = 1 + cost_weight * c / 252`` from its cost
byte ``c`` (the Smac 2D planner's ``1 + cost_travel_multiplier * normalized_cost``), and a
move between neighbouring cells ``a`` and ``b`` costs::

    step_length * (w(a) + w(b)) / 2          step_length = 1 (straight) or sqrt(2) (diagonal)

in cells. This is exactly scikit-image's ``MCP_Geometric`` on the weight array, so optimal
costs can be checked against it, and it is symmetric (the path from A to B costs what the
path from B to A costs). Since ``w >= 1`` the octile distance to the goal is an admissible
and consistent heuristic, and the search returns an optimal path.

Rules
-----
- Cells with cost ``>= lethal_cost`` (253 by default: inscribed or lethal) are never
  entered; unknown cells (255) are entered only with ``allow_unknown``, weighted as a cell
  of cost ``unknown_cost``.
- No corner cutting: a diagonal move is forbidden when both cells beside it are blocked.
- Goal tolerance (Nav2 style): when the goal cell is blocked, the search aims at the
  traversable cells nearest to the goal within ``goal_tolerance`` and returns the cheapest
  path to any of them; when the goal is unreachable, it returns the reachable cell nearest to
  the goal within the tolerance. Otherwise the failure is typed: ``StartOccupied``,
  ``GoalOccupied``, ``GoalOutsideMap``, ``NoPathFound``.

The search is a binary-heap A* with lazy deletion, ties broken towards the larger cost so
far (deeper nodes first), and per-search generation stamps so that a reused
:class:`AStarWorkspace` never re-initialises the whole grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from cleanbot.core.errors import (
    ConfigError,
    GoalOccupied,
    GoalOutsideMap,
    NoPathFound,
    StartOccupied,
)
from cleanbot.core.geometry import Pose2D
from cleanbot.core.types import Path
from cleanbot.maps.costmap import Costmap2D
from cleanbot.maps.costs import INSCRIBED_INFLATED_OBSTACLE, MAX_NON_OBSTACLE, NO_INFORMATION

__all__ = [
    "AStarParams",
    "AStarPlanner",
    "AStarWorkspace",
    "GridPath",
    "astar_grid",
    "cell_weights",
    "cells_to_path",
    "path_cost",
    "plan",
]

SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True, kw_only=True)
class AStarParams:
    """Parameters of the A* global planner.

    Attributes
    ----------
    lethal_cost
        Cells with a cost at or above this are never entered (1..254; 253 keeps the robot's
        centre out of the inscribed zone, 254 only out of obstacles).
    cost_weight
        ``w`` in the cell weight ``1 + w * cost / 252``: 0 gives shortest paths, larger
        values keep paths further from walls.
    allow_unknown
        Let paths cross unknown (255) cells, weighted as cost ``unknown_cost``.
    unknown_cost
        The cost (0..252 scale) an unknown cell counts as when it may be crossed.
    goal_tolerance
        Metres: how far from the goal an end cell may be when the goal cell is blocked or
        unreachable.
    max_expansions
        Give up (``NoPathFound``) after this many expanded cells; 0 means no limit.
    """

    lethal_cost: int = INSCRIBED_INFLATED_OBSTACLE
    cost_weight: float = 2.0
    allow_unknown: bool = False
    unknown_cost: float = 128.0
    goal_tolerance: float = 0.25
    max_expansions: int = 0

    def __post_init__(self) -> None:
        if not 1 <= int(self.lethal_cost) <= 254:
            raise ConfigError(f"lethal_cost must lie in 1..254, got {self.lethal_cost}")
        if not (math.isfinite(self.cost_weight) and self.cost_weight >= 0.0):
            raise ConfigError(f"cost_weight must be a finite number >= 0, got {self.cost_weight}")
        if not (math.isfinite(self.unknown_cost) and self.unknown_cost >= 0.0):
            raise ConfigError(f"unknown_cost must be a finite number >= 0, got {self.unknown_cost}")
        if not (math.isfinite(self.goal_tolerance) and self.goal_tolerance >= 0.0):
            raise ConfigError(f"goal_tolerance must be >= 0, got {self.goal_tolerance}")
        if int(self.max_expansions) < 0:
            raise ConfigError(f"max_expansions must be >= 0, got {self.max_expansions}")


def cell_weights(params: AStarParams) -> np.ndarray:
    """Weight per cost byte (256 entries, ``inf`` = never entered).

    >>> w = cell_weights(AStarParams(cost_weight=2.0))
    >>> float(w[0]), float(w[126]), bool(np.isinf(w[253])), bool(np.isinf(w[255]))
    (1.0, 2.0, True, True)
    """
    c = np.arange(256, dtype=np.float64)
    lut = 1.0 + params.cost_weight * c / MAX_NON_OBSTACLE
    lut[int(params.lethal_cost) :] = np.inf
    if params.allow_unknown:
        lut[NO_INFORMATION] = 1.0 + params.cost_weight * params.unknown_cost / MAX_NON_OBSTACLE
    else:
        lut[NO_INFORMATION] = np.inf
    return lut


class GridPath(NamedTuple):
    """An A* result on the grid: ``(N, 2)`` ``[row, col]`` cells from start to end, its cost
    (cell units, see the module docstring), the number of expanded cells, and whether the
    path ends on the requested goal cell (``False``: a cell within the goal tolerance)."""

    cells: np.ndarray
    cost: float
    expanded: int
    exact: bool


class AStarWorkspace:
    """Search buffers for one grid size, reused between searches (no per-search reset)."""

    def __init__(self, shape: tuple[int, int]):
        n = int(shape[0]) * int(shape[1])
        if n >= 2**31:
            raise ConfigError("grid too large for the A* planner (2^31 cells)")
        self.shape = (int(shape[0]), int(shape[1]))
        self.stamp = np.zeros(n, np.uint32)
        self.g = np.empty(n, np.float64)
        self.parent = np.empty(n, np.int32)
        self.pos = np.empty(n, np.int32)
        self.base = 0

    def next_base(self) -> int:
        """Stamp base of a new search: stamps ``base+1`` (open) and ``base+2`` (closed)."""
        if self.base + 4 >= 2**32 - 1:
            self.stamp.fill(0)
            self.base = 0
        self.base += 2
        return self.base - 2


@njit(cache=True)
def _sift_up(hk, hi, pos, k, key, idx):
    """Place (key, idx) at slot k or above (indexed 4-ary min-heap: pos[idx] is idx's slot)."""
    while k > 0:
        p = (k - 1) >> 2
        pk = hk[p]
        if pk <= key:
            break
        hk[k] = pk
        q = hi[p]
        hi[k] = q
        pos[q] = k
        k = p
    hk[k] = key
    hi[k] = idx
    pos[idx] = k


@njit(cache=True)
def _pop(hk, hi, pos, n):
    """Remove the top of a heap of size n; returns the new size (caller read the top)."""
    n -= 1
    if n == 0:
        return 0
    key = hk[n]
    idx = hi[n]
    k = 0
    while True:
        c = 4 * k + 1
        if c >= n:
            break
        ck = hk[c]
        last = min(c + 4, n)
        for m in range(c + 1, last):
            mk = hk[m]
            if mk < ck:
                c = m
                ck = mk
        if key <= ck:
            break
        hk[k] = ck
        q = hi[c]
        hi[k] = q
        pos[q] = k
        k = c
    hk[k] = key
    hi[k] = idx
    pos[idx] = k
    return n


@njit(cache=True)
def _octile(r, c, gr, gc):
    dr = abs(r - gr)
    dc = abs(c - gc)
    if dr > dc:
        return dr + (1.4142135623730951 - 1.0) * dc
    return dc + (1.4142135623730951 - 1.0) * dr


# Keys are f - TIE * g: among (numerically) equal f the deeper node pops first. The shift is
# below 1e-11 of the cost, far under any cost difference that matters.
_TIE = 1e-12


@njit(cache=True)
def _relax(j, nr, nc, wj, step, gi, wi, stamp, g, parent, pos, idx, open_s, closed_s,
           goal_r, goal_c, h_offset, h_scale, hk, hi, n):
    """Offer cell j the path through idx; returns the new heap size."""
    sj = stamp[j]
    if sj == closed_s:
        return n
    ng = gi + 0.5 * step * (wi + wj)
    if sj == open_s:
        if ng >= g[j]:
            return n
        g[j] = ng
        parent[j] = idx
        _sift_up(hk, hi, pos, np.int64(pos[j]), _key(ng, nr, nc, goal_r, goal_c, h_offset, h_scale),
                 j)
        return n
    stamp[j] = open_s
    g[j] = ng
    parent[j] = idx
    _sift_up(hk, hi, pos, n, _key(ng, nr, nc, goal_r, goal_c, h_offset, h_scale), j)
    return n + 1


@njit(cache=True)
def _key(ng, nr, nc, goal_r, goal_c, h_offset, h_scale):
    hj = _octile(nr, nc, goal_r, goal_c) - h_offset
    if hj < 0.0:
        hj = 0.0
    return ng + hj * h_scale - _TIE * ng


@njit(cache=True)
def _search(
    cost, lut, start, goal_r, goal_c, win, win_k, h_scale, h_offset,
    stamp, base, g, parent, pos, max_expansions,
):
    """A* from cell ``start`` (flat index) until a target cell is closed.

    Targets: the goal cell when ``win_k < 0``, else the cells ``(goal_r + i - win_k,
    goal_c + j - win_k)`` with ``win[i, j]``. Returns (target flat index or -1, expanded).
    """
    h, w = cost.shape
    flat = cost.ravel()
    open_s = np.uint32(base + 1)
    closed_s = np.uint32(base + 2)
    goal = goal_r * w + goal_c
    hk = np.empty(1 << 14, np.float64)
    hi = np.empty(1 << 14, np.int32)
    stamp[start] = open_s
    g[start] = 0.0
    parent[start] = start
    sr = start // w
    _sift_up(hk, hi, pos, np.int64(0),  # one signature: no literal, no int32
             _key(0.0, sr, start - sr * w, goal_r, goal_c, h_offset, h_scale), start)
    n = np.int64(1)
    expanded = 0
    d2 = 1.4142135623730951
    inf = np.inf
    while n > 0:
        idx = np.int64(hi[0])
        n = _pop(hk, hi, pos, n)
        stamp[idx] = closed_s
        expanded += 1
        r = idx // w
        c = idx - r * w
        if win_k < 0:
            if idx == goal:
                return idx, expanded
        else:
            i = r - goal_r + win_k
            j = c - goal_c + win_k
            if 0 <= i < win.shape[0] and 0 <= j < win.shape[1] and win[i, j]:
                return idx, expanded
        if max_expansions > 0 and expanded >= max_expansions:
            return -2, expanded
        if n + 8 > hk.shape[0]:
            nk = np.empty(2 * hk.shape[0], np.float64)
            ni = np.empty(2 * hk.shape[0], np.int32)
            for k in range(n):  # (a loop: a slice assignment costs seconds of compiling)
                nk[k] = hk[k]
                ni[k] = hi[k]
            hk = nk
            hi = ni
        gi = g[idx]
        wi = lut[flat[idx]]
        up = r + 1 < h
        dn = r > 0
        rt = c + 1 < w
        lf = c > 0
        wn = lut[flat[idx + w]] if up else inf
        ws = lut[flat[idx - w]] if dn else inf
        we = lut[flat[idx + 1]] if rt else inf
        ww = lut[flat[idx - 1]] if lf else inf
        if wn != inf:
            n = _relax(idx + w, r + 1, c, wn, 1.0, gi, wi, stamp, g, parent, pos, idx,
                       open_s, closed_s, goal_r, goal_c, h_offset, h_scale, hk, hi, n)
        if ws != inf:
            n = _relax(idx - w, r - 1, c, ws, 1.0, gi, wi, stamp, g, parent, pos, idx,
                       open_s, closed_s, goal_r, goal_c, h_offset, h_scale, hk, hi, n)
        if we != inf:
            n = _relax(idx + 1, r, c + 1, we, 1.0, gi, wi, stamp, g, parent, pos, idx,
                       open_s, closed_s, goal_r, goal_c, h_offset, h_scale, hk, hi, n)
        if ww != inf:
            n = _relax(idx - 1, r, c - 1, ww, 1.0, gi, wi, stamp, g, parent, pos, idx,
                       open_s, closed_s, goal_r, goal_c, h_offset, h_scale, hk, hi, n)
        # diagonals, unless both cells beside the move are blocked (no corner cutting)
        if up and rt and (wn != inf or we != inf):
            wj = lut[flat[idx + w + 1]]
            if wj != inf:
                n = _relax(idx + w + 1, r + 1, c + 1, wj, d2, gi, wi, stamp, g, parent, pos,
                           idx, open_s, closed_s, goal_r, goal_c, h_offset, h_scale, hk, hi, n)
        if up and lf and (wn != inf or ww != inf):
            wj = lut[flat[idx + w - 1]]
            if wj != inf:
                n = _relax(idx + w - 1, r + 1, c - 1, wj, d2, gi, wi, stamp, g, parent, pos,
                           idx, open_s, closed_s, goal_r, goal_c, h_offset, h_scale, hk, hi, n)
        if dn and rt and (ws != inf or we != inf):
            wj = lut[flat[idx - w + 1]]
            if wj != inf:
                n = _relax(idx - w + 1, r - 1, c + 1, wj, d2, gi, wi, stamp, g, parent, pos,
                           idx, open_s, closed_s, goal_r, goal_c, h_offset, h_scale, hk, hi, n)
        if dn and lf and (ws != inf or ww != inf):
            wj = lut[flat[idx - w - 1]]
            if wj != inf:
                n = _relax(idx - w - 1, r - 1, c - 1, wj, d2, gi, wi, stamp, g, parent, pos,
                           idx, open_s, closed_s, goal_r, goal_c, h_offset, h_scale, hk, hi, n)
    return -1, expanded


@njit(cache=True)
def _trace(parent, start, end, w):
    n = 1
    k = end
    while k != start:
        k = parent[k]
        n += 1
    out = np.empty((n, 2), np.int64)
    k = end
    for i in range(n - 1, -1, -1):
        out[i, 0] = k // w
        out[i, 1] = k - (k // w) * w
        if i > 0:
            k = parent[k]
    return out


def _disc_offsets(radius_cells: float) -> tuple[int, np.ndarray]:
    k = int(math.floor(radius_cells + 1e-9))
    o = np.arange(-k, k + 1)
    d2 = o[:, None] ** 2 + o[None, :] ** 2
    return k, d2


def astar_grid(
    cost: np.ndarray,
    start_rc: tuple[int, int],
    goal_rc: tuple[int, int],
    params: AStarParams | None = None,
    *,
    tolerance_cells: float = 0.0,
    workspace: AStarWorkspace | None = None,
) -> GridPath:
    """Plan on a grid of cost bytes (``uint8``, ``[row, col]``) from cell to cell.

    Parameters
    ----------
    cost
        Costmap values (:mod:`cleanbot.maps.costs`).
    start_rc, goal_rc
        ``(row, col)`` cells.
    params
        Cost model and rules (``params.goal_tolerance`` is ignored here: it is in metres).
    tolerance_cells
        Goal tolerance in cells (see the module docstring).
    workspace
        Reusable buffers for grids of this shape.

    Raises
    ------
    StartOccupied, GoalOccupied, GoalOutsideMap, NoPathFound

    >>> grid = np.zeros((3, 4), np.uint8); grid[:2, 2] = 254
    >>> res = astar_grid(grid, (0, 0), (0, 3), AStarParams(cost_weight=0.0))
    >>> res.cells.tolist(), round(res.cost, 6)
    ([[0, 0], [1, 1], [2, 2], [1, 3], [0, 3]], 5.242641)
    """
    params = params or AStarParams()
    cost = np.ascontiguousarray(cost)
    if cost.ndim != 2 or cost.dtype != np.uint8:
        raise ConfigError("astar_grid needs a 2-D uint8 cost array")
    h, w = cost.shape
    sr, sc = int(start_rc[0]), int(start_rc[1])
    gr, gc = int(goal_rc[0]), int(goal_rc[1])
    if not (0 <= sr < h and 0 <= sc < w):
        raise StartOccupied(f"start cell ({sr}, {sc}) is outside the {h}x{w} map")
    if not (0 <= gr < h and 0 <= gc < w):
        raise GoalOutsideMap(f"goal cell ({gr}, {gc}) is outside the {h}x{w} map")
    lut = cell_weights(params)
    if not np.isfinite(lut[cost[sr, sc]]):
        raise StartOccupied(f"start cell ({sr}, {sc}) is blocked (cost {int(cost[sr, sc])})")
    if workspace is None or workspace.shape != (h, w):
        workspace = AStarWorkspace((h, w))
    h_scale = float(np.min(lut))  # 1.0: the weight of a free cell
    tol = max(float(tolerance_cells), 0.0)
    k, d2 = _disc_offsets(tol)
    rows = np.arange(gr - k, gr + k + 1)
    cols = np.arange(gc - k, gc + k + 1)
    inside = (rows[:, None] >= 0) & (rows[:, None] < h) & (cols[None, :] >= 0) & (cols[None, :] < w)
    in_disc = inside & (d2 <= tol * tol + 1e-9)
    goal_free = bool(np.isfinite(lut[cost[gr, gc]]))
    if goal_free:
        win = np.zeros((1, 1), np.bool_)
        win_k, h_offset = -1, 0.0
    else:
        ok = in_disc.copy()
        rr = np.clip(rows, 0, h - 1)
        cc = np.clip(cols, 0, w - 1)
        ok &= np.isfinite(lut[cost[np.ix_(rr, cc)]])
        if not ok.any():
            raise GoalOccupied(
                f"goal cell ({gr}, {gc}) is blocked (cost {int(cost[gr, gc])}) and no free cell "
                f"lies within the goal tolerance"
            )
        dmin = d2[ok].min()
        win = ok & (d2 == dmin)
        win_k = k
        # the targets are all at distance sqrt(dmin) from the goal; octile <= 1.0824 * euclid
        oi, oj = np.nonzero(win)
        h_offset = float(max(_octile_py(i - k, j - k) for i, j in zip(oi, oj, strict=True)))
    base = workspace.next_base()
    start = sr * w + sc
    end, expanded = _search(
        cost, lut, start, gr, gc, win, win_k, h_scale, h_offset,
        workspace.stamp, base, workspace.g, workspace.parent, workspace.pos,
        int(params.max_expansions),
    )
    if end == -2:
        raise NoPathFound(
            f"no path from ({sr}, {sc}) to ({gr}, {gc}) within {params.max_expansions} expansions"
        )
    exact = goal_free and end >= 0
    if end < 0:
        if tol <= 0.0:
            raise NoPathFound(f"no path from ({sr}, {sc}) to ({gr}, {gc}): goal not reachable")
        # every reachable cell is closed now: take the one nearest the goal within tolerance
        rr = np.clip(rows, 0, h - 1)
        cc = np.clip(cols, 0, w - 1)
        flat_idx = (rr[:, None] * w + cc[None, :]).astype(np.int64)
        reached = in_disc & (workspace.stamp[flat_idx] == np.uint32(base + 2))
        if not reached.any():
            raise NoPathFound(
                f"no path from ({sr}, {sc}) to ({gr}, {gc}) or to any cell within the tolerance"
            )
        gvals = np.where(reached, workspace.g[flat_idx], np.inf)
        order = np.lexsort((gvals.ravel(), np.where(reached, d2, np.iinfo(np.int64).max).ravel()))
        end = int(flat_idx.ravel()[order[0]])
    cells = _trace(workspace.parent, start, end, w)
    return GridPath(cells, float(workspace.g[end]), int(expanded), bool(exact))


def _octile_py(dr: int, dc: int) -> float:
    a, b = abs(dr), abs(dc)
    return max(a, b) + (SQRT2 - 1.0) * min(a, b)


def path_cost(cost: np.ndarray, cells: np.ndarray, params: AStarParams | None = None) -> float:
    """Cost of a cell path under the A* cost model (``inf`` if it enters a blocked cell or
    makes a move that is not between 8-neighbours)."""
    params = params or AStarParams()
    cells = np.asarray(cells, dtype=np.int64)
    if len(cells) == 0:
        return math.inf
    wts = cell_weights(params)[cost[cells[:, 0], cells[:, 1]]]
    if not np.all(np.isfinite(wts)):
        return math.inf
    d = np.abs(np.diff(cells, axis=0))
    if np.any(d.max(axis=1, initial=0) > 1) or np.any(d.sum(axis=1) == 0):
        return math.inf
    step = np.where(d.sum(axis=1) == 2, SQRT2, 1.0)
    return float(np.sum(step * 0.5 * (wts[:-1] + wts[1:])))


def _xy(p) -> tuple[float, float, float | None]:
    if isinstance(p, Pose2D):
        return p.x, p.y, p.theta
    x, y = p
    return float(x), float(y), None


def plan(
    costmap: Costmap2D,
    start: Pose2D | tuple[float, float],
    goal: Pose2D | tuple[float, float],
    params: AStarParams | None = None,
    *,
    workspace: AStarWorkspace | None = None,
) -> Path:
    """Plan a path in world coordinates on a costmap (cell centres from start to goal cell).

    The path's yaw follows the direction of travel; the last yaw is the goal's heading when
    ``goal`` is a :class:`Pose2D`.
    """
    params = params or AStarParams()
    sx, sy, sth = _xy(start)
    gx, gy, gth = _xy(goal)
    s_rc = costmap.world_to_cell(sx, sy)
    g_rc = costmap.world_to_cell(gx, gy)
    if not costmap.in_bounds(*g_rc):
        raise GoalOutsideMap(f"goal ({gx:.3f}, {gy:.3f}) is outside the costmap")
    if not costmap.in_bounds(*s_rc):
        raise StartOccupied(f"start ({sx:.3f}, {sy:.3f}) is outside the costmap")
    try:
        res = astar_grid(
            costmap.data, s_rc, g_rc, params,
            tolerance_cells=params.goal_tolerance / costmap.resolution, workspace=workspace,
        )
    except StartOccupied as e:
        raise StartOccupied(f"start ({sx:.3f}, {sy:.3f}) is in an occupied cell: {e}") from None
    except GoalOccupied as e:
        raise GoalOccupied(f"goal ({gx:.3f}, {gy:.3f}) is in an occupied cell: {e}") from None
    return cells_to_path(costmap, res.cells, sth, gth if res.exact else None)


def cells_to_path(
    costmap: Costmap2D, cells: np.ndarray, start_yaw: float | None = None,
    goal_yaw: float | None = None,
) -> Path:
    """World path through the centres of ``cells``; yaw along the direction of travel."""
    x, y = costmap.cell_to_world(cells[:, 0], cells[:, 1])
    xy = np.column_stack([np.atleast_1d(x), np.atleast_1d(y)])
    return Path(xy, _headings(xy, start_yaw, goal_yaw))


def _headings(xy: np.ndarray, start_yaw: float | None, goal_yaw: float | None) -> np.ndarray:
    n = len(xy)
    yaw = np.zeros(n)
    if n >= 2:
        d = np.diff(xy, axis=0)
        seg = np.arctan2(d[:, 1], d[:, 0])
        yaw[:-1] = seg
        yaw[-1] = seg[-1]
    elif start_yaw is not None:
        yaw[0] = start_yaw
    if goal_yaw is not None:
        yaw[-1] = goal_yaw
    return yaw


class AStarPlanner:
    """The A* global planner on a live costmap, with optional smoothing.

    Parameters
    ----------
    costmap
        A :class:`Costmap2D` or anything with a ``costmap`` attribute holding one (a
        :class:`~cleanbot.maps.costmap.LayeredCostmap`); read afresh on every plan.
    params
        A* parameters.
    smoothing
        Shortcut/densify parameters, or ``None`` for the raw grid path.
    """

    def __init__(self, costmap, params: AStarParams | None = None, smoothing=None):
        self._source = costmap
        self.params = params or AStarParams()
        self.smoothing = smoothing
        self._workspace: AStarWorkspace | None = None
        self.last_result: GridPath | None = None

    @property
    def costmap(self) -> Costmap2D:
        src = self._source
        return src if isinstance(src, Costmap2D) else src.costmap

    def plan(self, start: Pose2D, goal: Pose2D) -> Path:
        cm = self.costmap
        if self._workspace is None or self._workspace.shape != cm.shape:
            self._workspace = AStarWorkspace(cm.shape)
        path = plan(cm, start, goal, self.params, workspace=self._workspace)
        if self.smoothing is not None:
            from cleanbot.planning.smoothing import smooth_path

            path = smooth_path(cm, path, self.smoothing)
        return path
