"""Coverage planning for a zone (the thesis's Algorithm 3, made complete).

:func:`plan_coverage` takes a map, a zone polygon, the robot and where it stands, and
returns one route that cleans the zone:

1. the zone's free space (known free ∩ zone, minus keepout zones) and, inside it, ``Cp``:
   the cells where the robot's centre keeps ``body_radius + clearance_margin`` from the
   edge of every blocked cell (and that the robot can reach from where it stands);
2. places narrower than the robot are reported and left out (:mod:`.narrow`);
3. the lane region (``Cp`` shrunk by the part the edge pass cleans) is split into
   boustrophedon cells (:mod:`.decomposition`) for a handful of sweep angles — the
   dominant wall direction, its normal, the axes and the diagonals — and the angle with
   the fewest turns and shortest lanes wins;
4. each cell gets parallel lanes at most ``cleaning_width - overlap`` apart, swept as a
   zig-zag; cells are visited in a short order (:mod:`.ordering`) starting at the corner
   nearest the robot, joined by A* transits on the global costmap;
5. an edge pass (:mod:`.edge`) follows the boundary of ``Cp`` — walls and furniture —
   where the lanes left cells of ``A`` unclean: along each boundary loop, the runs of
   points whose strip would clean such cells (short gaps bridged) are the candidate
   stretches, and a stretch is driven when it cleans enough per metre; stretches are
   visited nearest first.

:func:`grid_sweep` is the plain baseline: parallel lanes over ``Cp`` at one angle with
no decomposition and no edge pass, row after row.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from cleanbot.core.errors import ConfigError, PlanningError
from cleanbot.core.geometry import Pose2D
from cleanbot.coverage.decomposition import RotatedGrid, decompose, dominant_direction, row_runs
from cleanbot.coverage.edge import edge_loops, join_pieces, resample_loop, ring_runs
from cleanbot.coverage.narrow import NarrowSpace, find_narrow_spaces
from cleanbot.coverage.ordering import order_cells
from cleanbot.coverage.regions import CoverageRegions, Window, coverage_regions, disc, erode
from cleanbot.coverage.tracker import path_coverage, path_length, path_rotation, stamp_path
from cleanbot.coverage.zone import CoverageError, Zone, zone_mask
from cleanbot.planning.astar import AStarParams, AStarWorkspace, plan

__all__ = [
    "CoverageParams", "CoveragePlan", "plan_coverage", "grid_sweep", "plan_figures",
    "transit_params", "transit_costmap",
]


@dataclass(frozen=True, kw_only=True)
class CoverageParams:
    """Parameters of the coverage planner.

    Attributes
    ----------
    overlap : m by which neighbouring lanes' strips overlap (lanes are at most
        ``cleaning_width - overlap`` apart).
    edge_pass : drive round walls and furniture after the lanes.
    edge_overlap : m by which the lanes' strips overlap the edge pass's strip (the lanes
        keep ``cleaning_width - edge_overlap`` from the boundary of ``Cp``).
    clearance_margin : m the robot's body keeps from the edge of any blocked cell, on
        top of its radius, everywhere the plan puts its centre.
    angles : sweep angles (rad, map frame) to try; ``None``: the dominant wall direction,
        its normal, 0, 90°, 45° and 135°.
    turn_cost : m of driving one turn is worth when comparing sweep angles.
    small_obstacle_area : m²; obstacles inside the zone up to this size (table and chair
        legs, a small chair) do not split the sweep into cells: lanes drive round them...
    small_hole_area : m²; ...as long as the part of the floor they close to the robot's
        centre, together with the small obstacles too close to them to pass between, is at
        most this large (a desk among its chairs is one obstacle to sweep round as a cell).
    edge_min_gain : m² of area the lanes missed that a stretch of the edge pass must
        clean per metre (its length plus ``edge_approach``) to be driven (0: drive every
        stretch that cleans anything).
    edge_gap : m; stretches of a boundary loop less than this apart are driven as one.
    edge_approach : m of driving counted for reaching a stretch when judging it.
    edge_min_cells : a boundary point belongs to a stretch when its strip would clean at
        least this many cells the lanes missed.
    detour_offset : m a lane's detour round an obstacle that cuts it keeps from the
        obstacle beyond the clearance of the rest of the plan (0: it follows the same
        outline as the edge pass, and cleans the band along it on the way).
    min_narrow_area : m²; smaller left-over pieces (room corners) are not reported.
    astar : parameters of the transits' A* search.
    """

    overlap: float = 0.03
    edge_pass: bool = True
    edge_overlap: float = 0.08
    clearance_margin: float = 0.008
    angles: tuple[float, ...] | None = None
    turn_cost: float = 0.5
    small_obstacle_area: float = 0.2
    small_hole_area: float = 1.0
    edge_min_gain: float = 0.04
    edge_gap: float = 1.0
    edge_approach: float = 0.3
    edge_min_cells: int = 1
    detour_offset: float = 0.0
    min_narrow_area: float = 0.02
    astar: AStarParams = field(default_factory=AStarParams)

    def __post_init__(self) -> None:
        for name in ("overlap", "edge_overlap", "clearance_margin", "turn_cost",
                     "small_obstacle_area", "small_hole_area", "edge_min_gain",
                     "edge_gap", "edge_approach", "detour_offset", "min_narrow_area"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ConfigError(f"coverage {name} must be a finite number >= 0, got {v}")
        if self.edge_min_cells < 1:
            raise ConfigError(f"coverage edge_min_cells must be >= 1, got {self.edge_min_cells}")
        if self.angles is not None:
            if len(self.angles) == 0 or not all(math.isfinite(a) for a in self.angles):
                raise ConfigError("coverage angles must be a non-empty tuple of finite numbers")


@dataclass(eq=False)
class CoveragePlan:
    """A coverage route and what it was made of.

    ``route`` is the whole path (lanes, links, transits and edge pass joined, map frame);
    ``segments`` the same path in pieces, ``(kind, xy)`` with kind ``"lane"``, ``"link"``
    (between lanes of a cell), ``"transit"`` (between cells and loops) or ``"edge"``.
    """

    route: np.ndarray
    segments: list[tuple[str, np.ndarray]]
    start: Pose2D
    angle: float
    n_cells: int
    n_lanes: int
    lane_spacing: float
    skipped: list[NarrowSpace]
    regions: CoverageRegions
    reachable: np.ndarray  # the plan's Cp, cells of regions.window
    plan_s: float
    cleaning_width: float
    zone: Zone | None = None

    @property
    def length(self) -> float:
        return path_length(self.route)

    @property
    def rotation(self) -> float:
        return path_rotation(self.route)

    def lanes(self) -> list[np.ndarray]:
        return [xy for kind, xy in self.segments if kind == "lane"]


# ---------------------------------------------------------------------------------------
# geometry helpers
# ---------------------------------------------------------------------------------------
class _Frame:
    """Window map-cell coordinates ↔ world coordinates, and straight-segment checks."""

    def __init__(self, grid, win: Window, ok: np.ndarray) -> None:
        self.grid = grid
        self.win = win
        self.ok = ok  # cells of the window a straight link may cross
        o = grid.origin
        self._c, self._s = math.cos(o.theta), math.sin(o.theta)
        self._ox, self._oy = o.x, o.y
        self.res = grid.resolution

    def to_world(self, mx, my) -> np.ndarray:
        lx = (np.asarray(mx, float) + self.win.c0) * self.res
        ly = (np.asarray(my, float) + self.win.r0) * self.res
        x = self._ox + self._c * lx - self._s * ly
        y = self._oy + self._s * lx + self._c * ly
        return np.column_stack([np.atleast_1d(x), np.atleast_1d(y)])

    def to_cells(self, xy) -> tuple[np.ndarray, np.ndarray]:
        xy = np.asarray(xy, float).reshape(-1, 2)
        mx, my = self.grid.world_to_map(xy[:, 0], xy[:, 1])
        return np.asarray(mx) - self.win.c0, np.asarray(my) - self.win.r0

    def valid(self, mx: np.ndarray, my: np.ndarray, eps: float = 1e-6) -> np.ndarray:
        """Whether points lie on ``ok`` cells (a point on a cell border must be on ``ok``
        cells on both sides, so that round-off cannot move it off)."""
        mx = np.asarray(mx, float)
        my = np.asarray(my, float)
        out = np.ones(mx.shape, bool)
        for dx in (-eps, eps):
            for dy in (-eps, eps):
                r = np.floor(my + dy).astype(np.int64)
                c = np.floor(mx + dx).astype(np.int64)
                inside = (r >= 0) & (r < self.win.h) & (c >= 0) & (c < self.win.w)
                ok = np.zeros(r.shape, bool)
                ok[inside] = self.ok[r[inside], c[inside]]
                out &= ok
        return out

    def segment_ok(self, a, b) -> bool:
        """Whether the straight world segment ``a → b`` stays on ``ok`` cells."""
        (ax, bx), (ay, by) = self.to_cells(np.array([a, b]))
        n = max(2, int(math.ceil(math.hypot(bx - ax, by - ay) / 0.25)) + 1)
        t = np.linspace(0.0, 1.0, n)
        return bool(np.all(self.valid(ax + t * (bx - ax), ay + t * (by - ay))))


def transit_costmap(costmap, clearance: float):
    """A copy of ``costmap`` (a ``Costmap2D``) in which every cell whose centre is nearer
    than ``clearance`` m to the edge of a lethal cell is lethal too, so that A* on it
    (with any ``lethal_cost`` up to 253) puts the robot's centre only where a plan may."""
    from cleanbot.coverage.regions import clearance_field
    from cleanbot.maps.costs import LETHAL_OBSTACLE

    out = costmap.copy()
    lethal = out.data == LETHAL_OBSTACLE
    if lethal.any():
        clear = clearance_field(~lethal, out.resolution)
        out.data[(clear < clearance) & ~lethal] = LETHAL_OBSTACLE
    return out


