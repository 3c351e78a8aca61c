"""Log-odds occupancy mapping with ray insertion (Moravec & Elfes; Thrun et al. 2005, ch. 9).

A :class:`LogOddsMap` holds one log-odds value per cell and grows as scans reach beyond
its border. Each beam clears the cells it crosses (exact grid traversal, Amanatides & Woo
1987) and marks the cell of its end point as occupied; a reading without a hit (``inf``, or
beyond the usable range) clears up to ``clear_range`` but marks nothing. Within one scan a
cell is updated at most once, and a hit wins over a pass-through, so dense near-field
beams do not over-count free space. Beside the log-odds, each cell counts the scans that
had a hit in it (:attr:`LogOddsMap.hits`): a free cell with hits is one an obstacle's
surface reaches into, seen through more often than hit (a table leg a cell wide placed a
fraction of a cell off the grid).

:func:`build_map` rebuilds a map from (optimised) poses and scans in one pass.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import Pose2D
from cleanbot.core.types import LaserScan
from cleanbot.maps.grid import OccupancyGrid, copy_overlap

__all__ = ["OccupancyParams", "LogOddsMap", "build_map", "beam_endpoints"]


@dataclass(frozen=True, kw_only=True)
class OccupancyParams:
    """Parameters of log-odds mapping.

    Attributes
    ----------
    resolution
        Cell size (m).
    hit_log_odds, miss_log_odds
        Log-odds added for a hit (> 0) and for a pass-through (< 0).
    min_log_odds, max_log_odds
        Clamping bounds (keeps the map able to change).
    max_range
        Readings beyond this are treated as no hit (m).
    clear_range
        How far a no-hit reading clears free space (m); at most ``max_range``.
    occupied_prob, free_prob
        Thresholds of :meth:`LogOddsMap.to_occupancy_grid` in ``"trinary"`` mode.
    grow_margin
        Extra border (m) added whenever the map grows.
    hit_depth
        A hit marks the cell this far beyond the measured range (m): the range ends on
        the surface, the material lies behind it. About three times the range noise keeps a
        noisy surface on a cell border from marking the free cell in front of it.
    """

    resolution: float = 0.05
    hit_log_odds: float = 0.85
    miss_log_odds: float = -0.4
    min_log_odds: float = -2.0
    max_log_odds: float = 3.5
    max_range: float = 20.0
    clear_range: float = 6.0
    occupied_prob: float = 0.65
    free_prob: float = 0.25
    grow_margin: float = 5.0
    hit_depth: float = 0.0

    def __post_init__(self) -> None:
        if not (self.resolution > 0 and math.isfinite(self.resolution)):
            raise ConfigError(f"resolution must be positive, got {self.resolution}")
        if not self.hit_log_odds > 0:
            raise ConfigError(f"hit_log_odds must be positive, got {self.hit_log_odds}")
        if not self.miss_log_odds < 0:
            raise ConfigError(f"miss_log_odds must be negative, got {self.miss_log_odds}")
        if not self.min_log_odds < 0 < self.max_log_odds:
            raise ConfigError("need min_log_odds < 0 < max_log_odds")
        if not (self.max_range > 0 and self.clear_range >= 0):
            raise ConfigError("max_range must be positive and clear_range non-negative")
        if not 0.0 <= self.free_prob < 0.5 < self.occupied_prob <= 1.0:
            raise ConfigError("need 0 <= free_prob < 0.5 < occupied_prob <= 1")
        if not 0.0 <= self.hit_depth < 1.0:
            raise ConfigError(f"hit_depth must lie in [0, 1) m, got {self.hit_depth}")
        if self.grow_margin < 0:
            raise ConfigError(f"grow_margin must be non-negative, got {self.grow_margin}")


def beam_endpoints(
    pose: np.ndarray, scan: LaserScan, max_range: float, clear_range: float,
    hit_depth: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World end points of the usable beams of ``scan`` taken at ``pose`` (x, y, θ).

    Returns ``(xs, ys, hit)``: hits end at their reading plus ``hit_depth``; no-hit beams
    (``inf`` or beyond ``max_range``) end at ``min(clear_range, max_range)``; ``nan``
    readings are dropped.
    """
    r = np.asarray(scan.ranges, float)
    a = scan.angles
    keep = ~np.isnan(r) & (np.isinf(r) | (r >= scan.range_min))
    r, a = r[keep], a[keep]
    hit = np.isfinite(r) & (r <= max_range) & (r < scan.range_max)
    rr = np.where(hit, r + hit_depth, min(clear_range, max_range))
    c, s = math.cos(pose[2]), math.sin(pose[2])
    lx, ly = rr * np.cos(a), rr * np.sin(a)
    return pose[0] + c * lx - s * ly, pose[1] + s * lx + c * ly, hit


