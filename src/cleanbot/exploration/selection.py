"""Choosing the next frontier: path cost, expected information gain, turn-back penalty.

The thesis orders frontier centroids by Euclidean distance. That distance ignores walls,
and a centroid can fall inside a wall or in unknown space. Here instead:

* one **wavefront** (Dijkstra) from the robot's cell over the navigator's costmap gives the
  true path cost to every cell at once, under the A* planner's cost model
  (:func:`cleanbot.planning.astar.cell_weights`), in metres;
* each frontier's **goal** is a reachable free cell near it: the cells within
  ``goal_radius`` of the frontier *through known free space* (a geodesic search, so never
  through a wall) that the wavefront reached, the cheapest one (path cost plus
  ``approach_weight`` times its distance to the frontier); a frontier without one is
  unreachable now;
* the **expected information gain** of a goal is the unknown area its lidar could see:
  rays cast from the goal over the map up to the lidar's range, stopped by occupied cells,
  counting distinct unknown cells;
* a **turn-back penalty** on the angle between the robot's heading and the direction in
  which the path to the goal leaves: finishing the room ahead before driving back saves
  the trip back later.

The score to minimise is ``path_cost + turn_weight * |turn| - gain_weight * gain``; a goal
whose gain is small for the length of the drive to it waits until nothing better is left
(``trip_gain``).

The greedy score looks one goal ahead. With ``tour_candidates`` set, the best few
candidates are then compared by the **tour** each one opens (the frontier-TSP idea of
Kulich et al. 2011): its score plus the length of a nearest-neighbour tour from it
through the other candidates and back to the start (where the run ends), with path costs
from one wavefront per candidate that stops once it has reached the others. In a small
home, going first to the wing across it and finishing the rooms near the start on the way
back saves a crossing; in a large building, where new frontiers keep opening far away,
the tour misleads (it is off by default).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import Pose2D, wrap_angle
from cleanbot.exploration.frontiers import Frontier, FrontierParams, classify

__all__ = [
    "SelectionParams",
    "SelectionContext",
    "Candidate",
    "Selection",
    "FrontierSelector",
    "PathCostSelector",
    "wavefront",
    "pairwise_costs",
    "goal_regions",
    "visible_unknown",
    "path_heading",
    "split_frontier",
]

SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True, kw_only=True)
class SelectionParams:
    """Parameters of :class:`PathCostSelector`.

    Attributes
    ----------
    goal_radius
        How far from the frontier (through known free space) a goal may stand (m).
    approach_weight
        Weight of a goal's distance to its frontier against the path cost (m per m).
    gain_weight
        Metres of path one square metre of expected gain is worth.
    gain_cap
        Gains above this count as this much (m²): a huge unknown hall beyond a doorway is
        not worth an arbitrarily long drive.
    turn_weight
        Metres of path one radian of turning back is worth.
    heading_lookahead
        Distance along the path at which its leaving direction is measured (m).
    gain_rays
        Rays cast for the expected gain.
    gain_range
        Range of those rays (m; ``None``: the lidar's range from the context).
    min_gain
        A goal that could show less unknown area than this (m²) is not worth a trip.
    trip_gain
        A goal whose gain is below ``min_gain + trip_gain * path_cost`` (m² per m of
        path) ranks after every other one: a pocket of a few cells at the far end of the
        home (the shadow of a chair leg, a gap the lidar left in a wall) is not worth
        crossing the home for while there is more to see elsewhere; it is taken when the
        robot passes near it, or at the end.
    goal_samples, goal_spacing
        Up to this many goal cells per frontier piece, this far apart (m), are compared.
    view_share
        Of those, the cheapest whose expected gain is at least this share of the best
        one's is the goal (a cell beside a box sees less of the shadow behind it).
    tour_candidates
        This many of the best-scored candidates are compared by the tour they open (0 or
        1: the greedy score alone).
    tour_weight
        Weight of the rest of the tour (m per m of path) against the first goal's score.
    tour_home
        The tour ends back at the start (where the run ends) rather than at its last goal.
    segment_length
        Frontiers longer than 1.5 times this are split into pieces of about this length
        (m), each with its own goal.
    """

    goal_radius: float = 0.5
    approach_weight: float = 0.3
    gain_weight: float = 0.08
    gain_cap: float = 20.0
    turn_weight: float = 0.6
    heading_lookahead: float = 0.8
    gain_rays: int = 120
    gain_range: float | None = None
    min_gain: float = 0.1
    trip_gain: float = 0.05
    segment_length: float = 1.0
    goal_samples: int = 8
    goal_spacing: float = 0.25
    view_share: float = 0.5
    tour_candidates: int = 0
    tour_weight: float = 1.0
    tour_home: bool = True

    def __post_init__(self) -> None:
        for name in ("goal_radius", "approach_weight", "gain_weight", "gain_cap",
                     "turn_weight", "heading_lookahead", "min_gain", "trip_gain",
                     "segment_length", "tour_weight"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ConfigError(f"{name} must be a finite number >= 0, got {v}")
        if self.tour_candidates < 0:
            raise ConfigError(f"tour_candidates must be >= 0, got {self.tour_candidates}")
        if self.goal_samples < 1 or not 0.0 <= self.view_share <= 1.0:
            raise ConfigError("goal_samples must be >= 1 and view_share in [0, 1]")
        if self.gain_rays < 8:
            raise ConfigError(f"gain_rays must be >= 8, got {self.gain_rays}")
        if self.gain_range is not None and not (self.gain_range > 0):
            raise ConfigError(f"gain_range must be positive, got {self.gain_range}")


@dataclass(frozen=True, eq=False)
class SelectionContext:
    """What a selector may look at.

    ``grid`` is the map (an :class:`~cleanbot.maps.grid.OccupancyGrid`), ``costmap`` the
    navigator's global :class:`~cleanbot.maps.costmap.Costmap2D` (same cells as ``grid``),
    ``pose`` the robot in the map frame, ``weights`` the planner's 256-entry cell-weight
    table (``inf`` = not traversable), ``lidar_range`` in metres, ``blacklisted`` a
    predicate on a frontier and ``home`` where the run ends (``None``: the tour ends at
    its last goal)."""

    grid: object
    costmap: object
    pose: Pose2D
    weights: np.ndarray
    lidar_range: float
    frontier_params: FrontierParams
    blacklisted: Callable[[Frontier], bool] = lambda f: False
    home: Pose2D | None = None


@dataclass(frozen=True, eq=False)
class Candidate:
    """A frontier with its goal and the terms of its score (lower is better)."""

    frontier: Frontier
    goal: Pose2D
    path_cost: float
    gain: float
    turn: float
    score: float


@dataclass(frozen=True, eq=False)
class Selection:
    """Ranked reachable candidates (best first), and the frontiers that are unreachable
    now or blacklisted."""

    ranked: list[Candidate]
    unreachable: list[Frontier]
    blacklisted: list[Frontier]

    @property
    def best(self) -> Candidate | None:
        return self.ranked[0] if self.ranked else None


class FrontierSelector:
    """Interface: rank frontiers (``select``); ``name`` labels runs; ``explore_lite``-style
    selectors set ``reselect_period`` (s) to re-rank on a timer, others rely on frontier
    disappearance."""

    name = "selector"
    reselect_period: float | None = None
    look_around = True
    allow_unknown = False

    def select(self, frontiers: Sequence[Frontier], ctx: SelectionContext) -> Selection:
        raise NotImplementedError


# ---------------------------------------------------------------------------------------
# kernels
# ---------------------------------------------------------------------------------------
@njit(cache=True)
def _dijkstra(cost, lut, start, dist, parent, targets):
    """Path costs (cells) from ``start`` into ``dist`` and the parents into ``parent``;
    with ``targets`` (flat indices) the search stops once every one of them is settled,
    without it covers every cell it can reach."""
    h, w = cost.shape
    flat = cost.ravel()
    want = np.zeros(h * w if targets.shape[0] > 0 else 0, np.bool_)
    left = 0
    for t in targets:
        if not want[t]:
            want[t] = True
            left += 1
    dist[start] = 0.0
    parent[start] = start
    heap = [(0.0, start)]
    dr8 = np.array([1, -1, 0, 0, 1, 1, -1, -1])
    dc8 = np.array([0, 0, 1, -1, 1, -1, 1, -1])
    while len(heap) > 0:
        d, i = heapq.heappop(heap)
        if d > dist[i]:
            continue
        if targets.shape[0] > 0 and want[i]:
            want[i] = False
            left -= 1
            if left == 0:
                break
        r = i // w
        c = i - r * w
        wi = lut[flat[i]]
        for k in range(8):
            rr = r + dr8[k]
            cc = c + dc8[k]
            if rr < 0 or rr >= h or cc < 0 or cc >= w:
                continue
            j = rr * w + cc
            wj = lut[flat[j]]
            if wj == np.inf:
                continue
            step = 1.0
            if k >= 4:
                # no corner cutting: a diagonal needs one of the two cells beside it open
                if lut[flat[r * w + cc]] == np.inf and lut[flat[rr * w + c]] == np.inf:
                    continue
                step = 1.4142135623730951
            nd = d + 0.5 * step * (wi + wj)
            if nd < dist[j]:
                dist[j] = nd
                parent[j] = i
                heapq.heappush(heap, (nd, j))


def pairwise_costs(cost: np.ndarray, cells: Sequence[tuple[int, int]], weights: np.ndarray,
                   resolution: float = 1.0) -> np.ndarray:
    """Path costs between every pair of ``cells`` under the A* cost model (``inf`` where
    one cannot reach the other), one early-stopping wavefront per cell.

    >>> cost = np.zeros((3, 3), np.uint8); cost[1, :2] = 254
    >>> w = np.ones(256); w[253:] = np.inf
    >>> pairwise_costs(cost, [(0, 0), (2, 0)], w).round(3).tolist()
    [[0.0, 4.828], [4.828, 0.0]]
    """
    cost = np.ascontiguousarray(cost, dtype=np.uint8)
    lut = np.asarray(weights, np.float64)
    w = cost.shape[1]
    flat = np.array([int(r) * w + int(c) for r, c in cells], np.int64)
    n = len(flat)
    out = np.full((n, n), np.inf)
    for i in range(n):
        if np.isfinite(lut[cost.flat[flat[i]]]):
            dist = np.full(cost.size, np.inf)
            _dijkstra(cost, lut, flat[i], dist, np.full(cost.size, -1, np.int64), flat)
            out[i] = dist[flat]
    return out * float(resolution)


def _tour_order(first: int, costs: np.ndarray, home: int | None) -> float:
    """Length of the nearest-neighbour tour from node ``first`` through every other node
    of ``costs`` except ``home``, ending at ``home`` when given (unreachable legs count
    as the largest finite cost, twice)."""
    n = costs.shape[0]
    finite = costs[np.isfinite(costs)]
    worst = 2.0 * (float(finite.max()) if finite.size else 0.0)
    c = np.where(np.isfinite(costs), costs, worst)
    left = [k for k in range(n) if k != first and k != home]
    cur, total = first, 0.0
    while left:
        k = min(left, key=lambda j: c[cur, j])
        total += c[cur, k]
        left.remove(k)
        cur = k
    if home is not None:
        total += c[cur, home]
    return total


def wavefront(cost: np.ndarray, start_rc: tuple[int, int], weights: np.ndarray,
              resolution: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Path cost from ``start_rc`` to every cell of a cost-byte grid (Dijkstra under the A*
    cost model with the 256-entry ``weights``), scaled by ``resolution``; ``inf`` where
    unreachable. Also returns the parent of each cell (flat index; ``-1`` unreached).

    >>> cost = np.zeros((1, 4), np.uint8); cost[0, 2] = 254
    >>> w = np.ones(256); w[253:] = np.inf
    >>> d, _ = wavefront(cost, (0, 0), w, 0.5)
    >>> d.tolist()
    [[0.0, 0.5, inf, inf]]
    """
    cost = np.ascontiguousarray(cost, dtype=np.uint8)
    h, w = cost.shape
    dist = np.full(h * w, np.inf)
    parent = np.full(h * w, -1, np.int64)
    r, c = int(start_rc[0]), int(start_rc[1])
    if 0 <= r < h and 0 <= c < w and np.isfinite(weights[cost[r, c]]):
        _dijkstra(cost, np.asarray(weights, np.float64), r * w + c, dist, parent,
                  np.zeros(0, np.int64))
    return (dist * float(resolution)).reshape(h, w), parent


@njit(cache=True)
def _geodesic(state, src, src_label, max_d, dist, label):
    h, w = state.shape
    heap = [(0.0, np.int64(0))]
    heap.pop()
    for k in range(src.shape[0]):
        i = src[k]
        if dist[i] > 0.0:
            dist[i] = 0.0
            label[i] = src_label[k]
            heapq.heappush(heap, (0.0, i))
    while len(heap) > 0:
        d, i = heapq.heappop(heap)
        if d > dist[i]:
            continue
        r = i // w
        c = i - r * w
        for dr in range(-1, 2):
            for dc in range(-1, 2):
                if dr == 0 and dc == 0:
                    continue
                rr = r + dr
                cc = c + dc
                if rr < 0 or rr >= h or cc < 0 or cc >= w or state[rr, cc] != 0:
                    continue
                step = 1.4142135623730951 if dr != 0 and dc != 0 else 1.0
                if dr != 0 and dc != 0 and state[r, cc] != 0 and state[rr, c] != 0:
                    continue
                nd = d + step
                j = rr * w + cc
                if nd <= max_d and nd < dist[j]:
                    dist[j] = nd
                    label[j] = label[i]
                    heapq.heappush(heap, (nd, j))


def goal_regions(state: np.ndarray, frontiers: Sequence[Frontier], radius_cells: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Cells within ``radius_cells`` of some frontier through free cells of a
    :func:`~cleanbot.exploration.frontiers.classify` array: the distance (cells, ``inf``
    beyond) and the index of the nearest frontier (``-1`` beyond).

    >>> s = np.zeros((1, 5), np.int8); s[0, 2] = 1
    >>> f = Frontier(np.array([[0, 0]]), np.zeros((1, 2)), 1.0)
    >>> d, lab = goal_regions(s, [f], 3.0)
    >>> d.tolist(), lab.tolist()
    ([[0.0, 1.0, inf, inf, inf]], [[0, 0, -1, -1, -1]])
    """
    h, w = state.shape
    dist = np.full(h * w, np.inf)
    label = np.full(h * w, -1, np.int64)
    if frontiers:
        src = np.concatenate([f.cells[:, 0] * w + f.cells[:, 1] for f in frontiers])
        lab = np.concatenate([np.full(f.size, k, np.int64) for k, f in enumerate(frontiers)])
        _geodesic(np.ascontiguousarray(state, np.int8), src.astype(np.int64), lab,
                  float(radius_cells), dist, label)
    return dist.reshape(h, w), label.reshape(h, w)


@njit(cache=True)
def _cast_unknown(state, r0, c0, n_rays, max_cells, stamp, tag):
    h, w = state.shape
    count = 0
    for k in range(n_rays):
        a = 2.0 * np.pi * k / n_rays
        dx = np.cos(a)
        dy = np.sin(a)
        x = c0 + 0.5
        y = r0 + 0.5
        for _ in range(int(max_cells * 2.0)):
            x += 0.5 * dx
            y += 0.5 * dy
            c = int(np.floor(x))
            r = int(np.floor(y))
            if r < 0 or r >= h or c < 0 or c >= w:
                break
            if (x - c0 - 0.5) ** 2 + (y - r0 - 0.5) ** 2 > max_cells * max_cells:
                break
            s = state[r, c]
            if s == 1:
                break
            if s == -1:
                j = r * w + c
                if stamp[j] != tag:
                    stamp[j] = tag
                    count += 1
    return count


def visible_unknown(state: np.ndarray, cell: tuple[int, int], range_cells: float,
                    n_rays: int = 120, stamp: np.ndarray | None = None, tag: int = 1) -> int:
    """Distinct unknown cells that rays from ``cell`` reach within ``range_cells`` before an
    occupied cell (unknown cells let the rays through: the expected view).

    >>> s = np.full((1, 6), -1, np.int8); s[0, 0] = 0; s[0, 4] = 1
    >>> visible_unknown(s, (0, 0), 10.0)
    3
    """
    if stamp is None:
        stamp = np.zeros(state.size, np.int64)
    return int(_cast_unknown(np.ascontiguousarray(state, np.int8), int(cell[0]), int(cell[1]),
                             int(n_rays), float(range_cells), stamp, int(tag)))


@njit(cache=True)
def _heading_cell(parent, dist, goal, lookahead):
    """Walk from ``goal`` back to the start; return the first cell of the path whose path
    cost reaches ``lookahead`` (or the goal itself on a shorter path)."""
    i = goal
    best = goal
    while True:
        if dist[i] >= lookahead:
            best = i
        p = parent[i]
        if p == i or p < 0:
            break
        i = p
    return best


def path_heading(parent: np.ndarray, dist: np.ndarray, goal_rc: tuple[int, int],
                 shape: tuple[int, int], lookahead: float) -> tuple[int, int]:
    """The cell where the wavefront's path to ``goal_rc`` first reaches a path cost of
    ``lookahead`` (same units as ``dist``)."""
    w = shape[1]
    i = int(_heading_cell(parent, dist.ravel(), int(goal_rc[0]) * w + int(goal_rc[1]),
                          float(lookahead)))
    return i // w, i % w


# ---------------------------------------------------------------------------------------
# the selector
# ---------------------------------------------------------------------------------------
class PathCostSelector(FrontierSelector):
    """Frontier selection by path cost, expected gain and a turn-back penalty (see the
    module documentation)."""

    name = "ours"
    reselect_period = None
    look_around = True
    allow_unknown = False

    def __init__(self, params: SelectionParams | None = None) -> None:
        self.params = params or SelectionParams()

    def select(self, frontiers: Sequence[Frontier], ctx: SelectionContext) -> Selection:
        p = self.params
        grid, cm = ctx.grid, ctx.costmap
        res = grid.resolution
        parts = [(k, seg) for k, f in enumerate(frontiers)
                 for seg in split_frontier(f, p.segment_length)]
        keep, black = [], []
        for k, seg in parts:
            (black if ctx.blacklisted(seg) else keep).append((k, seg))
        if not keep:
            return Selection([], [], list(frontiers) if black else [])
        state = classify(grid, ctx.frontier_params)
        start = cm.world_to_cell(ctx.pose.x, ctx.pose.y)
        dist, parent = wavefront(cm.data, _free_start(cm.data, start, ctx.weights), ctx.weights,
                                 res)
        gdist, label = goal_regions(state, [seg for _, seg in keep], p.goal_radius / res)
        reach = np.isfinite(dist) & (label >= 0)
        score_cells = dist + p.approach_weight * gdist * res
        rng_cells = (p.gain_range or ctx.lidar_range) / res
        stamp = np.zeros(state.size, np.int64)
        ranked, deferred = [], []
        has_goal = np.zeros(len(frontiers), bool)
        stamp_tag = 0
        lab = label[reach]
        rr, cc = np.nonzero(reach)
        sc = score_cells[reach]
        for j, (k, seg) in enumerate(keep):
            m = lab == j
            if not m.any():
                continue
            picked = _spread(np.flatnonzero(m)[np.argsort(sc[m], kind="stable")], rr, cc,
                             p.goal_samples, p.goal_spacing / res)
            gains = np.array([visible_unknown(state, (int(rr[i]), int(cc[i])), rng_cells,
                                              p.gain_rays, stamp, stamp_tag + q + 1)
                              for q, i in enumerate(picked)], float) * res**2
            stamp_tag += len(picked)
            if gains.max() < p.min_gain:
                continue  # nothing to see from there: no reason to go
            # of the places that see the frontier well, the cheapest one
            ok = gains >= max(p.min_gain, p.view_share * gains.max())
            q = int(np.flatnonzero(ok)[np.argmin(sc[picked][ok])])
            i = picked[q]
            r, c = int(rr[i]), int(cc[i])
            gain = float(gains[q])
            has_goal[k] = True
            cost = float(dist[r, c])
            hr, hc = path_heading(parent, dist, (r, c), dist.shape, p.heading_lookahead)
            hx, hy = cm.cell_to_world(hr, hc)
            turn = 0.0
            if (hr, hc) != tuple(start):
                turn = abs(wrap_angle(math.atan2(hy - ctx.pose.y, hx - ctx.pose.x)
                                      - ctx.pose.theta))
            gx, gy = cm.cell_to_world(r, c)
            fx, fy = seg.centroid
            goal = Pose2D(gx, gy, math.atan2(fy - gy, fx - gx))
            score = cost + p.turn_weight * turn - p.gain_weight * min(gain, p.gain_cap)
            # too little to see for so long a drive: only once nothing better is left
            worth = gain >= p.min_gain + p.trip_gain * cost
            (ranked if worth else deferred).append(Candidate(seg, goal, cost, gain, turn, score))
        ranked.sort(key=lambda c: c.score)
        ranked = self._by_tour(ranked, ctx)
        ranked += sorted(deferred, key=lambda c: c.score)
        kept_ids = {k for k, _ in keep}
        unreachable = [f for k, f in enumerate(frontiers) if k in kept_ids and not has_goal[k]]
        blacklisted = [f for k, f in enumerate(frontiers) if k not in kept_ids]
        return Selection(ranked, unreachable, blacklisted)


    def _by_tour(self, ranked: list[Candidate], ctx: SelectionContext) -> list[Candidate]:
        """``ranked`` with the best of its first ``tour_candidates`` by the tour each one
        opens (score plus ``tour_weight`` times the rest of the tour) moved to the front."""
        p = self.params
        k = min(p.tour_candidates, len(ranked))
        if k < 2:
            return ranked
        cm = ctx.costmap
        cells = [cm.world_to_cell(c.goal.x, c.goal.y) for c in ranked[:k]]
        home = None
        if ctx.home is not None and p.tour_home:
            hr, hc = cm.world_to_cell(ctx.home.x, ctx.home.y)
            if cm.in_bounds(hr, hc):
                cells.append(_free_start(cm.data, (hr, hc), ctx.weights))
                home = k
        costs = pairwise_costs(cm.data, cells, ctx.weights, cm.resolution)
        tours = [ranked[i].score + p.tour_weight * _tour_order(i, costs, home)
                 for i in range(k)]
        best = int(np.argmin(tours))
        return [ranked[best]] + ranked[:best] + ranked[best + 1:]


def _spread(order: np.ndarray, rr: np.ndarray, cc: np.ndarray, k: int, spacing: float
            ) -> np.ndarray:
    """Up to ``k`` of the indices ``order`` (best first), each at least ``spacing`` cells
    from those picked before it.

    >>> _spread(np.array([0, 1, 2, 3]), np.array([0, 0, 5, 1]), np.array([0, 1, 0, 0]), 3, 2.0)
    array([0, 2])
    """
    order = np.asarray(order, np.int64)
    r = np.asarray(rr)[order]
    c = np.asarray(cc)[order]
    allowed = np.ones(len(order), bool)  # not within ``spacing`` of a pick so far
    out: list[int] = []
    at = 0
    while len(out) < k:
        left = np.flatnonzero(allowed[at:])
        if len(left) == 0:
            break
        i = at + int(left[0])
        out.append(int(order[i]))
        allowed &= (r - r[i]) ** 2 + (c - c[i]) ** 2 >= spacing * spacing
        at = i + 1
    return np.asarray(out, np.int64)


def split_frontier(f: Frontier, length: float) -> list[Frontier]:
    """``f`` cut into pieces of about ``length`` metres along its main direction (a long
    frontier — the shadow of a wall across a room — is reached and seen piece by piece).

    >>> xy = np.column_stack([np.arange(30) * 0.1, np.zeros(30)])
    >>> f = Frontier(np.zeros((30, 2), np.int64), xy, 3.0)
    >>> [p.size for p in split_frontier(f, 1.0)]
    [10, 10, 10]
    """
    n = f.size
    if length <= 0 or f.length <= length * 1.5 or n < 2:
        return [f]
    centred = f.xy - f.xy.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    t = centred @ vt[0]
    span = float(t.max() - t.min())
    pieces = max(1, int(round(span / length)))
    if pieces == 1:
        return [f]
    edges = np.linspace(t.min(), t.max(), pieces + 1)
    idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, pieces - 1)
    out = []
    per = f.length / n
    for b in range(pieces):
        m = idx == b
        if m.any():
            out.append(Frontier(f.cells[m], f.xy[m], float(m.sum()) * per))
    return out


def _free_start(cost: np.ndarray, start: tuple[int, int], weights: np.ndarray,
                radius: int = 8) -> tuple[int, int]:
    """The robot's cell, or the nearest traversable cell within ``radius`` cells (a robot
    pushed into the inflated zone still plans out of it)."""
    h, w = cost.shape
    r, c = start
    if 0 <= r < h and 0 <= c < w and np.isfinite(weights[cost[r, c]]):
        return r, c
    r0, r1 = max(0, r - radius), min(h, r + radius + 1)
    c0, c1 = max(0, c - radius), min(w, c + radius + 1)
    if r0 >= r1 or c0 >= c1:
        return start
    ok = np.isfinite(weights[cost[r0:r1, c0:c1]])
    if not ok.any():
        return start
    yy, xx = np.nonzero(ok)
    i = int(np.argmin((yy + r0 - r) ** 2 + (xx + c0 - c) ** 2))
    return int(yy[i] + r0), int(xx[i] + c0)