class _Transits:
    """A* transits on the global costmap, straight where a straight line is safe."""

    def __init__(self, costmap, frame: _Frame, params: AStarParams) -> None:
        self.cm = costmap
        self.frame = frame
        self.params = params
        self.ws = AStarWorkspace(costmap.shape)

    def _snap(self, p: np.ndarray) -> np.ndarray:
        """``p``, or the centre of the nearest cell A* may use when ``p``'s cell is lethal
        (a point of a wall-following contour lies between cell centres)."""
        cm = self.cm
        r, c = cm.world_to_cell(p[0], p[1])
        if cm.in_bounds(r, c) and cm.data[r, c] < self.params.lethal_cost:
            return p
        k = 2
        rs = slice(max(0, r - k), min(cm.height, r + k + 1))
        cs = slice(max(0, c - k), min(cm.width, c + k + 1))
        ok = cm.data[rs, cs] < self.params.lethal_cost
        if not ok.any():
            return p
        rr, cc = np.nonzero(ok)
        rr, cc = rr + rs.start, cc + cs.start
        x, y = cm.cell_to_world(rr, cc)
        i = int(np.argmin(np.hypot(np.asarray(x) - p[0], np.asarray(y) - p[1])))
        return np.array([float(np.asarray(x)[i]), float(np.asarray(y)[i])])

    def link(self, a, b) -> np.ndarray | None:
        a = np.asarray(a, float)
        b = np.asarray(b, float)
        if np.hypot(*(b - a)) < 1e-9:
            return np.array([a, b])
        if self.frame.segment_ok(a, b):
            return np.array([a, b])
        sa, sb = self._snap(a), self._snap(b)
        try:
            path = plan(self.cm, Pose2D(sa[0], sa[1]), Pose2D(sb[0], sb[1]), self.params,
                        workspace=self.ws)
        except PlanningError:
            return None
        xy = np.asarray(path.xy, float)
        if len(xy) == 0:
            return None
        xy = np.vstack([sa, xy, sb])
        from cleanbot.planning.smoothing import shortcut

        xy = np.vstack([a, xy, b])
        keep = shortcut(self.cm, xy)
        xy = xy[keep]
        if np.hypot(*(xy[-1] - b)) > 1e-6:
            xy = np.vstack([xy, b])
        return xy