@njit(cache=True, nogil=True)
def _update(lo, seen, r, c, delta, lmin, lmax):
    v = lo[r, c] + delta
    if v < lmin:
        v = lmin
    elif v > lmax:
        v = lmax
    lo[r, c] = v
    seen[r, c] = True


@njit(cache=True, nogil=True)
def _insert_scan(lo, seen, hits, stamp, scan_id, sx, sy, ex, ey, hit, l_hit, l_miss, lmin,
                 lmax):
    """Insert one scan; coordinates are in (fractional) cells of the map."""
    h, w = lo.shape
    n = ex.shape[0]
    # Hits first: each hit cell is updated once and protected from this scan's clearing.
    for i in range(n):
        if hit[i]:
            c = int(math.floor(ex[i]))
            r = int(math.floor(ey[i]))
            if 0 <= r < h and 0 <= c < w and stamp[r, c] != scan_id:
                stamp[r, c] = scan_id
                _update(lo, seen, r, c, l_hit, lmin, lmax)
                hits[r, c] += 1
    c0 = int(math.floor(sx))
    r0 = int(math.floor(sy))
    for i in range(n):
        dx = ex[i] - sx
        dy = ey[i] - sy
        c = c0
        r = r0
        ce = int(math.floor(ex[i]))
        re = int(math.floor(ey[i]))
        stepx = 1 if dx > 0 else -1
        stepy = 1 if dy > 0 else -1
        if dx != 0.0:
            tdx = abs(1.0 / dx)
            nx = (c + 1 - sx) if dx > 0 else (sx - c)
            tmx = nx * tdx
        else:
            tdx = 1e30
            tmx = 1e30
        if dy != 0.0:
            tdy = abs(1.0 / dy)
            ny = (r + 1 - sy) if dy > 0 else (sy - r)
            tmy = ny * tdy
        else:
            tdy = 1e30
            tmy = 1e30
        nsteps = abs(ce - c0) + abs(re - r0)
        for _ in range(nsteps + 1):
            if c == ce and r == re:
                if not hit[i] and 0 <= r < h and 0 <= c < w and stamp[r, c] != scan_id:
                    stamp[r, c] = scan_id
                    _update(lo, seen, r, c, l_miss, lmin, lmax)
                break
            if 0 <= r < h and 0 <= c < w and stamp[r, c] != scan_id:
                stamp[r, c] = scan_id
                _update(lo, seen, r, c, l_miss, lmin, lmax)
            if tmx < tmy:
                tmx += tdx
                c += stepx
            else:
                tmy += tdy
                r += stepy


@njit(cache=True)
def _to_percent(lo, seen, mode_trinary, p_occ, p_free):
    h, w = lo.shape
    out = np.empty((h, w), np.int8)
    for r in range(h):
        for c in range(w):
            if not seen[r, c]:
                out[r, c] = -1
                continue
            p = 1.0 / (1.0 + math.exp(-lo[r, c]))
            if mode_trinary:
                if p >= p_occ:
                    out[r, c] = 100
                elif p <= p_free:
                    out[r, c] = 0
                else:
                    out[r, c] = -1
            else:
                out[r, c] = np.int8(int(round(100.0 * p)))
    return out


