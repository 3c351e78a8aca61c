"""Room segmentation of an occupancy map: clearance-tree seeds grown back by watershed.

The method refines the distance-transform segmentation compared by Bormann et al. (2016,
"Room segmentation: survey, implementation, and analysis", ICRA): instead of one global
threshold on the clearance (the Euclidean distance to the nearest obstacle), it walks the
tree of the clearance's superlevel sets and decides at every saddle on its own.

1. **Free space.** Free cells, plus small obstacle islands that do not touch the map's
   border (furniture legs, tables, noise specks): they do not separate rooms, and the cells
   under a table belong to the room around it. Free regions smaller than
   ``min_free_area`` (specks outside the building) are dropped; unknown space never
   becomes a room.
2. **Door lines from wall ends** (:mod:`cleanbot.rooms.doors_geometry`). A door wider
   than the corridor it opens onto, or a wall ending short of the opposite wall, leaves
   no saddle in the clearance; the wall ends (jambs) still mark it. Straight lines up to
   ``jamb_max_width`` long between two jambs facing each other, or continuing a wall end
   to the first obstacle, are drawn into the map as walls for the clearance and the
   watershed, and their cells are given to a neighbouring room at the end.
3. **Clearance tree.** The clearance ``d`` of the free space is thresholded at levels
   ``t`` from ``door_max_width / 2`` down to ``door_min_width / 2``. Going down, regions of
   ``{d > t}`` grow and join. Where several seeds meet at a level ``t`` they are separated
   only by passages narrower than ``2 t`` - doorways - and stay apart if at least two of
   them are *room-like*: an area of at least ``min_seed_area`` above the level and a peak
   clearance at least ``min_contrast`` above it. The seeds that are not room-like on their
   own are pooled first (the pieces of a corridor often meet each other at the level they
   meet a room) and the pool counts as one more seed if it is room-like. Otherwise they
   all fuse into one seed (a narrowing inside a room or corridor is not a door).
4. **Growth.** The seeds grow back over the whole free space by a watershed on ``-d``, so
   that neighbouring rooms meet on the clearance minima - the door lines.
5. **Clean-up.** Segments smaller than ``min_room_area`` are merged into the neighbour
   they share the longest border with; free pockets no seed reaches become rooms of their
   own if large enough.
6. **Mouths.** A room open along its whole side onto a corridor has neither a saddle nor
   wall ends. A segment that is not convex is cut along the straight line between two
   concave wall corners of its outline, or points where a wall meets the border with
   another segment (parallel to the outline's edges there, at most ``mouth_max_width``
   long, running along the corridor) when that leaves a compact, convex, deep enough
   room on one side and an elongated corridor on the other; the pieces are examined
   again.

From the label image come the rooms (area, centroid, outline polygon), the doorways (the
border between two rooms: end points, width) and the room adjacency graph.

Cost: one Euclidean distance transform, ``~(door_max_width - door_min_width) /
(2 level_step)`` connected-component labellings and one watershed, all on the bounding box
of the free space (about a second for a 2000 x 2000 map).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from cleanbot.core.errors import ConfigError, MapError
from cleanbot.core.geometry import Pose2D
from cleanbot.maps.grid import OccupancyGrid

__all__ = [
    "SegmentationParams",
    "SegmentedRoom",
    "Doorway",
    "RoomSegmentation",
    "segment_rooms",
    "segment_free_space",
    "rooms_from_labels",
    "doorways_from_labels",
    "label_outline",
]

_EIGHT = np.ones((3, 3), bool)
_FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], bool)


@dataclass(frozen=True, kw_only=True)
class SegmentationParams:
    """Parameters of :func:`segment_rooms` (lengths in metres, areas in square metres).

    Attributes
    ----------
    free_threshold : int
        Occupancy values ``0..free_threshold`` are free.
    door_min_width, door_max_width : float
        Passages between these widths can be doorways; narrower gaps are not passable and
        wider openings join their two sides into one room.
    level_step : float
        Spacing of the clearance levels (at least half a cell is used).
    min_seed_area : float
        Area a room must have above the clearance level at which it meets its neighbour.
    min_seed_shape : float
        ... and at least this times the square of that level: the bulge of a corridor
        junction is no room, a room behind a wide opening is.
    min_contrast : float
        How much a room's largest clearance must exceed the level at which it meets its
        neighbour (a narrowing of a corridor is no door).
    min_room_area : float
        Smaller segments are merged into a neighbour.
    furniture_max_extent : float
        Obstacle islands (not touching the map border) no longer than this - table and
        chair legs, noise specks - are treated as free space while segmenting.
    furniture_max_area : float
        Obstacle islands up to this area that a single room surrounds are given to that
        room in the label image (the floor under a cupboard belongs to its room).
    min_free_area : float
        Free regions smaller than this (specks outside the building) are no rooms.
    jamb_max_width : float
        Longest door line drawn from wall ends (0 turns the rule off).
    mouth_max_width : float
        Longest mouth line that splits a room off a corridor segment (0 turns the rule
        off).
    mouth_min_room_area : float
        Smallest room split off across a mouth.
    mouth_min_solidity : float
        Segments at least this convex (area over convex-hull area) are not split; the room
        split off must be at least this convex.
    mouth_max_room_elongation : float
        Largest elongation (area over the square of the widest inscribed disc's diameter)
        of the room split off.
    mouth_min_corridor_elongation : float
        Smallest elongation of what remains (a corridor; an L- or T-shaped junction piece of
        a corridor is less elongated than a straight one).
    mouth_aligned_ends : int
        How many ends of a mouth line must continue an edge of the outline (0..2); at least
        one of them must be a wall.
    mouth_min_depth : float
        The room split off must have an area of at least this times the square of the
        mouth's width (a shallow bay is part of the corridor).
    """

    free_threshold: int = 25
    door_min_width: float = 0.4
    door_max_width: float = 1.6
    level_step: float = 0.025
    min_seed_area: float = 0.3
    min_seed_shape: float = 0.0
    min_contrast: float = 0.1
    min_room_area: float = 1.0
    furniture_max_area: float = 1.5
    furniture_max_extent: float = 0.5
    min_free_area: float = 0.25
    jamb_max_width: float = 3.0
    mouth_max_width: float = 8.0
    mouth_min_room_area: float = 4.0
    mouth_min_solidity: float = 0.9
    mouth_max_room_elongation: float = 3.0
    mouth_min_corridor_elongation: float = 2.8
    mouth_aligned_ends: int = 2
    mouth_min_depth: float = 0.6

    def __post_init__(self) -> None:
        if isinstance(self.free_threshold, bool) or not isinstance(self.free_threshold, int):
            raise ConfigError(f"free_threshold must be an integer, got {self.free_threshold!r}")
        if not 0 <= self.free_threshold < 100:
            raise ConfigError(f"free_threshold must lie in 0..99, got {self.free_threshold}")
        for name in (
            "door_min_width",
            "door_max_width",
            "level_step",
            "min_seed_area",
            "min_seed_shape",
            "min_contrast",
            "min_room_area",
            "furniture_max_area",
            "furniture_max_extent",
            "min_free_area",
            "jamb_max_width",
            "mouth_max_width",
            "mouth_min_room_area",
            "mouth_min_solidity",
            "mouth_max_room_elongation",
            "mouth_min_corridor_elongation",
            "mouth_min_depth",
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ConfigError(f"{name} must be a finite number, got {v!r}")
            if v < 0:
                raise ConfigError(f"{name} must not be negative, got {v!r}")
        if self.mouth_aligned_ends not in (0, 1, 2) or isinstance(self.mouth_aligned_ends, bool):
            raise ConfigError(
                f"mouth_aligned_ends must be 0, 1 or 2, got {self.mouth_aligned_ends!r}"
            )
        if self.level_step <= 0:
            raise ConfigError(f"level_step must be positive, got {self.level_step}")
        if not 0 < self.door_min_width < self.door_max_width:
            raise ConfigError(
                "door widths must satisfy 0 < door_min_width < door_max_width, got "
                f"{self.door_min_width} and {self.door_max_width}"
            )


@dataclass(frozen=True, kw_only=True)
class SegmentedRoom:
    """One room of a segmentation.

    Attributes
    ----------
    label : int
        Its value in the label image (1..n).
    area_m2 : float
        Number of cells times the cell area.
    centroid : tuple of float
        Mean of its cell centres (world frame); may lie outside an L-shaped room.
    polygon : tuple of (x, y)
        Outline of its largest connected part (world frame, counter-clockwise, holes left
        out), traced along the cell edges and simplified by half a cell.
    """

    label: int
    area_m2: float
    centroid: tuple[float, float]
    polygon: tuple[tuple[float, float], ...]


@dataclass(frozen=True, kw_only=True)
class Doorway:
    """A passage between two rooms: the line where their label regions meet.

    Attributes
    ----------
    rooms : tuple of int
        The two labels, smaller first.
    p0, p1 : tuple of float
        End points of the door line (world frame).
    width : float
        Length of the door line plus one cell (the extent of the shared border).
    center : tuple of float
        Midpoint of the door line.
    """

    rooms: tuple[int, int]
    p0: tuple[float, float]
    p1: tuple[float, float]
    width: float
    center: tuple[float, float]


@dataclass(frozen=True, kw_only=True, eq=False)
class RoomSegmentation:
    """Result of :func:`segment_rooms`: a label image in the grid's geometry and its rooms.

    Attributes
    ----------
    labels : ndarray of int32
        ``[row, col]`` like the grid; 0 = no room, else the room's label.
    resolution : float
    origin : Pose2D
    rooms : tuple of SegmentedRoom
        Sorted by label.
    doorways : tuple of Doorway
    adjacency : dict of int to tuple of int
        Labels of the rooms each room shares a doorway with.
    """

    labels: np.ndarray
    resolution: float
    origin: Pose2D
    rooms: tuple[SegmentedRoom, ...]
    doorways: tuple[Doorway, ...]
    adjacency: dict[int, tuple[int, ...]] = field(default_factory=dict)

    @property
    def n_rooms(self) -> int:
        return len(self.rooms)

    def label_at(self, x: float, y: float) -> int:
        """Label of the cell containing the world point (0 outside every room or the map)."""
        grid = OccupancyGrid(np.zeros((1, 1), np.int8), self.resolution, self.origin)
        r, c = grid.world_to_cell(x, y)
        h, w = self.labels.shape
        if 0 <= r < h and 0 <= c < w:
            return int(self.labels[r, c])
        return 0


# ---------------------------------------------------------------------------------------
# the label image
# ---------------------------------------------------------------------------------------
def _islands(blocked: np.ndarray):
    """Labels of the 8-connected obstacle islands that do not touch the array border, their
    sizes (cells) and longest bounding-box sides (cells); index 0 is the background."""
    from scipy import ndimage

    lab, n = ndimage.label(blocked, structure=_EIGHT)
    sizes = np.bincount(lab.ravel(), minlength=n + 1)
    objs = ndimage.find_objects(lab)
    extent = np.zeros(n + 1, np.int64)
    if n:
        extent[1:] = [max(o[0].stop - o[0].start, o[1].stop - o[1].start) for o in objs]
    island = np.ones(n + 1, bool)
    island[0] = False
    island[np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))] = False
    return lab, sizes * island, extent * island


def _free_space(free: np.ndarray, resolution: float, params: SegmentationParams):
    """Free cells plus the small obstacle islands (legs, specks), minus tiny free specks.

    Returns the free-space mask and the obstacle islands (labels, sizes) for
    :func:`_fill_furniture`.
    """
    from scipy import ndimage

    cell = resolution * resolution
    space = free.copy()
    lab, sizes, extent = _islands(~free)
    tiny = (extent > 0) & (extent * resolution <= params.furniture_max_extent)
    space |= tiny[lab]
    if params.min_free_area > 0 and space.any():
        flab, n = ndimage.label(space, structure=_EIGHT)
        fsizes = np.bincount(flab.ravel(), minlength=n + 1)
        keep = fsizes * cell >= params.min_free_area
        keep[0] = False
        space = keep[flab]
    return space, lab, sizes


def _fill_furniture(
    labels: np.ndarray, space: np.ndarray, lab: np.ndarray, sizes: np.ndarray, max_cells: int
) -> np.ndarray:
    """Give each obstacle island of at most ``max_cells`` cells that only one room
    surrounds to that room (the floor under a table belongs to its room)."""
    from scipy import ndimage

    cand = (sizes > 0) & (sizes <= max_cells)
    if not cand.any():
        return labels
    isl = np.where(cand[lab] & ~space, lab, 0)
    ring = ndimage.grey_dilation(isl, footprint=_EIGHT) * (isl == 0)
    ids = np.flatnonzero(cand)
    on_ring = ring > 0
    rl = np.where(on_ring, labels, 0)
    # a ring cell that is free but unlabelled, or labelled differently, disqualifies
    big = np.iinfo(np.int32).max
    lo = np.asarray(ndimage.minimum(np.where(space, rl, big), ring, ids)).reshape(-1)
    hi = np.asarray(ndimage.maximum(np.where(space, rl, 0), ring, ids)).reshape(-1)
    ok = (lo == hi) & (hi > 0)
    target = np.zeros(lab.max() + 1, np.int32)
    target[ids[ok]] = hi[ok]
    fill = target[isl]
    return np.where(fill > 0, fill, labels).astype(np.int32)


@njit(cache=True)
def _seed_stats(seeds, comp, dist, n_seeds):
    """Per seed (index = seed id): its component at this level, cell count, peak clearance."""
    seed_comp = np.zeros(n_seeds + 1, np.int64)
    area = np.zeros(n_seeds + 1, np.int64)
    peak = np.zeros(n_seeds + 1, np.float64)
    for i in range(seeds.size):
        s = seeds[i]
        if s > 0:
            seed_comp[s] = comp[i]
            area[s] += 1
            if dist[i] > peak[s]:
                peak[s] = dist[i]
    return seed_comp, area, peak


def _seeds(dist: np.ndarray, resolution: float, params: SegmentationParams) -> np.ndarray:
    """Seed labels from the clearance tree (see the module docstring).

    Works on the cells above the lowest level only (a 1-D subset of the image).
    """
    from scipy import ndimage

    cell = resolution * resolution
    step = max(params.level_step, resolution / 2)
    hi = params.door_max_width / 2
    lo = params.door_min_width / 2
    levels = np.arange(hi, lo - 1e-9, -step)
    idx = np.flatnonzero(dist.ravel() > lo)
    dval = dist.ravel()[idx]
    seeds = np.zeros(idx.size, np.int64)
    n_seeds = 0
    above = np.zeros(dist.shape, bool)
    for t in levels:
        above.ravel()[idx] = dval > t
        comp_img, n = ndimage.label(above, structure=_EIGHT)
        if n == 0:
            continue
        comp = comp_img.ravel()[idx].astype(np.int64)
        seed_comp, area, peak = _seed_stats(seeds, comp, dval, n_seeds)
        present = area > 0
        need = max(params.min_seed_area, params.min_seed_shape * t * t) / cell
        roomy = present & (area >= need) & (peak - t >= params.min_contrast)
        # the seeds of a component that are not room-like on their own are pooled (the
        # pieces of a corridor meet each other at the level they meet a room); the pool
        # counts as one more room-like seed when its area and peak qualify
        small = present & ~roomy
        pool_area = np.bincount(seed_comp[small], weights=area[small], minlength=n + 1)
        pool_peak = np.zeros(n + 1)
        np.maximum.at(pool_peak, seed_comp[small], peak[small])
        pool_ok = (pool_area >= need) & (pool_peak - t >= params.min_contrast)
        n_roomy = np.bincount(seed_comp[roomy], minlength=n + 1)
        split = (n_roomy + pool_ok) >= 2
        split[0] = False
        keep = roomy & split[seed_comp]
        new = np.where(keep[seeds], seeds, 0)
        pooled = small & split[seed_comp] & pool_ok[seed_comp]
        if pooled.any():
            # one new id per pooled component
            pool_id = np.zeros(n + 1, np.int64)
            pcomps = np.unique(seed_comp[pooled])
            pool_id[pcomps] = n_seeds + n + 1 + np.arange(pcomps.size)
            mask = pooled[seeds]
            new[mask] = pool_id[seed_comp[seeds[mask]]]
        # every other component becomes one seed (its old seeds fuse or grow into it)
        whole = ~split
        whole[0] = False
        grow = whole[comp]
        remap = np.zeros(n + 1, np.int64)
        comp_ids = np.flatnonzero(whole)
        remap[comp_ids] = n_seeds + 1 + np.arange(comp_ids.size)
        new[grow] = remap[comp[grow]]
        # compact the ids
        used = np.zeros(n_seeds + 2 * n + 2, bool)
        used[new] = True
        used[0] = False
        compact = np.cumsum(used)
        seeds = np.where(new > 0, compact[new], 0)
        n_seeds = int(compact[-1])
    out = np.zeros(dist.shape, np.int32)
    out.ravel()[idx] = seeds
    return out


def _fill_cuts(labels: np.ndarray, cut: np.ndarray) -> np.ndarray:
    """Give every door-line cell the label of a labelled 4-neighbour, looking left, down,
    right, up in that order (so a straight door line joins one side as a whole and the
    border between the rooms stays straight)."""
    labels = labels.copy()
    todo = cut & (labels == 0)
    while todo.any():
        before = int(todo.sum())
        for dr, dc in ((0, -1), (-1, 0), (0, 1), (1, 0)):
            nb = np.zeros_like(labels)
            src = labels[
                max(dr, 0) : labels.shape[0] + min(dr, 0), max(dc, 0) : labels.shape[1] + min(dc, 0)
            ]
            nb[
                max(-dr, 0) : labels.shape[0] + min(-dr, 0),
                max(-dc, 0) : labels.shape[1] + min(-dc, 0),
            ] = src
            take = todo & (nb > 0)
            labels[take] = nb[take]
            todo &= ~take
        if int(todo.sum()) == before:
            break
    return labels


def _merge_small(labels: np.ndarray, min_cells: int) -> np.ndarray:
    """Merge labels with fewer than ``min_cells`` cells into the neighbour sharing the
    longest border (repeatedly, smallest first); labels without neighbours stay."""
    n = int(labels.max())
    if n == 0:
        return labels
    labels = labels.copy()
    while True:
        sizes = np.bincount(labels.ravel(), minlength=n + 1)
        small = np.flatnonzero((sizes > 0) & (sizes < min_cells))
        small = small[small > 0]
        if small.size == 0:
            return labels
        a, b, _, _ = _border_pairs(labels)
        if a.size == 0:
            return labels
        merged = False
        parent = np.arange(n + 1)
        pairs = np.concatenate([np.stack([a, b], 1), np.stack([b, a], 1)])
        code = pairs[:, 0].astype(np.int64) * (n + 1) + pairs[:, 1]
        uc, counts = np.unique(code, return_counts=True)
        src, dst = uc // (n + 1), uc % (n + 1)
        done = np.zeros(n + 1, bool)
        for s in small[np.argsort(sizes[small], kind="stable")]:
            sel = src == s
            if not sel.any() or done[s]:
                continue
            cand, cnt = dst[sel], counts[sel]
            target = int(cand[np.argmax(cnt)])
            if done[target]:
                continue
            parent[s] = target
            done[s] = done[target] = True
            merged = True
        if not merged:
            return labels
        labels = parent[labels].astype(np.int32)


def _part_shape(poly):
    """(area, solidity, elongation) of a polygon in cells: elongation = area over the
    square of its widest inscribed disc's diameter (a square 1, a corridor much more)."""
    import shapely

    area = poly.area
    if area <= 0:
        return 0.0, 0.0, 0.0
    hull = poly.convex_hull.area
    circle = shapely.maximum_inscribed_circle(poly, 0.5)
    radius = max(circle.length, 0.5)
    return area, area / hull, area / (2 * radius) ** 2


def _aligned(u: np.ndarray, a: np.ndarray, b: np.ndarray) -> int:
    """1 if direction ``u`` is parallel to one of the two edges ``a``, ``b`` of a corner
    (within about 5 degrees), else 0."""
    for e in (a, b):
        norm = math.hypot(e[0], e[1])
        if norm > 0 and abs(u[0] * e[0] + u[1] * e[1]) / norm >= 0.996:
            return 1
    return 0


def _along(corridor, line, length: float) -> bool:
    """True if the cut runs along the corridor: parallel (within about 25 degrees) to the
    long side of the corridor's part within twice the cut's ``length`` of its midpoint
    (a bay at the end of a corridor is part of it, a room beside it is not)."""
    import shapely

    near = corridor.intersection(line.centroid.buffer(2.0 * length))
    rect = np.asarray(shapely.minimum_rotated_rectangle(near).exterior.coords)
    if len(rect) < 4:
        return False
    e0, e1 = rect[1] - rect[0], rect[2] - rect[1]
    axis = e0 if np.hypot(*e0) >= np.hypot(*e1) else e1
    u = np.asarray(line.coords[1]) - np.asarray(line.coords[0])
    return abs(float(axis @ u)) >= 0.9 * float(np.hypot(*axis) * np.hypot(*u))


def _near(mask: np.ndarray, pts: np.ndarray, reach: int = 1) -> np.ndarray:
    """Per point (x = col, y = row, cell-corner coordinates): any ``mask`` cell within
    ``reach`` cells of it."""
    h, w = mask.shape
    out = np.zeros(len(pts), bool)
    for k, (x, y) in enumerate(np.asarray(pts, float)):
        r, c = int(round(y)), int(round(x))
        r0, r1 = max(r - reach - 1, 0), max(r + reach + 1, 0)
        c0, c1 = max(c - reach - 1, 0), max(c + reach + 1, 0)
        win = mask[r0:r1, c0:c1]
        out[k] = bool(win.any())
    return out


def _simplified(xy: np.ndarray, border: np.ndarray):
    """The outline ``xy`` (cell corners) simplified by 1.5 cells, keeping the points where
    it changes between wall and ``border`` (shared with another segment) as vertices.

    Returns the polygon (None if degenerate) and, per vertex, whether it is such a
    junction."""
    import shapely

    change = np.flatnonzero(border != np.roll(border, 1))
    if change.size == 0:
        poly = shapely.Polygon(xy).simplify(1.5, preserve_topology=True)
        pts = [] if poly.geom_type != "Polygon" else np.asarray(poly.exterior.coords)[:-1]
        keep = np.zeros(len(pts), bool)
    else:
        xy = np.roll(xy, -change[0], axis=0)
        change = np.r_[change - change[0], len(xy)]
        pieces, flags = [], []
        for s, e in zip(change[:-1], change[1:], strict=True):
            run = xy[s : e + 1] if e < len(xy) else np.vstack([xy[s:], xy[:1]])
            if len(run) > 2:
                run = np.asarray(shapely.LineString(run).simplify(1.5).coords)
            pieces.append(run[:-1])
            flags.append(np.r_[True, np.zeros(len(run) - 2, bool)])
        pts = np.vstack(pieces)
        keep = np.concatenate(flags)
        poly = shapely.Polygon(pts)
    if len(pts) < 4 or poly.geom_type != "Polygon" or not poly.is_valid:
        return None, None
    if len(np.asarray(poly.exterior.coords)) - 1 != len(pts):
        return None, None
    return poly, keep


def _split_mouths(labels: np.ndarray, resolution: float, params: SegmentationParams) -> np.ndarray:
    """Split room-like parts off corridor segments across their mouths (step 6 of the
    module docstring); returns the new label image (new rooms get new labels)."""
    import shapely
    from scipy import ndimage
    from shapely.ops import split

    from cleanbot.rooms.doors_geometry import rasterise_cuts

    cell = resolution * resolution
    min_room = params.mouth_min_room_area / cell
    max_len = params.mouth_max_width / resolution
    objs = ndimage.find_objects(labels)
    out = np.pad(labels, 1)  # every bounding box below has a frame inside the array
    next_label = int(labels.max()) + 1
    queue = [i + 1 for i, o in enumerate(objs) if o is not None]
    tries = 0
    while queue and tries < 4 * len(objs) + 8:
        tries += 1
        lab = queue.pop(0)
        rows, cols = np.nonzero(out == lab)
        if rows.size < 2 * min_room:
            continue
        r0, c0 = rows.min() - 1, cols.min() - 1
        sub = np.zeros((rows.max() - r0 + 2, cols.max() - c0 + 2), bool)
        sub[rows - r0, cols - c0] = True
        window = out[r0 : r0 + sub.shape[0], c0 : c0 + sub.shape[1]]
        other = (window != lab) & (window > 0)
        ring = label_outline(sub)
        if len(ring) < 5:
            continue
        # only the cells touching a corner: across a wall one or two cells thin, the segment
        # on its far side is no border of this one
        border = _near(other, ring[:, ::-1], reach=0)
        plain = shapely.Polygon(ring[:, ::-1]).simplify(1.5, preserve_topology=True)
        versions = [_simplified(ring[:, ::-1], border)]
        if plain.geom_type == "Polygon" and plain.is_valid:
            n_plain = len(plain.exterior.coords) - 1
            versions.append((plain, np.zeros(n_plain, bool)))
        good = []
        for poly, junction in versions:
            if poly is None:
                continue
            area, solid, _ = _part_shape(poly)
            if solid >= params.mouth_min_solidity:
                break
            xy = np.asarray(poly.exterior.coords)[:-1]
            n = len(xy)
            prev, nxt = np.roll(xy, 1, 0), np.roll(xy, -1, 0)
            a, b = xy - prev, nxt - xy
            cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
            ccw = poly.exterior.is_ccw
            # concave corners of walls (not of the borders with other segments) and which of
            # their two edges run along walls
            on_wall = _near(~sub & ~other, xy)
            wall_a = on_wall.copy()
            wall_b = on_wall.copy()
            for f in (0.25, 0.5, 0.75):
                wall_a &= ~_near(other, xy - f * a, reach=0)
                wall_b &= ~_near(other, xy + f * b, reach=0)
            reflex = np.flatnonzero(((cross < 0 if ccw else cross > 0) | junction) & on_wall)
            inner = poly.buffer(-0.25)
            for ii, i in enumerate(reflex):
                for j in reflex[ii + 1 :]:
                    if min(abs(i - j), n - abs(i - j)) < 2:
                        continue
                    p, q = xy[i], xy[j]
                    length = float(np.hypot(*(p - q)))
                    if length > max_len or length * resolution < params.door_min_width:
                        continue
                    u = (q - p) / max(length, 1e-9)
                    walls = _aligned(u, a[i] * wall_a[i], b[i] * wall_b[i]) + _aligned(
                        u, a[j] * wall_a[j], b[j] * wall_b[j]
                    )
                    ends = max(_aligned(u, a[i], b[i]), junction[i]) + max(
                        _aligned(u, a[j], b[j]), junction[j]
                    )
                    if ends < params.mouth_aligned_ends or walls < 1:
                        continue
                    line = shapely.LineString([p, q])
                    if not line.difference(inner).length <= 1.0:
                        continue
                    parts = split(poly, line)
                    if len(parts.geoms) != 2:
                        continue
                    shapes = [_part_shape(g) for g in parts.geoms]
                    for k in (0, 1):
                        ra, rs, re = shapes[k]
                        ca, cs, ce = shapes[1 - k]
                        if ra < min_room or rs < params.mouth_min_solidity:
                            continue
                        if re > params.mouth_max_room_elongation:
                            continue
                        if ce < params.mouth_min_corridor_elongation:
                            continue
                        if ra < params.mouth_min_depth * length * length:
                            continue
                        if not _along(parts.geoms[1 - k], line, length):
                            continue
                        score = (ra * rs + ca * cs) / area
                        good.append((score, len(good), p, q))
        # the best cut that splits the segment's cells into two large pieces
        for _, _, p, q in sorted(good, key=lambda g: (-g[0], g[1])):
            # outline corners -> cell-centre coordinates of rasterise_cuts
            line = np.array([[p[1] - 0.5, p[0] - 0.5, q[1] - 0.5, q[0] - 0.5, 1.0]])
            cut = rasterise_cuts(sub.shape, line)
            pieces, k = ndimage.label(sub & ~cut, structure=_EIGHT)
            sizes = np.bincount(pieces.ravel())
            sizes[0] = 0
            order = np.argsort(sizes)[::-1]
            if k >= 2 and sizes[order[1]] >= min_room:
                break
        else:
            continue
        part = np.zeros(sub.shape, np.int32)
        part[pieces == order[0]] = lab
        part[pieces == order[1]] = next_label
        part = _fill_cuts(part, sub & (part == 0))
        window[sub & (part > 0)] = part[sub & (part > 0)]
        queue += [lab, next_label]
        next_label += 1
    return out[1:-1, 1:-1]


def _relabel(labels: np.ndarray) -> np.ndarray:
    uniq, inv = np.unique(labels, return_inverse=True)
    inv = inv.reshape(labels.shape)
    if uniq[0] != 0:
        inv = inv + 1
    return inv.astype(np.int32)


def segment_free_space(
    free: np.ndarray, resolution: float, params: SegmentationParams | None = None
) -> np.ndarray:
    """Label image (int32, 0 = no room, rooms 1..n) of a boolean free-space mask.

    Parameters
    ----------
    free : ndarray of bool
        True where the floor is free (any array orientation: geometry is not used).
    resolution : float
        Metres per cell.
    params : SegmentationParams, optional
    """
    from scipy import ndimage
    from skimage.segmentation import watershed

    params = params or SegmentationParams()
    free = np.asarray(free, bool)
    if free.ndim != 2 or free.size == 0:
        raise MapError(f"free-space mask must be a non-empty 2-D array, got shape {free.shape}")
    if not (math.isfinite(resolution) and resolution > 0):
        raise MapError(f"resolution must be positive, got {resolution}")
    out = np.zeros(free.shape, np.int32)
    rows = np.flatnonzero(free.any(axis=1))
    cols = np.flatnonzero(free.any(axis=0))
    if rows.size == 0:
        return out
    # work on the bounding box of the free space with a one-cell obstacle frame
    r0, r1 = max(rows[0] - 1, 0), min(rows[-1] + 2, free.shape[0])
    c0, c1 = max(cols[0] - 1, 0), min(cols[-1] + 2, free.shape[1])
    sub = np.pad(free[r0:r1, c0:c1], 1, constant_values=False)
    space, islands, island_sizes = _free_space(sub, resolution, params)
    if not space.any():
        return out
    cut_space = space
    if params.jamb_max_width > 0:
        from cleanbot.rooms.doors_geometry import door_lines, rasterise_cuts

        lines = door_lines(
            space, resolution, min_width=params.door_min_width, max_width=params.jamb_max_width
        )
        cut_space = space & ~rasterise_cuts(space.shape, lines)
    dist = ndimage.distance_transform_edt(cut_space) * resolution
    seeds = _seeds(dist, resolution, params)
    labels = watershed(-dist, markers=seeds, mask=cut_space, connectivity=1)
    if cut_space is not space:
        labels = _fill_cuts(labels, space & ~cut_space)
    # free pockets no seed reached
    rest = space & (labels == 0)
    if rest.any():
        lab, n = ndimage.label(rest, structure=_FOUR)
        labels = np.where(rest, lab + labels.max() * (lab > 0), labels).astype(np.int32)
    min_cells = max(1, int(math.ceil(params.min_room_area / resolution**2)))
    labels = _merge_small(_relabel(labels), min_cells)
    if params.mouth_max_width > 0:
        labels = _split_mouths(labels, resolution, params)
    # pockets still too small and without neighbours are no rooms
    sizes = np.bincount(labels.ravel())
    tiny = sizes < min_cells
    tiny[0] = False
    labels[tiny[labels]] = 0
    labels = _relabel(labels)
    max_cells = int(params.furniture_max_area / resolution**2)
    labels = _fill_furniture(labels, space, islands, island_sizes, max_cells)
    out[r0:r1, c0:c1] = labels[1:-1, 1:-1]
    return out


# ---------------------------------------------------------------------------------------
# rooms, doorways, adjacency
# ---------------------------------------------------------------------------------------
def _border_pairs(labels: np.ndarray):
    """Every 4-neighbour pair of cells with two different non-zero labels.

    Returns ``(a, b, rows, cols)``: the labels (a < b) and the midpoint of each pair in
    continuous cell coordinates (cell centres at +0.5).
    """
    outs = []
    h = labels[:, :-1], labels[:, 1:]
    m = (h[0] != h[1]) & (h[0] > 0) & (h[1] > 0)
    r, c = np.nonzero(m)
    outs.append((h[0][m], h[1][m], r + 0.5, c + 1.0))
    v = labels[:-1, :], labels[1:, :]
    m = (v[0] != v[1]) & (v[0] > 0) & (v[1] > 0)
    r, c = np.nonzero(m)
    outs.append((v[0][m], v[1][m], r + 1.0, c + 0.5))
    a = np.concatenate([o[0] for o in outs])
    b = np.concatenate([o[1] for o in outs])
    rr = np.concatenate([o[2] for o in outs])
    cc = np.concatenate([o[3] for o in outs])
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    return lo, hi, rr, cc


def _to_world(grid_like: OccupancyGrid, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """World points of continuous (row, col) cell coordinates."""
    res = grid_like.resolution
    mx, my = np.asarray(cols, float) * res, np.asarray(rows, float) * res
    o = grid_like.origin
    c, s = math.cos(o.theta), math.sin(o.theta)
    return np.stack([o.x + c * mx - s * my, o.y + s * mx + c * my], axis=-1)


def label_outline(mask: np.ndarray) -> np.ndarray:
    """Outline of the largest 8-connected part of ``mask`` along the cell edges.

    Returns an ``(N, 2)`` array of continuous ``(row, col)`` corner coordinates (cell
    ``(r, c)`` spans ``[r, r+1) x [c, c+1)``), counter-clockwise in (col, row), not closed.

    >>> m = np.zeros((3, 4), bool); m[1, 1:3] = True
    >>> label_outline(m).tolist()
    [[1.0, 1.0], [1.0, 3.0], [2.0, 3.0], [2.0, 1.0]]
    """
    import shapely
    from scipy import ndimage
    from skimage.measure import find_contours

    mask = np.asarray(mask, bool)
    if not mask.any():
        return np.zeros((0, 2))
    lab, n = ndimage.label(mask, structure=_EIGHT)
    if n > 1:
        sizes = np.bincount(lab.ravel())
        sizes[0] = 0
        mask = lab == int(np.argmax(sizes))
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    r0, c0 = rows[0], cols[0]
    sub = mask[r0 : rows[-1] + 1, c0 : cols[-1] + 1]
    # upsample x2 so that the 0.5 iso-line runs along the cell edges' midpoints, then
    # snap it to the cell corners
    up = np.pad(np.kron(sub, np.ones((2, 2), bool)), 1).astype(float)
    contours = find_contours(up, 0.5)
    best = max(contours, key=lambda c: shapely.Polygon(c).area if len(c) >= 3 else 0.0)
    pts = (best - 1.0 + 0.5) / 2.0  # back to cell-edge coordinates
    pts = np.round(pts * 2) / 2
    poly = shapely.Polygon(pts[:, ::-1]).buffer(0)
    if poly.geom_type != "Polygon":
        poly = max(poly.geoms, key=lambda g: g.area)
    poly = shapely.Polygon(poly.exterior).simplify(0.5, preserve_topology=True)
    poly = shapely.geometry.polygon.orient(poly, 1.0)
    xy = np.asarray(poly.exterior.coords)[:-1]
    xy = np.round(xy * 2) / 2
    # start at the lowest row, then lowest column, for a deterministic order
    start = int(np.lexsort((xy[:, 0], xy[:, 1]))[0])
    xy = np.roll(xy, -start, axis=0)
    out = np.stack([xy[:, 1] + r0, xy[:, 0] + c0], axis=1)
    return out


def rooms_from_labels(labels: np.ndarray, grid_like: OccupancyGrid) -> tuple[SegmentedRoom, ...]:
    """Area, centroid and outline of every label of ``labels`` (geometry of ``grid_like``)."""
    from scipy import ndimage

    labels = np.asarray(labels)
    n = int(labels.max()) if labels.size else 0
    if n == 0:
        return ()
    ids = np.arange(1, n + 1)
    counts = np.bincount(labels.ravel(), minlength=n + 1)
    cen = ndimage.center_of_mass(np.ones(labels.shape), labels, ids)
    objs = ndimage.find_objects(labels)
    out = []
    res2 = grid_like.resolution**2
    for i in ids:
        if counts[i] == 0:
            continue
        sl = objs[i - 1]
        rr, cc = cen[i - 1]
        centroid = _to_world(grid_like, np.array([rr + 0.5]), np.array([cc + 0.5]))[0]
        outline = label_outline(labels[sl] == i)
        outline = outline + np.array([sl[0].start, sl[1].start])
        world = _to_world(grid_like, outline[:, 0], outline[:, 1])
        out.append(
            SegmentedRoom(
                label=int(i),
                area_m2=float(counts[i] * res2),
                centroid=(float(centroid[0]), float(centroid[1])),
                polygon=tuple((round(float(x), 6), round(float(y), 6)) for x, y in world),
            )
        )
    return tuple(out)


def doorways_from_labels(labels: np.ndarray, grid_like: OccupancyGrid) -> tuple[Doorway, ...]:
    """One :class:`Doorway` per connected piece of the border between two labels."""
    from scipy import ndimage

    labels = np.asarray(labels)
    a, b, rr, cc = _border_pairs(labels)
    if a.size == 0:
        return ()
    n = int(labels.max()) + 1
    code = a.astype(np.int64) * n + b
    order = np.argsort(code, kind="stable")
    code, rr, cc = code[order], rr[order], cc[order]
    starts = np.flatnonzero(np.r_[True, code[1:] != code[:-1]])
    ends = np.r_[starts[1:], code.size]
    res = grid_like.resolution
    out = []
    for s, e in zip(starts, ends, strict=True):
        la, lb = int(code[s] // n), int(code[s] % n)
        pr, pc = rr[s:e], cc[s:e]
        # pieces: border midpoints on a half-cell lattice, joined when at most one cell
        # apart (the border of one doorway is a chain of such midpoints)
        ir, ic = np.rint(pr * 2).astype(np.int64), np.rint(pc * 2).astype(np.int64)
        r0, c0 = ir.min() - 1, ic.min() - 1
        canvas = np.zeros((ir.max() - r0 + 2, ic.max() - c0 + 2), bool)
        canvas[ir - r0, ic - c0] = True
        canvas = ndimage.binary_dilation(canvas, structure=_EIGHT)
        lab, k = ndimage.label(canvas, structure=_EIGHT)
        piece = lab[ir - r0, ic - c0]
        for j in range(1, k + 1):
            sel = piece == j
            pts = np.stack([pr[sel], pc[sel]], 1)
            mean = pts.mean(0)
            if len(pts) > 1:
                _, _, vt = np.linalg.svd(pts - mean, full_matrices=False)
                axis = vt[0]
            else:
                axis = np.array([1.0, 0.0])
            proj = (pts - mean) @ axis
            e0 = mean + axis * proj.min()
            e1 = mean + axis * proj.max()
            w0, w1 = _to_world(grid_like, np.array([e0[0], e1[0]]), np.array([e0[1], e1[1]]))
            width = float(np.hypot(*(w1 - w0)) + res)
            if (w1[0], w1[1]) < (w0[0], w0[1]):
                w0, w1 = w1, w0
            out.append(
                Doorway(
                    rooms=(la, lb),
                    p0=(float(w0[0]), float(w0[1])),
                    p1=(float(w1[0]), float(w1[1])),
                    width=width,
                    center=(float((w0[0] + w1[0]) / 2), float((w0[1] + w1[1]) / 2)),
                )
            )
    return tuple(out)


def _adjacency(n: int, doorways: tuple[Doorway, ...]) -> dict[int, tuple[int, ...]]:
    nb: dict[int, set[int]] = {i: set() for i in range(1, n + 1)}
    for d in doorways:
        a, b = d.rooms
        nb.setdefault(a, set()).add(b)
        nb.setdefault(b, set()).add(a)
    return {k: tuple(sorted(v)) for k, v in sorted(nb.items())}


def segment_rooms(
    grid: OccupancyGrid, params: SegmentationParams | None = None
) -> RoomSegmentation:
    """Split the free space of an occupancy map into rooms.

    Parameters
    ----------
    grid : OccupancyGrid
        A map with free, occupied and unknown cells (a SLAM map or a floor plan).
    params : SegmentationParams, optional

    Returns
    -------
    RoomSegmentation
        Label image in the grid's geometry, rooms, doorways and the adjacency graph.

    Examples
    --------
    Two 3 m x 3 m rooms joined by a 0.8 m door:

    >>> data = np.full((70, 130), 100, np.int8)
    >>> data[5:65, 5:65] = 0; data[5:65, 66:126] = 0; data[31:47, 65] = 0
    >>> seg = segment_rooms(OccupancyGrid(data, 0.05))
    >>> seg.n_rooms, len(seg.doorways), round(seg.doorways[0].width, 2)
    (2, 1, 0.8)
    """
    if not isinstance(grid, OccupancyGrid):
        raise MapError(f"can only segment an OccupancyGrid, got {type(grid).__name__}")
    params = params or SegmentationParams()
    free = grid.free_mask(params.free_threshold)
    labels = segment_free_space(free, grid.resolution, params)
    rooms = rooms_from_labels(labels, grid)
    doorways = doorways_from_labels(labels, grid)
    return RoomSegmentation(
        labels=labels,
        resolution=grid.resolution,
        origin=grid.origin,
        rooms=rooms,
        doorways=doorways,
        adjacency=_adjacency(len(rooms), doorways),
    )