# ---------------------------------------------------------------------------------------
# lanes
# ---------------------------------------------------------------------------------------
def _lane_rows(n_rows: int, spacing: float) -> np.ndarray:
    """Indices (0 .. n_rows-1) of the rows that carry a lane: first and last row, and
    evenly in between at most ``spacing`` rows apart."""
    if n_rows <= 1:
        return np.zeros(1, np.int64)
    span = n_rows - 1
    n = int(math.ceil(span / spacing - 1e-9)) + 1
    return np.unique(np.rint(np.linspace(0, span, n)).astype(np.int64))


def _runs_by_row(runs: np.ndarray, n_rows: int) -> np.ndarray:
    return np.searchsorted(runs[:, 0], np.arange(n_rows + 1))


def _sweep(lane_mask: np.ndarray, plan_mask: np.ndarray, frame: _Frame, angle: float,
           spacing: float, decomposed: bool = True):
    """Lanes at one sweep angle: a list of cells, each a list of ``(2, 2)`` world lanes
    (low-u end first) ordered across the sweep."""
    rg = RotatedGrid.covering(plan_mask, angle)
    lane_r = rg.sample(lane_mask)
    plan_r = rg.sample(plan_mask)
    plan_runs = row_runs(plan_r)
    starts = _runs_by_row(plan_runs, rg.rows)
    if decomposed:
        cells = decompose(lane_r)
    else:
        cells = [_RowSet(lane_r, spacing)]
    half = int(math.floor(spacing / 2.0))
    out = []
    for cell in cells:
        rows, first, last = cell.rows, cell.first, cell.last
        picks = cell.lane_picks(spacing) if not decomposed else _lane_rows(len(rows), spacing)
        lanes = []
        for k in picks:
            i = int(rows[k])
            if decomposed:
                lo = max(0, k - half)
                hi = min(len(rows), k + half + 1)
                u0, u1 = int(first[lo:hi].min()), int(last[lo:hi].max())
                # clip to the run of the plan region that holds this lane
                a, b = starts[i], starts[i + 1]
                seg = plan_runs[a:b]
                hit = np.flatnonzero((seg[:, 1] <= last[k]) & (seg[:, 2] >= first[k]))
                if len(hit):
                    u0 = max(u0, int(seg[hit, 1].min()))
                    u1 = min(u1, int(seg[hit, 2].max()))
                else:
                    u0, u1 = int(first[k]), int(last[k])
            else:
                u0, u1 = int(first[k]), int(last[k])
            pieces = _valid_pieces(rg, frame, i, u0, u1)
            if pieces is None:
                continue
            lanes.append(frame.to_world(pieces[:, 0], pieces[:, 1]))
        if lanes:
            out.append(lanes)
    return out


class _RowSet:
    """Every run of every lane row, in row order (the grid-sweep baseline: no cells)."""

    def __init__(self, mask: np.ndarray, spacing: float) -> None:
        rows_any = np.flatnonzero(mask.any(axis=1))
        self._mask = mask
        runs = row_runs(mask)
        if len(rows_any) == 0:
            self.rows = self.first = self.last = np.zeros(0, np.int64)
            self._picks = np.zeros(0, np.int64)
            return
        lane_rows = rows_any[0] + _lane_rows(int(rows_any[-1] - rows_any[0] + 1), spacing)
        sel = np.isin(runs[:, 0], lane_rows)
        runs = runs[sel]
        self.rows, self.first, self.last = runs[:, 0], runs[:, 1], runs[:, 2]
        self._picks = np.arange(len(runs))

    def lane_picks(self, spacing: float) -> np.ndarray:
        return self._picks


def _valid_pieces(rg: RotatedGrid, frame: _Frame, i: int, u0: int, u1: int,
                  min_cells: float = 1.0) -> np.ndarray | None:
    """The lane on turned row ``i`` from column ``u0`` to ``u1``, cut into the stretches
    that stay on the plan region of the map (a small obstacle on the lane is driven round
    between two stretches): ``(2m, 2)`` ``(mx, my)`` stretch ends in order along the lane,
    or ``None`` when nothing is left."""
    n = max(2, 4 * (u1 - u0) + 1)
    j = np.linspace(u0, u1, n)
    mx, my = rg.to_map(np.full(n, i), j)
    ok = frame.valid(mx, my)
    if ok.all():
        return np.column_stack([mx[[0, -1]], my[[0, -1]]])
    p = np.concatenate([[0], ok.astype(np.int8), [0]])
    d = np.diff(p)
    s = np.flatnonzero(d == 1)
    e = np.flatnonzero(d == -1) - 1
    # a point on a cell of the plan region may lie half a cell nearer the obstacle than
    # the cell's centre: where the lane is cut, its stretches end half a cell back
    s = np.where(s > 0, s + 2, s)
    e = np.where(e < n - 1, e - 2, e)
    long_ = (e - s) / 4.0 >= min_cells
    s, e = s[long_], e[long_]
    if len(s) == 0:
        return None
    idx = np.stack([s, e], axis=1).ravel()
    return np.column_stack([mx[idx], my[idx]])