class LogOddsMap:
    """A growable log-odds occupancy map, axis-aligned, origin at the lower-left corner.

    Parameters
    ----------
    params
        Mapping parameters.
    bounds
        Optional initial world extent ``(xmin, xmax, ymin, ymax)``; the map grows on demand.
    """

    def __init__(
        self,
        params: OccupancyParams | None = None,
        bounds: tuple[float, float, float, float] | None = None,
    ) -> None:
        self.params = params or OccupancyParams()
        res = self.params.resolution
        if bounds is None:
            bounds = (-1.0, 1.0, -1.0, 1.0)
        xmin, xmax, ymin, ymax = bounds
        self.origin_x = math.floor(xmin / res) * res
        self.origin_y = math.floor(ymin / res) * res
        w = max(1, int(math.ceil((xmax - self.origin_x) / res)))
        h = max(1, int(math.ceil((ymax - self.origin_y) / res)))
        self.log_odds = np.zeros((h, w), np.float32)
        self.seen = np.zeros((h, w), np.bool_)
        self.hits = np.zeros((h, w), np.int32)  # scans with a hit in the cell
        self._stamp = np.zeros((h, w), np.int32)
        self._scan_id = 0

    @property
    def resolution(self) -> float:
        return self.params.resolution

    @property
    def shape(self) -> tuple[int, int]:
        return self.log_odds.shape

    def bounds(self) -> tuple[float, float, float, float]:
        h, w = self.log_odds.shape
        res = self.resolution
        return (self.origin_x, self.origin_x + w * res, self.origin_y, self.origin_y + h * res)

    def ensure(self, xmin: float, xmax: float, ymin: float, ymax: float) -> None:
        """Grow the map (with a margin) so that it covers the given world box."""
        bx0, bx1, by0, by1 = self.bounds()
        if xmin >= bx0 and xmax < bx1 and ymin >= by0 and ymax < by1:
            return
        res, m = self.resolution, self.params.grow_margin
        nx0 = bx0 if xmin >= bx0 else bx0 - math.ceil((bx0 - xmin + m) / res) * res
        ny0 = by0 if ymin >= by0 else by0 - math.ceil((by0 - ymin + m) / res) * res
        nx1 = bx1 if xmax < bx1 else xmax + m
        ny1 = by1 if ymax < by1 else ymax + m
        dc = int(round((bx0 - nx0) / res))
        dr = int(round((by0 - ny0) / res))
        h, w = self.log_odds.shape
        nw = max(dc + w, int(math.ceil((nx1 - nx0) / res)))
        nh = max(dr + h, int(math.ceil((ny1 - ny0) / res)))
        for name, dtype in (("log_odds", np.float32), ("seen", np.bool_), ("hits", np.int32),
                            ("_stamp", np.int32)):
            new = np.zeros((nh, nw), dtype)
            new[dr : dr + h, dc : dc + w] = getattr(self, name)
            setattr(self, name, new)
        self.origin_x, self.origin_y = nx0, ny0

    def insert_scan(self, pose, scan: LaserScan) -> None:
        """Insert ``scan`` taken at ``pose`` (``Pose2D`` or array x, y, θ of the sensor)."""
        p = pose.as_array() if isinstance(pose, Pose2D) else np.asarray(pose, float)
        pr = self.params
        xs, ys, hit = beam_endpoints(p, scan, pr.max_range, pr.clear_range, pr.hit_depth)
        self.insert_endpoints(p, xs, ys, hit)

    def insert_endpoints(self, pose, xs: np.ndarray, ys: np.ndarray, hit: np.ndarray) -> None:
        """Insert beams from ``pose[:2]`` to world end points ``(xs, ys)`` (``hit`` marks)."""
        p = np.asarray(pose, float)
        if len(xs):
            self.ensure(
                min(float(xs.min()), p[0]), max(float(xs.max()), p[0]),
                min(float(ys.min()), p[1]), max(float(ys.max()), p[1]),
            )
        else:
            self.ensure(p[0], p[0], p[1], p[1])
        self._scan_id += 1
        res = self.resolution
        pr = self.params
        _insert_scan(
            self.log_odds, self.seen, self.hits, self._stamp, np.int32(self._scan_id),
            (p[0] - self.origin_x) / res, (p[1] - self.origin_y) / res,
            (np.asarray(xs, float) - self.origin_x) / res,
            (np.asarray(ys, float) - self.origin_y) / res,
            np.asarray(hit, np.bool_),
            np.float32(pr.hit_log_odds), np.float32(pr.miss_log_odds),
            np.float32(pr.min_log_odds), np.float32(pr.max_log_odds),
        )

    def probability(self) -> np.ndarray:
        """Occupancy probability per cell (0.5 where unseen)."""
        return 1.0 / (1.0 + np.exp(-self.log_odds.astype(float)))

    def to_occupancy_grid(self, mode: str = "trinary") -> OccupancyGrid:
        """The map as an :class:`OccupancyGrid` (``[row, col]``, row 0 at the origin).

        ``mode="trinary"`` gives 0 / 100 / -1 by the probability thresholds;
        ``mode="scale"`` gives the rounded probability in percent (-1 where unseen).
        """
        if mode not in ("trinary", "scale"):
            raise ConfigError(f"mode must be 'trinary' or 'scale', got {mode!r}")
        data = _to_percent(
            self.log_odds, self.seen, mode == "trinary",
            self.params.occupied_prob, self.params.free_prob,
        )
        return OccupancyGrid(data, self.resolution, Pose2D(self.origin_x, self.origin_y, 0.0))

    def hits_on(self, grid: OccupancyGrid) -> np.ndarray:
        """:attr:`hits` on the cells of ``grid`` (same resolution, origins on the same
        lattice: a crop or a canvas of this map); 0 where this map has no cell."""
        res = self.resolution
        if abs(grid.resolution - res) > 1e-9:
            raise ConfigError(f"grid resolution {grid.resolution} differs from the map's {res}")
        out = np.zeros(grid.shape, np.int32)
        if not copy_overlap(self.hits, (self.origin_x, self.origin_y), out,
                            (grid.origin.x, grid.origin.y), res):
            raise ConfigError("the grid's cells do not line up with the map's")
        return out