def _zigzag(lanes: list[np.ndarray], from_top: bool, from_high: bool) -> list[np.ndarray]:
    """The lanes (each ``(2m, 2)`` stretch ends, low-u end first) in zig-zag order and
    direction."""
    seq = lanes[::-1] if from_top else lanes
    out = []
    high = from_high
    for lane in seq:
        out.append(lane[::-1] if high else lane)
        high = not high
    return out


_VARIANTS = ((False, False), (False, True), (True, False), (True, True))


def _score(cells: list[list[np.ndarray]], turn_cost: float) -> float:
    n = sum(len(c) for c in cells)
    length = sum(path_length(lane) for c in cells for lane in c)
    return length + 2.0 * turn_cost * n


def _candidate_angles(blocked: np.ndarray, grid_yaw: float, params: CoverageParams
                      ) -> list[float]:
    """Sweep angles in the window's map frame (lanes along them), without duplicates."""
    if params.angles is not None:
        cand = [a - grid_yaw for a in params.angles]
    else:
        cand = [0.0, math.pi / 2, math.pi / 4, 3 * math.pi / 4]
        d = dominant_direction(blocked)
        if d is not None:
            cand = [d, d + math.pi / 2] + cand
    out: list[float] = []
    for a in cand:
        a = float(np.mod(a, math.pi))
        if all(abs(np.angle(np.exp(2j * (a - b)))) > math.radians(2.0) for b in out):
            out.append(a)
    return out


# ---------------------------------------------------------------------------------------
# the planner
# ---------------------------------------------------------------------------------------
def _setup(grid, zone, robot, start, keepout, params, costmap):
    from cleanbot.maps.costmap import global_costmap
    from cleanbot.maps.layers.keepout import as_zones, rasterize_zones

    if isinstance(zone, np.ndarray) and zone.dtype == bool:
        if zone.shape != grid.shape:
            raise ConfigError(f"a zone mask must have the map's shape {grid.shape}, "
                              f"got {zone.shape}")
        if not zone.any():
            raise CoverageError("the zone mask has no cell")
        z, zmask = None, zone
    else:
        z = Zone.of(zone)
        zmask = zone_mask(z, grid)
    keep = as_zones(keepout)
    kmask = rasterize_zones(keep, grid) if keep else None
    width = float(robot.cleaning_width)
    radius = float(robot.body_radius)
    regions = coverage_regions(grid.free_mask(), zmask, grid.resolution, body_radius=radius,
                               cleaning_width=width, keepout=kmask)
    if costmap is None:
        costmap = global_costmap(grid, robot=robot, keepout=keep, with_obstacle_layer=False)
    cm = getattr(costmap, "costmap", costmap)
    cm = transit_costmap(cm, radius + params.clearance_margin)
    win = regions.window
    lethal = int(params.astar.lethal_cost)
    traversable = cm.data < lethal
    # 4-connected: A* never squeezes diagonally between two blocked cells
    labels, _ = ndimage.label(traversable)
    lab_win = labels[win.slices]
    plan_mask = regions.free & (regions.clearance >= radius + params.clearance_margin)
    if start is not None:
        r, c = cm.world_to_cell(start.x, start.y)
        lab = int(labels[r, c]) if cm.in_bounds(r, c) else 0
        if lab == 0:
            k = int(math.ceil(0.5 / cm.resolution))
            rs = slice(max(0, r - k), max(0, r + k + 1))
            cs = slice(max(0, c - k), max(0, c + k + 1))
            near = labels[rs, cs]
            if near.size and near.max() > 0:
                rr, cc = np.nonzero(near)
                i = int(np.argmin((rr + rs.start - r) ** 2 + (cc + cs.start - c) ** 2))
                lab = int(near[rr[i], cc[i]])
        reach = lab_win == lab if lab > 0 else np.zeros_like(plan_mask)
    else:
        cand = lab_win[plan_mask]
        if cand.size == 0:
            reach = np.zeros_like(plan_mask)
        else:
            lab = int(np.bincount(cand).argmax())
            reach = lab_win == lab
    plan_mask &= reach
    return z, regions, cm, plan_mask, reach


def _skipped(regions: CoverageRegions, reach: np.ndarray, frame: _Frame, radius: float,
             params: CoverageParams) -> list[NarrowSpace]:
    res = regions.resolution
    out = []
    for cells, area, width in find_narrow_spaces(regions.free, regions.C, res, radius,
                                                 min_area=params.min_narrow_area):
        xy = frame.to_world(cells[:, 1].mean() + 0.5, cells[:, 0].mean() + 0.5)[0]
        out.append(NarrowSpace(float(xy[0]), float(xy[1]), area, width, "narrow"))
    lost = regions.C & ~reach
    if lost.any():
        labels, n = ndimage.label(lost, structure=np.ones((3, 3), bool))
        dist = ndimage.distance_transform_edt(np.pad(regions.free, 1))[1:-1, 1:-1] * res
        for k in range(1, n + 1):
            cells = np.argwhere(labels == k)
            area = len(cells) * res**2
            if area < params.min_narrow_area:
                continue
            xy = frame.to_world(cells[:, 1].mean() + 0.5, cells[:, 0].mean() + 0.5)[0]
            width = float(2.0 * dist[labels == k].max() - res)
            out.append(NarrowSpace(float(xy[0]), float(xy[1]), area, width, "unreachable"))
    return out


def plan_coverage(
    grid,
    zone,
    robot,
    *,
    start: Pose2D | None = None,
    keepout: Iterable = (),
    params: CoverageParams | None = None,
    costmap=None,
) -> CoveragePlan:
    """Plan a route that cleans ``zone`` on ``grid``.

    Parameters
    ----------
    grid : the map (:class:`~cleanbot.maps.grid.OccupancyGrid`).
    zone : a :class:`~cleanbot.coverage.zone.Zone`, ``(N, 2)`` points, ``"x,y x,y ..."``, or
        a boolean mask of map cells (a segmented room).
    robot : the :class:`~cleanbot.robot.model.RobotModel` (body radius, cleaning width).
    start : where the robot stands (the route starts at the corner nearest to it, and only
        what it can reach from there is planned); ``None``: the largest reachable part.
    keepout : no-go zones (:class:`~cleanbot.maps.layers.keepout.KeepoutZone` or points).
    costmap : the global costmap (or its ``LayeredCostmap``) to plan transits on; built
        from ``grid``, ``robot`` and ``keepout`` when omitted (pass one to plan many zones
        on one map).

    Raises
    ------
    ZoneError : the zone is malformed or misses the map.
    CoverageError : nothing in the zone is free and reachable.
    """
    params = params or CoverageParams()
    tic = time.perf_counter()
    z, regions, cm, plan_mask, reach = _setup(grid, zone, robot, start, keepout, params, costmap)
    frame = _Frame(grid, regions.window, plan_mask)
    width = float(robot.cleaning_width)
    res = grid.resolution
    skipped = _skipped(regions, reach, frame, float(robot.body_radius), params)
    if not plan_mask.any():
        raise CoverageError(
            "nothing in the zone is free space the robot can reach (zone on walls or "
            "unknown space, or narrower than the robot everywhere)"
        )
    spacing_m = width - params.overlap
    if spacing_m <= 0:
        raise ConfigError("coverage overlap must be smaller than the cleaning width")
    inset = (width - params.edge_overlap) if params.edge_pass else 0.0
    sweep_mask = _without_small_obstacles(regions, plan_mask, float(robot.body_radius),
                                          params)
    lane_mask = erode(sweep_mask, inset / res) if inset > 0 else sweep_mask
    spacing = spacing_m / res
    best = None
    blocked = ~regions.free
    for a in _candidate_angles(blocked, grid.origin.theta, params):
        cells = _sweep(lane_mask, plan_mask, frame, a, spacing) if lane_mask.any() else []
        s = _score(cells, params.turn_cost)
        if best is None or s < best[0] - 1e-9:
            best = (s, a, cells)
    _, angle, cells = best
    here = np.array([start.x, start.y]) if start is not None else None
    transits = _Transits(cm, frame, params.astar)
    loops, contours = [], None
    if params.edge_pass:
        loops = _boundary_loops(regions, reach, frame, robot, params)
        hug = loops if params.detour_offset <= 0 else _boundary_loops(
            regions, reach, frame, robot, params, params.detour_offset)
        contours = _Contours(hug, frame, snap=1.5 + params.detour_offset / res)
    segments = _route_cells(cells, here, transits, contours)
    if params.edge_pass:
        segments += _edge_segments(regions, frame, transits, robot, params, segments,
                                   here, loops)
    if not segments:
        raise CoverageError("the zone's free space is too small to plan a route in")
    route = _join(segments)
    th = _start_heading(route)
    return CoveragePlan(
        route=route, segments=segments, start=Pose2D(route[0, 0], route[0, 1], th),
        angle=float(angle + grid.origin.theta), n_cells=len(cells),
        n_lanes=sum(1 for k, _ in segments if k == "lane"), lane_spacing=spacing_m,
        skipped=skipped, regions=regions, reachable=plan_mask,
        plan_s=time.perf_counter() - tic, cleaning_width=float(robot.cleaning_width), zone=z,
    )


def _without_small_obstacles(regions: CoverageRegions, plan_mask: np.ndarray, radius: float,
                             params: CoverageParams) -> np.ndarray:
    """``plan_mask`` as if the small obstacles inside the zone (table and chair legs) were
    not there: lanes are laid out over them and drive round them, instead of the sweep
    being split into cells around each."""
    res = regions.resolution
    if params.small_obstacle_area <= 0:
        return plan_mask
    blocked = ~regions.free
    labels, n = ndimage.label(blocked, structure=np.ones((3, 3), bool))
    if n <= 1:
        return plan_mask
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    small = (sizes * res**2 <= params.small_obstacle_area)
    small[0] = False
    small[border] = False
    if not small.any():
        return plan_mask
    from cleanbot.coverage.regions import clearance_field

    # small obstacles nearer each other than the robot can pass are one obstacle: keep
    # them in only when the floor they close to the robot's centre is large
    near = clearance_field(~small[labels], res) < radius + params.clearance_margin
    groups, n_groups = ndimage.label(near, structure=np.ones((3, 3), bool))
    hole = np.bincount(groups.ravel(), minlength=n_groups + 1) * res**2
    hole[0] = np.inf
    big_group = np.unique(groups[(hole[groups] > params.small_hole_area) & (labels > 0)])
    small[np.unique(labels[np.isin(groups, big_group) & (labels > 0)])] = False
    if not small.any():
        return plan_mask
    free = regions.free | small[labels]

    big = clearance_field(free, res) >= radius + params.clearance_margin
    lab, _ = ndimage.label(big, structure=np.ones((3, 3), bool))
    keep = np.unique(lab[plan_mask])
    keep = keep[keep > 0]
    return np.isin(lab, keep)