def build_map(
    poses: np.ndarray,
    scans: Sequence[LaserScan],
    params: OccupancyParams | None = None,
    *,
    sensor_offset: Pose2D | None = None,
    bounds: tuple[float, float, float, float] | None = None,
) -> LogOddsMap:
    """Build a map from scratch from robot poses (N, 3) and their scans (one pass).

    The map is sized once from all beam end points (or ``bounds``), so nothing is
    reallocated while inserting. ``sensor_offset`` is the sensor pose in the robot frame.
    """
    params = params or OccupancyParams()
    poses = np.asarray(poses, float).reshape(-1, 3)
    if len(poses) != len(scans):
        raise ConfigError(f"{len(poses)} poses for {len(scans)} scans")
    if sensor_offset is not None:
        from cleanbot.core.geometry import compose_arrays

        poses = compose_arrays(poses, sensor_offset.as_array())
    ends = [beam_endpoints(p, s, params.max_range, params.clear_range, params.hit_depth)
            for p, s in zip(poses, scans, strict=True)]
    if bounds is None:
        if len(poses):
            xs = np.concatenate([e[0] for e in ends] + [poses[:, 0]])
            ys = np.concatenate([e[1] for e in ends] + [poses[:, 1]])
            bounds = (float(xs.min()), float(xs.max()) + params.resolution,
                      float(ys.min()), float(ys.max()) + params.resolution)
        else:
            bounds = (-1.0, 1.0, -1.0, 1.0)
    m = LogOddsMap(params, bounds)
    for p, (xs, ys, hit) in zip(poses, ends, strict=True):
        m.insert_endpoints(p, xs, ys, hit)
    return m