def transit_params(robot, resolution: float, astar: AStarParams | None = None, *,
                   margin: float = 0.003) -> AStarParams:
    """A* parameters for driving coverage routes on costmaps inflated with
    ``measure_to_edge`` (:class:`~cleanbot.maps.layers.inflation.InflationLayerParams`):
    cells whose centre is nearer than ``body_radius + margin`` to the edge of an obstacle
    cell are not entered."""
    from dataclasses import replace

    from cleanbot.maps.layers.inflation import InflationLayerParams, edge_inflation_cost

    astar = astar or AStarParams()
    r = float(robot.body_radius)
    k = InflationLayerParams().cost_scaling_factor
    lethal = int(edge_inflation_cost(np.array([r + margin]), r, k)[0]) + 1
    return replace(astar, lethal_cost=int(min(astar.lethal_cost, lethal)))


def _start_heading(route: np.ndarray) -> float:
    d = np.diff(route, axis=0)
    nz = np.flatnonzero(np.hypot(d[:, 0], d[:, 1]) > 1e-9)
    return float(math.atan2(d[nz[0], 1], d[nz[0], 0])) if len(nz) else 0.0


def _detour(a, b, transits: _Transits, contours: _Contours | None) -> np.ndarray | None:
    """Round whatever cuts a lane between its stretches ``a`` and ``b``: along the
    obstacle's outline when there is one next to both (and it is not much longer than
    a transit), else an A* transit."""
    hug = contours.detour(a, b) if contours is not None else None
    if hug is not None:
        xy, length = hug
        if length <= 2.0 * float(np.hypot(*(np.asarray(b) - np.asarray(a)))) + 0.5:
            return xy
        link = transits.link(a, b)
        if link is None or path_length(link) >= length:
            return xy
        return link
    return transits.link(a, b)


def _route_cells(cells, here, transits: _Transits, contours: _Contours | None = None
                 ) -> list[tuple[str, np.ndarray]]:
    """Order the cells, sweep each as a zig-zag and join them."""
    if not cells:
        return []
    n = len(cells)
    entries = np.zeros((n, 4, 2))
    exits = np.zeros((n, 4, 2))
    paths: list[list[np.ndarray]] = []
    for c, lanes in enumerate(cells):
        ps = []
        for v, (top, high) in enumerate(_VARIANTS):
            p = _zigzag(lanes, top, high)
            entries[c, v] = p[0][0]
            exits[c, v] = p[-1][-1]
            ps.append(p)
        paths.append(ps)
    reverse = np.zeros((n, 4), np.int64)
    for c in range(n):
        for v in range(4):
            d = (np.hypot(*(entries[c] - exits[c, v]).T) + np.hypot(*(exits[c] - entries[c, v]).T))
            reverse[c, v] = int(np.argmin(d))
    origin = here if here is not None else entries[0, 0]
    order, variants = order_cells(origin, entries, exits, reverse)
    segments: list[tuple[str, np.ndarray]] = []
    cur = None
    for c, v in zip(order, variants, strict=True):
        lanes = paths[c][v]
        if cur is not None:
            link = transits.link(cur, lanes[0][0])
            if link is None:
                continue  # cannot get there: leave the cell out
            segments.append(("transit", link))
        prev = None
        for lane in lanes:
            if prev is not None:
                link = transits.link(prev, lane[0])
                if link is None:
                    break
                segments.append(("link", link))
            for k in range(0, len(lane), 2):
                if k > 0:
                    detour = _detour(lane[k - 1], lane[k], transits, contours)
                    if detour is None:
                        break
                    segments.append(("link", detour))
                segments.append(("lane", lane[k:k + 2].copy()))
                prev = lane[k + 1]
        cur = segments[-1][1][-1]
    return segments


def _edge_segments(regions, frame: _Frame, transits: _Transits, robot, params,
                   segments, here, loops) -> list[tuple[str, np.ndarray]]:
    """The edge pass: the stretches of the boundary of ``Cp`` along which the route so
    far leaves cells of ``A`` unclean and that are worth driving, in a short order."""
    pieces = _edge_pieces(regions, frame, robot, params, segments, loops)
    if not pieces:
        return []
    if segments:
        cur = segments[-1][1][-1]
    elif here is not None:
        cur = here
    else:
        cur = pieces[0][0]
    out: list[tuple[str, np.ndarray]] = []
    first = not segments
    for piece in join_pieces(pieces, cur):
        if not first:
            link = transits.link(cur, piece[0])
            if link is None:
                continue
            out.append(("transit", link))
        first = False
        out.append(("edge", piece))
        cur = piece[-1]
    return out


def _boundary_loops(regions, reach, frame: _Frame, robot, params, offset: float = 0.0
                    ) -> list[tuple[np.ndarray, np.ndarray]]:
    """The boundary loops of ``Cp`` (walls and furniture outlines the robot's centre
    follows at its clearance, plus ``offset`` m), each as ``(ring, ok)``: open ``(K, 2)``
    window-cell points at most half a cell apart and whether each lies next to a cell of
    the plan region."""
    res = regions.resolution
    # a hair inside the margin, so that the strip reaches the cells at exactly half its
    # width from the boundary of C (the contour stays in the cells of Cp)
    level = float(robot.body_radius) + params.clearance_margin + offset - 0.02 * res
    # unreachable space has no edge. Zeroed, the cells just outside ``reach`` also pull the
    # contour out towards the centres of the first cells inside it: along a straight wall
    # it runs up to 3 mm beyond ``level`` (17.3 cm from the face at a 5 mm margin, not 16.9)
    clear = np.where(reach, regions.clearance, 0.0)
    loops = []
    for loop in edge_loops(clear, level, min_length=1.0, simplify=0.02):
        ring = resample_loop(loop, 0.5)[:-1]
        ok = np.zeros(len(ring), bool)
        for dx in (-0.5, 0.5):
            for dy in (-0.5, 0.5):
                ok |= frame.valid(ring[:, 0] + dx, ring[:, 1] + dy)
        if ok.mean() > 0.5:
            loops.append((ring, ok))
    return loops


class _Contours:
    """Detours that follow the boundary of ``Cp``: round an obstacle that cuts a lane,
    the robot hugs the obstacle's outline on the shorter side (cleaning the band along
    it, which the edge pass then need not drive again) instead of taking an A* path
    that keeps away from it."""

    def __init__(self, loops: list[tuple[np.ndarray, np.ndarray]], frame: _Frame,
                 snap: float = 1.5) -> None:
        from scipy.spatial import cKDTree

        self.frame = frame
        self.snap = snap  # cells: how far a lane end may lie from the outline
        self.rings = [ring for ring, _ in loops]
        self.arc = []  # cumulative length along each ring, closed (K + 1 values)
        for ring in self.rings:
            step = np.hypot(*np.diff(np.vstack([ring, ring[:1]]), axis=0).T)
            self.arc.append(np.concatenate([[0.0], np.cumsum(step)]))
        if self.rings:
            pts = np.vstack(self.rings)
            self.owner = np.concatenate([np.full(len(r), i) for i, r in enumerate(self.rings)])
            self.index = np.concatenate([np.arange(len(r)) for r in self.rings])
            self.tree = cKDTree(pts)
        else:
            self.tree = None

    def _nearest(self, p_cells):
        d, k = self.tree.query(p_cells)
        if d > self.snap:
            return None
        return int(self.owner[k]), int(self.index[k])

    def detour(self, a, b) -> tuple[np.ndarray, float] | None:
        """The world path ``a`` → outline → ``b`` along the shorter way round the outline
        both lie next to, and its length (m); ``None`` when they are not next to one
        outline."""
        if self.tree is None:
            return None
        (ax,), (ay,) = self.frame.to_cells([a])
        (bx,), (by,) = self.frame.to_cells([b])
        na, nb = self._nearest((ax, ay)), self._nearest((bx, by))
        if na is None or nb is None or na[0] != nb[0]:
            return None
        loop, i, j = na[0], na[1], nb[1]
        ring, arc = self.rings[loop], self.arc[loop]
        n = len(ring)
        total = arc[-1]
        fwd = (arc[j] - arc[i]) % total if total > 0 else 0.0
        if fwd <= total - fwd:
            idx = (i + np.arange((j - i) % n + 1)) % n
        else:
            idx = (i - np.arange((i - j) % n + 1)) % n
        pts = ring[idx]
        xy = np.vstack([a, self.frame.to_world(pts[:, 0], pts[:, 1]), b])
        return xy, path_length(xy)


def _edge_pieces(regions, frame: _Frame, robot, params, segments,
                 loops: list[tuple[np.ndarray, np.ndarray]]) -> list[np.ndarray]:
    """Stretches (world ``(K, 2)``) of the boundary loops of ``Cp`` along which the strip
    cleans cells of ``A`` that ``segments`` leave: runs of loop points with at least
    ``edge_min_cells`` such cells within the strip's reach (gaps up to ``edge_gap`` m
    bridged), each kept when it cleans at least ``edge_min_gain`` m² per metre of its
    length plus ``edge_approach``, best first, each judged after the ones kept before."""
    res = regions.resolution
    radius = 0.5 * float(robot.cleaning_width) / res
    done = np.zeros(regions.A.shape, bool)
    for _, xy in segments:
        mx, my = frame.to_cells(xy)
        stamp_path(done, mx, my, radius)
    missed = regions.A & ~done
    if not missed.any():
        return []
    # only what an edge pass can clean at all counts (not the corners no strip reaches)
    reachable = np.zeros_like(done)
    for ring, _ in loops:
        closed = np.vstack([ring, ring[:1]])
        stamp_path(reachable, closed[:, 0], closed[:, 1], radius)
    missed &= reachable
    if not missed.any():
        return []
    # missed cells within the strip's reach of each cell (a little more: a loop point is
    # up to half a cell from its cell's centre)
    near = ndimage.convolve(missed.astype(np.int32), disc(radius + 0.5).astype(np.int32),
                            mode="constant")
    h, w = missed.shape
    gap = int(round(params.edge_gap / (0.5 * res)))
    cand = []
    for ring, ok in loops:
        r = np.clip(np.floor(ring[:, 1]).astype(np.int64), 0, h - 1)
        c = np.clip(np.floor(ring[:, 0]).astype(np.int64), 0, w - 1)
        need = (near[r, c] >= params.edge_min_cells) & ok
        for run in ring_runs(need, gap):
            if len(run) >= 2:
                cand.append(ring[run])
    if not cand:
        return []
    cells = []
    for piece in cand:
        m = np.zeros_like(done)
        stamp_path(m, piece[:, 0], piece[:, 1], radius)
        cells.append(m & missed)
    lengths = [path_length(p) * res for p in cand]
    left = list(range(len(cand)))
    kept = []
    got = np.zeros_like(done)
    while left:
        gains = [np.count_nonzero(cells[i] & ~got) * res**2
                 / (lengths[i] + params.edge_approach) for i in left]
        k = int(np.argmax(gains))
        if gains[k] < params.edge_min_gain:
            break
        i = left.pop(k)
        kept.append(frame.to_world(cand[i][:, 0], cand[i][:, 1]))
        got |= cells[i]
    return kept


def _join(segments: list[tuple[str, np.ndarray]]) -> np.ndarray:
    pts = [segments[0][1]]
    for _, xy in segments[1:]:
        pts.append(xy[1:] if np.allclose(xy[0], pts[-1][-1]) else xy)
    route = np.vstack(pts)
    keep = np.concatenate([[True], np.hypot(*np.diff(route, axis=0).T) > 1e-9])
    return route[keep]


# ---------------------------------------------------------------------------------------
# the grid-sweep baseline
# ---------------------------------------------------------------------------------------
def grid_sweep(
    grid,
    zone,
    robot,
    *,
    start: Pose2D | None = None,
    keepout: Iterable = (),
    params: CoverageParams | None = None,
    costmap=None,
    angle: float = 0.0,
) -> CoveragePlan:
    """The plain baseline: lanes one ``cleaning_width - overlap`` apart over the whole of
    ``Cp`` at ``angle``, every run of a lane row in turn, rows in boustrophedon order
    (alternating direction), joined by straight links or A* transits; no decomposition,
    no edge pass."""
    params = params or CoverageParams()
    tic = time.perf_counter()
    z, regions, cm, plan_mask, reach = _setup(grid, zone, robot, start, keepout, params, costmap)
    frame = _Frame(grid, regions.window, plan_mask)
    if not plan_mask.any():
        raise CoverageError("nothing in the zone is free space the robot can reach")
    res = grid.resolution
    spacing_m = float(robot.cleaning_width) - params.overlap
    rows = _sweep(plan_mask, plan_mask, frame, angle - grid.origin.theta, spacing_m / res,
                  decomposed=False)
    lanes = rows[0] if rows else []
    # group runs by lane row, alternate the direction row by row
    transits = _Transits(cm, frame, params.astar)
    here = np.array([start.x, start.y]) if start is not None else None
    ordered = _boustrophedon_rows(lanes, angle - grid.origin.theta, here)
    segments: list[tuple[str, np.ndarray]] = []
    cur = None
    for lane in ordered:
        if cur is not None:
            link = transits.link(cur, lane[0])
            if link is None:
                continue
            kind = "link" if path_length(link) <= 2.0 * spacing_m else "transit"
            segments.append((kind, link))
        segments.append(("lane", lane))
        cur = lane[-1]
    if not segments:
        raise CoverageError("the zone's free space is too small to plan a route in")
    route = _join(segments)
    return CoveragePlan(
        route=route, segments=segments, start=Pose2D(route[0, 0], route[0, 1],
                                                     _start_heading(route)),
        angle=float(angle), n_cells=1, n_lanes=len(ordered), lane_spacing=spacing_m,
        skipped=_skipped(regions, reach, frame, float(robot.body_radius), params),
        regions=regions, reachable=plan_mask, plan_s=time.perf_counter() - tic,
        cleaning_width=float(robot.cleaning_width), zone=z,
    )


def _boustrophedon_rows(lanes: list[np.ndarray], angle: float, here) -> list[np.ndarray]:
    if not lanes:
        return []
    ca, sa = math.cos(angle), math.sin(angle)
    v = np.array([-lane[0, 0] * sa + lane[0, 1] * ca for lane in lanes])
    u = np.array([lane[0, 0] * ca + lane[0, 1] * sa for lane in lanes])
    key = np.round(v / 1e-3).astype(np.int64)
    groups = [np.flatnonzero(key == k) for k in np.unique(key)]
    groups = [g[np.argsort(u[g])] for g in groups]
    best = None
    for top in (False, True):
        for high in (False, True):
            seq = []
            h = high
            for g in (groups[::-1] if top else groups):
                idx = g[::-1] if h else g
                seq += [lanes[i][::-1] if h else lanes[i] for i in idx]
                h = not h
            d = 0.0 if here is None else float(np.hypot(*(seq[0][0] - here)))
            if best is None or d < best[0]:
                best = (d, seq)
    return best[1]


# ---------------------------------------------------------------------------------------
# figures of a plan
# ---------------------------------------------------------------------------------------
def plan_figures(plan_: CoveragePlan, grid, cleaning_width: float) -> dict:
    """Coverage of ``A`` by the planned route, its length against the lower bound, turning
    and planning time."""
    reg = plan_.regions
    cov, _ = path_coverage(plan_.route, grid, reg.window, reg.A, cleaning_width)
    lb = reg.lower_bound(cleaning_width)
    return {
        "coverage": cov,
        "length": plan_.length,
        "lower_bound": lb,
        "length_ratio": plan_.length / lb if lb > 0 else float("nan"),
        "rotation_rad": plan_.rotation,
        "plan_s": plan_.plan_s,
        "cells": plan_.n_cells,
        "lanes": plan_.n_lanes,
        "area_A": reg.area(reg.A),
    }
