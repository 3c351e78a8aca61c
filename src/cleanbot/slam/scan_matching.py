"""Scan matching: correlative branch-and-bound search, then Gauss–Newton refinement.

The map side is a :class:`LikelihoodGrid`: every reference point spreads a Gaussian
``exp(-d²/2σ²)`` over the cells around it and each cell keeps the maximum, a smooth
likelihood field (Olson 2009, "Real-time correlative scan matching"). Where neighbouring
beams of a scan hit one surface (:func:`scan_surface`), the field is spread from the
segment between their end points instead: with ``σ`` below the spacing of the beams the
field of bare points is a row of bumps along every wall, and a scan matched against it
snaps its beams onto the old beams (from the same place, onto the angles of an earlier
scan) instead of its surfaces onto the surfaces. For the search its
max-pooled pyramid is precomputed: level ``h`` holds at ``(r, c)`` the maximum of level 0
over the ``2^h × 2^h`` block starting there, so the score of a scan evaluated on level
``h`` bounds from above the score of every translation in that block. A depth-first
branch-and-bound over (x, y, θ) (Hess et al. 2016, "Real-time loop closure in 2D LIDAR
SLAM", §V) then finds the best-scoring pose on the pixel-and-angle lattice of the window
exactly. The winner is refined by Gauss–Newton on the bicubic (Catmull–Rom) interpolation
of the field, which also yields the Hessian used as the match's information.

Scores are mean likelihoods of the scan points, in ``[0, 1]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import get_num_threads, njit, prange

from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import wrap_angle
from cleanbot.core.jit import parallel_kernel
from cleanbot.core.linalg import solve_sym3
from cleanbot.core.types import LaserScan

__all__ = [
    "LikelihoodGrid",
    "ScanMatcherParams",
    "MatchResult",
    "ScanMatcher",
    "MotionFilter",
    "MotionFilterParams",
    "scan_to_points",
    "scan_surface",
    "crop_surface",
    "angular_step_for",
    "point_normals",
    "facing_normals",
    "fisher_information",
]


# --------------------------------------------------------------------------------------
# kernels
# --------------------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def _splat(grid, ox, oy, res, px, py, sigma, radius):
    h, w = grid.shape
    inv2s2 = 1.0 / (2.0 * sigma * sigma)
    k = 2 * radius + 1
    gx = np.empty(k)
    gy = np.empty(k)
    for i in range(px.shape[0]):
        u = (px[i] - ox) / res
        v = (py[i] - oy) / res
        c0 = int(math.floor(u)) - radius
        r0 = int(math.floor(v)) - radius
        # the Gaussian is separable: k + k exponentials instead of k * k
        for j in range(k):
            dx = (c0 + j + 0.5 - u) * res
            dy = (r0 + j + 0.5 - v) * res
            gx[j] = math.exp(-dx * dx * inv2s2)
            gy[j] = math.exp(-dy * dy * inv2s2)
        for jr in range(k):
            r = r0 + jr
            if r < 0 or r >= h:
                continue
            for jc in range(k):
                c = c0 + jc
                if c < 0 or c >= w:
                    continue
                val = gy[jr] * gx[jc]
                if val > grid[r, c]:
                    grid[r, c] = val


_SEGMENT_TABLE = 4096  # entries of the Gaussian lookup of the segment splat


@parallel_kernel
def _splat_segments(grid, ox, oy, res, px, py, link, sigma, radius, parts):
    """As :func:`_splat`, from the segment ``p_i p_{i+1}`` wherever ``link[i]``.

    A cell keeps ``exp(-d²/2σ²)`` of its centre's distance ``d`` to the nearest segment
    (or lone point), for the cells within ``radius`` cells of it (the Gaussian read from a
    table at ``d²``). The segments are split into one share per thread, each spread into
    its own grid; the cell-wise maximum of those is the same grid in any order.
    """
    h, w = grid.shape
    n = px.shape[0]
    cut2 = (radius * res) ** 2
    inv2s2 = 1.0 / (2.0 * sigma * sigma)
    table = np.empty(_SEGMENT_TABLE + 1)
    for k in range(_SEGMENT_TABLE + 1):
        table[k] = math.exp(-cut2 * k / _SEGMENT_TABLE * inv2s2)
    parts = max(1, min(parts, n // 64))
    extra = np.zeros((parts - 1, h, w), grid.dtype)
    for j in prange(parts):
        target = grid if j == 0 else extra[j - 1]
        _splat_segment_range(target, ox, oy, res, px, py, link, radius, table,
                             (n * j) // parts, (n * (j + 1)) // parts)
    for j in range(parts - 1):
        for r in range(h):
            for c in range(w):
                if extra[j, r, c] > grid[r, c]:
                    grid[r, c] = extra[j, r, c]


@njit(cache=True, nogil=True)
def _splat_segment_range(grid, ox, oy, res, px, py, link, radius, table, lo, hi):
    """The segments ``lo .. hi - 1`` of :func:`_splat_segments`."""
    h, w = grid.shape
    n = px.shape[0]
    cut2 = (radius * res) ** 2
    scale = _SEGMENT_TABLE / cut2
    for i in range(lo, hi):
        ax = px[i]
        ay = py[i]
        if link[i] and i + 1 < n:
            bx = px[i + 1]
            by = py[i + 1]
        else:
            bx = ax
            by = ay
        ex = bx - ax
        ey = by - ay
        l2 = ex * ex + ey * ey
        c0 = max(int(math.floor((min(ax, bx) - ox) / res)) - radius, 0)
        c1 = min(int(math.floor((max(ax, bx) - ox) / res)) + radius, w - 1)
        r0 = max(int(math.floor((min(ay, by) - oy) / res)) - radius, 0)
        r1 = min(int(math.floor((max(ay, by) - oy) / res)) + radius, h - 1)
        for r in range(r0, r1 + 1):
            cy = oy + (r + 0.5) * res
            for c in range(c0, c1 + 1):
                cx = ox + (c + 0.5) * res
                t = 0.0
                if l2 > 0.0:
                    t = ((cx - ax) * ex + (cy - ay) * ey) / l2
                    if t < 0.0:
                        t = 0.0
                    elif t > 1.0:
                        t = 1.0
                dx = cx - (ax + t * ex)
                dy = cy - (ay + t * ey)
                d2 = dx * dx + dy * dy
                if d2 >= cut2:
                    continue
                val = table[int(d2 * scale + 0.5)]
                if val > grid[r, c]:
                    grid[r, c] = val


@njit(cache=True, nogil=True)
def _pyramid(base, n_levels):
    h, w = base.shape
    out = np.zeros((n_levels, h, w), np.float32)
    for r in range(h):  # (a loop: a broadcast assignment costs seconds of compiling)
        for c in range(w):
            out[0, r, c] = base[r, c]
    for lv in range(1, n_levels):
        s = 1 << (lv - 1)
        prev = out[lv - 1]
        cur = out[lv]
        for r in range(h):
            r2 = r + s
            for c in range(w):
                m = prev[r, c]
                c2 = c + s
                if c2 < w:
                    if prev[r, c2] > m:
                        m = prev[r, c2]
                    if r2 < h and prev[r2, c2] > m:
                        m = prev[r2, c2]
                if r2 < h and prev[r2, c] > m:
                    m = prev[r2, c]
                cur[r, c] = m
    return out


@njit(cache=True, nogil=True)
def _discretize(px, py, sx, sy, thetas, ox, oy, res):
    a_n = thetas.shape[0]
    n = px.shape[0]
    cx = np.empty((a_n, n), np.int32)
    cy = np.empty((a_n, n), np.int32)
    for a in range(a_n):
        c = math.cos(thetas[a])
        s = math.sin(thetas[a])
        for i in range(n):
            x = sx + c * px[i] - s * py[i]
            y = sy + s * px[i] + c * py[i]
            cx[a, i] = int(math.floor((x - ox) / res))
            cy[a, i] = int(math.floor((y - oy) / res))
    return cx, cy


@njit(cache=True, nogil=True)
def _precedes(v, a, b):
    return v[a] < v[b] or (v[a] == v[b] and a < b)


@njit(cache=True, nogil=True)
def _sift_down(v, idx, root, end):
    while True:
        child = 2 * root + 1
        if child >= end:
            return
        if child + 1 < end and _precedes(v, idx[child], idx[child + 1]):
            child += 1
        if not _precedes(v, idx[root], idx[child]):
            return
        idx[root], idx[child] = idx[child], idx[root]
        root = child


@njit(cache=True, nogil=True)
def _ascending(v):
    """Indices that sort ``v`` ascending, equal values by index: a heap sort (numba's
    ``np.argsort`` takes a second to compile, in the first kernel the mission needs)."""
    n = v.shape[0]
    idx = np.arange(n)
    for root in range(n // 2 - 1, -1, -1):
        _sift_down(v, idx, root, n)
    for end in range(n - 1, 0, -1):
        idx[0], idx[end] = idx[end], idx[0]
        _sift_down(v, idx, 0, end)
    return idx


@njit(cache=True, nogil=True)
def _score_cells(level, cx, cy, dx, dy):
    h, w = level.shape
    s = 0.0
    for i in range(cx.shape[0]):
        c = cx[i] + dx
        r = cy[i] + dy
        if 0 <= r < h and 0 <= c < w:
            s += level[r, c]
    return s


@njit(cache=True, nogil=True)
def _branch_and_bound(levels, top, cxs, cys, wx, wy, min_total):
    """Best (score, angle index, dx, dy) on the lattice; score -1 when none beats min_total."""
    a_n = cxs.shape[0]
    step = 1 << top
    nxs = (2 * wx) // step + 1
    nys = (2 * wy) // step + 1
    n_top = a_n * nxs * nys
    cs = np.empty(n_top)
    ca = np.empty(n_top, np.int32)
    cxo = np.empty(n_top, np.int32)
    cyo = np.empty(n_top, np.int32)
    k = 0
    lvl = levels[top]
    for a in range(a_n):
        for ix in range(nxs):
            dx = -wx + ix * step
            for iy in range(nys):
                dy = -wy + iy * step
                cs[k] = _score_cells(lvl, cxs[a], cys[a], dx, dy)
                ca[k] = a
                cxo[k] = dx
                cyo[k] = dy
                k += 1
    order = _ascending(cs)
    cap = n_top + 4 * (top + 2) + 8
    ss = np.empty(cap)
    sa = np.empty(cap, np.int32)
    sx = np.empty(cap, np.int32)
    sy = np.empty(cap, np.int32)
    sh = np.empty(cap, np.int32)
    sp = 0
    for j in range(n_top):
        i = order[j]
        if cs[i] > min_total:
            ss[sp] = cs[i]
            sa[sp] = ca[i]
            sx[sp] = cxo[i]
            sy[sp] = cyo[i]
            sh[sp] = top
            sp += 1
    best = min_total
    best_a = -1
    best_x = 0
    best_y = 0
    ch_s = np.empty(4)
    ch_x = np.empty(4, np.int32)
    ch_y = np.empty(4, np.int32)
    while sp > 0:
        sp -= 1
        s = ss[sp]
        if s <= best:
            continue
        h = sh[sp]
        a = sa[sp]
        dx = sx[sp]
        dy = sy[sp]
        if h == 0:
            best = s
            best_a = a
            best_x = dx
            best_y = dy
            continue
        half = 1 << (h - 1)
        lv = levels[h - 1]
        n_ch = 0
        for q in range(4):
            x = dx + (half if (q & 1) else 0)
            y = dy + (half if (q & 2) else 0)
            if x > wx or y > wy:
                continue
            sc = _score_cells(lv, cxs[a], cys[a], x, y)
            if sc > best:
                # insertion keeps the children sorted ascending
                p = n_ch
                while p > 0 and ch_s[p - 1] > sc:
                    ch_s[p] = ch_s[p - 1]
                    ch_x[p] = ch_x[p - 1]
                    ch_y[p] = ch_y[p - 1]
                    p -= 1
                ch_s[p] = sc
                ch_x[p] = x
                ch_y[p] = y
                n_ch += 1
        for p in range(n_ch):
            ss[sp] = ch_s[p]
            sa[sp] = a
            sx[sp] = ch_x[p]
            sy[sp] = ch_y[p]
            sh[sp] = h - 1
            sp += 1
    if best_a < 0:
        return -1.0, -1, 0, 0
    return best, best_a, best_x, best_y


@njit(cache=True, nogil=True, inline="always")
def _catmull_rom_weights(t, wt, dwt):
    """The four Catmull–Rom weights at fraction ``t`` and their derivatives (in place)."""
    t2 = t * t
    t3 = t2 * t
    wt[0] = 0.5 * (-t3 + 2.0 * t2 - t)
    wt[1] = 0.5 * (3.0 * t3 - 5.0 * t2 + 2.0)
    wt[2] = 0.5 * (-3.0 * t3 + 4.0 * t2 + t)
    wt[3] = 0.5 * (t3 - t2)
    dwt[0] = 0.5 * (-3.0 * t2 + 4.0 * t - 1.0)
    dwt[1] = 0.5 * (9.0 * t2 - 10.0 * t)
    dwt[2] = 0.5 * (-9.0 * t2 + 8.0 * t + 1.0)
    dwt[3] = 0.5 * (3.0 * t2 - 2.0 * t)


@njit(cache=True, nogil=True)
def _bicubic(grid, u, v):
    """Catmull–Rom interpolation of ``grid`` at cell-centre coordinates (u, v).

    Returns (value, d/du, d/dv); outside the grid the field is 0.
    """
    h, w = grid.shape
    c0 = int(math.floor(u))
    r0 = int(math.floor(v))
    tx = u - c0
    ty = v - r0
    wx = np.empty(4)
    dwx = np.empty(4)
    wy = np.empty(4)
    dwy = np.empty(4)
    _catmull_rom_weights(tx, wx, dwx)
    _catmull_rom_weights(ty, wy, dwy)
    val = 0.0
    du = 0.0
    dv = 0.0
    for j in range(4):
        r = r0 - 1 + j
        if r < 0 or r >= h:
            continue
        for i in range(4):
            c = c0 - 1 + i
            if c < 0 or c >= w:
                continue
            g = grid[r, c]
            val += wy[j] * wx[i] * g
            du += wy[j] * dwx[i] * g
            dv += dwy[j] * wx[i] * g
    return val, du, dv


@njit(cache=True, nogil=True)
def _gn_system(grid, ox, oy, res, px, py, x, y, th):
    """Normal equations of  Σ (1 - L(T p_i))²  at pose (x, y, th)."""
    c = math.cos(th)
    s = math.sin(th)
    hm = np.zeros((3, 3))
    g = np.zeros(3)
    cost = 0.0
    score = 0.0
    for i in range(px.shape[0]):
        rx = c * px[i] - s * py[i]
        ry = s * px[i] + c * py[i]
        u = (x + rx - ox) / res - 0.5
        v = (y + ry - oy) / res - 0.5
        val, du, dv = _bicubic(grid, u, v)
        r = 1.0 - val
        gx = du / res
        gy = dv / res
        j0 = -gx
        j1 = -gy
        j2 = -(gx * (-ry) + gy * rx)
        hm[0, 0] += j0 * j0
        hm[0, 1] += j0 * j1
        hm[0, 2] += j0 * j2
        hm[1, 1] += j1 * j1
        hm[1, 2] += j1 * j2
        hm[2, 2] += j2 * j2
        g[0] += j0 * r
        g[1] += j1 * r
        g[2] += j2 * r
        cost += r * r
        score += val
    hm[1, 0] = hm[0, 1]
    hm[2, 0] = hm[0, 2]
    hm[2, 1] = hm[1, 2]
    return hm, g, cost, score


@njit(cache=True, nogil=True)
def _wrap(a):
    if -math.pi <= a < math.pi:  # in-range angles stay bit-exact
        return a
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True, nogil=True)
def _objective(grid, ox, oy, res, px, py, x, mu, om, wp):
    """Normal equations, cost and summed likelihood of the scan term plus the prior."""
    hm, g, cost, score = _gn_system(grid, ox, oy, res, px, py, x[0], x[1], x[2])
    d = np.empty(3)
    for k in range(3):
        d[k] = x[k] - mu[k]
    d[2] = _wrap(d[2])
    prior = 0.0
    for i in range(3):
        od = 0.0  # (Ω d)_i
        for j in range(3):
            od += om[i, j] * d[j]
            hm[i, j] = wp * hm[i, j] + om[i, j]
        g[i] = wp * g[i] + od
        prior += d[i] * od
    return hm, g, wp * cost + prior, score


@njit(cache=True, nogil=True)
def _levenberg_marquardt(grid, ox, oy, res, px, py, x0, mu, om, wp, iterations):
    """Levenberg-damped Gauss–Newton of ``Σ (1 - L)² wp + (x - μ)ᵀ Ω (x - μ)`` from x0."""
    x = x0.copy()
    hm, g, cost, score = _objective(grid, ox, oy, res, px, py, x, mu, om, wp)
    lam = 1e-3
    a = np.empty((3, 3))
    step = np.empty(3)
    rhs = np.empty(3)
    xn = np.empty(3)
    for _ in range(iterations):
        for i in range(3):
            rhs[i] = -g[i]
            for j in range(3):
                a[i, j] = hm[i, j]
            a[i, i] += lam * (hm[i, i] + 1e-9)
        if abs(solve_sym3(a, rhs, step)) < 1e-300:
            break
        for k in range(3):
            xn[k] = x[k] + step[k]
        hn, gn_, cn, sn = _objective(grid, ox, oy, res, px, py, xn, mu, om, wp)
        if cn <= cost:
            x, xn = xn, x
            hm, g, cost, score = hn, gn_, cn, sn
            lam = max(lam * 0.3, 1e-7)
            if abs(step[0]) + abs(step[1]) < 1e-4 and abs(step[2]) < 1e-4:
                break
        else:
            lam *= 10.0
            if lam > 1e4:
                break
    x[2] = _wrap(x[2])
    return x, score, hm, cost


# --------------------------------------------------------------------------------------
# the likelihood grid
# --------------------------------------------------------------------------------------
class LikelihoodGrid:
    """A smooth likelihood field of reference points, with a lazily built max pyramid.

    Cell ``(r, c)`` covers ``[ox + c·res, ox + (c+1)·res) × [oy + r·res, …)``.
    """

    def __init__(self, data: np.ndarray, origin_x: float, origin_y: float, resolution: float):
        self.data = np.ascontiguousarray(data, np.float32)
        self.origin_x = float(origin_x)
        self.origin_y = float(origin_y)
        self.resolution = float(resolution)
        self._levels: np.ndarray | None = None

    @classmethod
    def from_points(
        cls,
        points: np.ndarray,
        resolution: float,
        sigma: float,
        *,
        margin: float = 0.0,
        bounds: tuple[float, float, float, float] | None = None,
        links: np.ndarray | None = None,
    ) -> LikelihoodGrid:
        """Field of (N, 2) world points; the grid spans their box (or ``bounds``) + margin.

        ``links`` (N,) bool: point ``i`` and point ``i + 1`` lie on one surface, and the
        field is spread from the segment between them (see :func:`scan_surface`).

        >>> ends = np.array([[0.0, 0.0], [0.2, 0.0]])
        >>> seg = LikelihoodGrid.from_points(ends, 0.01, 0.02, links=np.array([True, False]))
        >>> pts = LikelihoodGrid.from_points(ends, 0.01, 0.02)
        >>> round(seg.score(np.zeros(3), np.array([[0.1, 0.0]])), 3)
        0.997
        >>> round(pts.score(np.zeros(3), np.array([[0.1, 0.0]])), 3)
        0.0
        """
        if not (resolution > 0 and sigma > 0):
            raise ConfigError("resolution and sigma must be positive")
        pts = np.asarray(points, float).reshape(-1, 2)
        if links is not None:
            links = np.ascontiguousarray(links, dtype=np.bool_).reshape(-1)
            if links.shape[0] != len(pts):
                raise ConfigError(f"got {links.shape[0]} links for {len(pts)} points")
        radius = int(math.ceil(3.0 * sigma / resolution))
        pad = margin + (radius + 1) * resolution
        if bounds is None:
            if len(pts) == 0:
                bounds = (-1.0, 1.0, -1.0, 1.0)
            else:
                bounds = (pts[:, 0].min(), pts[:, 0].max(), pts[:, 1].min(), pts[:, 1].max())
        x0 = math.floor((bounds[0] - pad) / resolution) * resolution
        y0 = math.floor((bounds[2] - pad) / resolution) * resolution
        w = int(math.ceil((bounds[1] + pad - x0) / resolution)) + 1
        h = int(math.ceil((bounds[3] + pad - y0) / resolution)) + 1
        grid = np.zeros((h, w), np.float32)
        if len(pts) and links is not None and links.any():
            _splat_segments(grid, x0, y0, resolution, pts[:, 0].copy(), pts[:, 1].copy(),
                            links, sigma, radius, get_num_threads())
        elif len(pts):
            _splat(grid, x0, y0, resolution, pts[:, 0].copy(), pts[:, 1].copy(), sigma, radius)
        return cls(grid, x0, y0, resolution)

    @property
    def shape(self) -> tuple[int, int]:
        return self.data.shape

    def levels(self, n_levels: int) -> np.ndarray:
        """The max pyramid with at least ``n_levels`` levels, (L, H, W) float32 (cached)."""
        if self._levels is None or self._levels.shape[0] < n_levels:
            self._levels = _pyramid(self.data, max(1, n_levels))
        return self._levels

    def score(self, pose: np.ndarray, points: np.ndarray) -> float:
        """Mean interpolated likelihood of sensor-frame ``points`` seen from ``pose``."""
        pts = np.asarray(points, float).reshape(-1, 2)
        if len(pts) == 0:
            return 0.0
        _, _, _, sc = _gn_system(
            self.data, self.origin_x, self.origin_y, self.resolution,
            pts[:, 0].copy(), pts[:, 1].copy(), float(pose[0]), float(pose[1]), float(pose[2]),
        )
        return float(sc) / len(pts)


# --------------------------------------------------------------------------------------
# the matcher
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class ScanMatcherParams:
    """Search window and refinement of :class:`ScanMatcher`.

    Attributes
    ----------
    linear_window, angular_window
        Half-widths of the search (m, rad) around the seed.
    angular_step
        Angle lattice step (rad); ``None`` picks ``acos(1 - res²/2d²)`` for the
        95th-percentile range ``d`` (one cell of arc there; Hess et al. 2016, eq. 7).
    max_depth
        Deepest pyramid level of the branch-and-bound.
    min_score
        A match with a lower (lattice) score is reported as failed.
    refine_iterations
        Gauss–Newton iterations (0 disables refinement).
    point_sigma
        Standard deviation of a point's residual ``1 - L`` (weights the points against a
        prior; inflated over the raw noise because neighbouring beams are correlated).
    point_noise, point_weight
        Range noise (m) and weight of a fitting point in the match's information.
    refine_from_seed
        With a prior, also refine from the seed and keep whichever refinement reaches the
        lower objective (scan plus prior).
    """

    linear_window: float = 0.3
    angular_window: float = math.radians(20.0)
    angular_step: float | None = None
    max_depth: int = 6
    min_score: float = 0.0
    refine_iterations: int = 10
    point_sigma: float = 0.5
    point_noise: float = 0.03
    point_weight: float = 0.25
    refine_from_seed: bool = False

    def __post_init__(self) -> None:
        if not (self.linear_window >= 0 and self.angular_window >= 0):
            raise ConfigError("search windows must be non-negative")
        if self.angular_step is not None and not self.angular_step > 0:
            raise ConfigError(f"angular_step must be positive, got {self.angular_step}")
        if not 0 <= self.max_depth <= 12:
            raise ConfigError(f"max_depth must lie in 0..12, got {self.max_depth}")
        if not 0.0 <= self.min_score < 1.0:
            raise ConfigError(f"min_score must lie in [0, 1), got {self.min_score}")
        if self.refine_iterations < 0:
            raise ConfigError("refine_iterations must be non-negative")
        if not (self.point_noise > 0 and 0 < self.point_weight <= 1):
            raise ConfigError("point_noise must be positive and point_weight in (0, 1]")
        if not self.point_sigma > 0:
            raise ConfigError(f"point_sigma must be positive, got {self.point_sigma}")


@dataclass(frozen=True, slots=True, eq=False)
class MatchResult:
    """Outcome of a scan match.

    ``pose`` is the sensor pose in the grid's frame; ``score`` the mean likelihood after
    refinement and ``search_score`` on the lattice; ``hessian`` the information of the
    estimate (point-to-line Fisher information of the fitting points plus the prior's)
    and ``covariance`` its inverse.
    """

    pose: np.ndarray
    score: float
    search_score: float
    hessian: np.ndarray
    covariance: np.ndarray
    success: bool
    n_points: int


def angular_step_for(points: np.ndarray, resolution: float) -> float:
    """One cell of arc at the 95th-percentile range: ``acos(1 - res² / (2 d²))``, ≥ 0.1°.

    (The few farthest points would make the lattice needlessly fine; the refinement
    resolves the angle below the lattice step anyway.)
    """
    pts = np.asarray(points, float).reshape(-1, 2)
    d = float(np.percentile(np.sqrt((pts**2).sum(1)), 95)) if len(pts) else 1.0
    d = max(d, resolution)
    step = math.acos(max(-1.0, 1.0 - resolution**2 / (2.0 * d * d)))
    return max(step, math.radians(0.1))


def scan_to_points(
    scan: LaserScan, max_range: float, *, min_range: float = 0.0, voxel: float = 0.0
) -> np.ndarray:
    """(N, 2) sensor-frame end points of the hits of ``scan`` within ``max_range``.

    With ``voxel > 0`` only the first point of each ``voxel``-sized cell is kept.
    """
    r = np.asarray(scan.ranges, float)
    a = scan.angles
    m = np.isfinite(r) & (r >= max(scan.range_min, min_range)) & (r <= max_range)
    m &= r < scan.range_max
    r, a = r[m], a[m]
    pts = np.column_stack([r * np.cos(a), r * np.sin(a)])
    if voxel > 0 and len(pts):
        key = np.floor(pts / voxel).astype(np.int64)
        _, idx = np.unique(key[:, 0] * 1_000_003 + key[:, 1], return_index=True)
        pts = pts[np.sort(idx)]
    return pts


def scan_surface(
    scan: LaserScan, max_range: float, *, min_range: float = 0.0, gap_factor: float = 3.0,
    gap_floor: float = 0.05, max_gap: float = 0.3,
) -> tuple[np.ndarray, np.ndarray]:
    """The hits of ``scan`` as surfaces: (N, 2) sensor-frame end points and (N,) links.

    ``links[i]`` is True where the beams of point ``i`` and point ``i + 1`` are
    neighbours and their end points lie closer than ``gap_floor + gap_factor · r ·
    Δφ`` (``r`` the longer of the two ranges, ``Δφ`` the beam spacing; at most
    ``max_gap``): one surface, seen at up to ``acos(1 / gap_factor)`` incidence, rather
    than a jump in depth. A scan that closes the full circle links its last beam to its
    first through a copy of the first point appended at the end.

    >>> s = LaserScan(ranges=np.array([1.0, 1.0, np.inf, 1.0]), angle_min=0.0,
    ...               angle_increment=np.pi / 2 / 30, range_min=0.1, range_max=5.0)
    >>> pts, links = scan_surface(s, 5.0)
    >>> len(pts), links.tolist()
    (3, [True, False, False])
    """
    r = np.asarray(scan.ranges, float)
    n = len(r)
    inc = float(scan.angle_increment)
    m = np.isfinite(r) & (r >= max(scan.range_min, min_range)) & (r <= max_range)
    m &= r < scan.range_max
    idx = np.flatnonzero(m)
    a = scan.angle_min + inc * idx
    rr = r[idx]
    pts = np.column_stack([rr * np.cos(a), rr * np.sin(a)])
    if len(idx) < 2:
        return pts, np.zeros(len(idx), bool)
    full = n > 2 and abs(abs(n * inc) - 2.0 * math.pi) < 0.5 * abs(inc)
    if full and idx[0] == 0 and idx[-1] == n - 1:
        idx = np.append(idx, n)
        rr = np.append(rr, rr[0])
        pts = np.vstack([pts, pts[:1]])
    gap = np.hypot(*np.diff(pts, axis=0).T)
    allowed = np.minimum(gap_floor + gap_factor * np.maximum(rr[:-1], rr[1:]) * abs(inc),
                         max_gap)
    links = np.zeros(len(pts), bool)
    links[:-1] = (np.diff(idx) == 1) & (gap <= allowed)
    return pts, links


def crop_surface(
    points: np.ndarray, links: np.ndarray, keep: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The points where ``keep``, each still linked to its successor only if that is kept."""
    idx = np.flatnonzero(keep)
    out = links[idx].copy()
    if len(idx):
        out[:-1] &= np.diff(idx) == 1
        out[-1] = False
    return points[idx], out


class ScanMatcher:
    """Correlative branch-and-bound search refined by Gauss–Newton (see module docs)."""

    def __init__(self, params: ScanMatcherParams | None = None) -> None:
        self.params = params or ScanMatcherParams()

    def search(
        self,
        grid: LikelihoodGrid,
        points: np.ndarray,
        seed: np.ndarray,
        *,
        linear_window: float | None = None,
        angular_window: float | None = None,
        min_score: float | None = None,
    ) -> tuple[np.ndarray, float]:
        """Exact best lattice pose in the window (branch-and-bound); score -1 on failure."""
        p = self.params
        lw = p.linear_window if linear_window is None else linear_window
        aw = p.angular_window if angular_window is None else angular_window
        ms = p.min_score if min_score is None else min_score
        pts = np.asarray(points, float).reshape(-1, 2)
        n = len(pts)
        if n == 0:
            return np.asarray(seed, float).copy(), -1.0
        res = grid.resolution
        step = p.angular_step or angular_step_for(pts, res)
        na = int(math.ceil(aw / step)) if aw > 0 else 0
        thetas = float(seed[2]) + step * np.arange(-na, na + 1, dtype=float)
        wc = int(math.ceil(lw / res)) if lw > 0 else 0
        top = 0
        while top < p.max_depth and (1 << (top + 1)) <= 2 * wc + 1:
            top += 1
        levels = grid.levels(top + 1)
        cx, cy = _discretize(
            pts[:, 0].copy(), pts[:, 1].copy(), float(seed[0]), float(seed[1]), thetas,
            grid.origin_x, grid.origin_y, res,
        )
        best, a, dx, dy = _branch_and_bound(levels, top, cx, cy, wc, wc, ms * n)
        if best < 0:
            return np.asarray(seed, float).copy(), -1.0
        pose = np.array([seed[0] + dx * res, seed[1] + dy * res, wrap_angle(thetas[a])])
        return pose, best / n

    def refine(
        self,
        grid: LikelihoodGrid,
        points: np.ndarray,
        start: np.ndarray,
        *,
        prior_mean: np.ndarray | None = None,
        prior_information: np.ndarray | None = None,
    ) -> tuple[np.ndarray, float, np.ndarray]:
        """Levenberg-damped Gauss–Newton on the bicubic field, from ``start``.

        Minimises ``Σ (1 - L(T p_i))² / σ_p² + (x - μ)ᵀ Ω (x - μ)`` with ``σ_p`` =
        ``point_sigma`` and the optional prior ``(μ, Ω)``. Returns the pose, its mean
        likelihood and the Hessian of the objective (the information of the estimate).
        """
        x, score, hm, _ = self._refine(grid, points, start, prior_mean, prior_information)
        return x, score, hm

    def _refine(self, grid, points, start, prior_mean, prior_information):
        """:meth:`refine`, also returning the final value of the objective."""
        p = self.params
        pts = np.asarray(points, float).reshape(-1, 2)
        n = max(len(pts), 1)
        x0 = np.asarray(start, float).copy()
        mu = x0.copy() if prior_mean is None else np.asarray(prior_mean, float).copy()
        om = (np.zeros((3, 3)) if prior_information is None
              else np.ascontiguousarray(prior_information, float))
        x, score, hm, cost = _levenberg_marquardt(
            grid.data, grid.origin_x, grid.origin_y, grid.resolution,
            pts[:, 0].copy(), pts[:, 1].copy(), x0, mu, om, 1.0 / p.point_sigma**2,
            p.refine_iterations,
        )
        return x, float(score) / n, hm, float(cost)

    def match(
        self,
        grid: LikelihoodGrid,
        points: np.ndarray,
        seed: np.ndarray,
        *,
        linear_window: float | None = None,
        angular_window: float | None = None,
        min_score: float | None = None,
        prior_information: np.ndarray | None = None,
        search_points: np.ndarray | None = None,
    ) -> MatchResult:
        """Search around ``seed`` then refine.

        ``points`` are sensor-frame (N, 2); ``seed`` is (x, y, θ). With
        ``prior_information`` the refinement is pulled towards the seed (e.g. odometry),
        which decides the directions the scan leaves open (a corridor's axis).
        ``search_points`` (e.g. a thinned copy of ``points``) are used for the search.
        """
        pts = np.asarray(points, float).reshape(-1, 2)
        spts = pts if search_points is None else np.asarray(search_points, float).reshape(-1, 2)
        coarse, s0 = self.search(
            grid, spts, seed, linear_window=linear_window, angular_window=angular_window,
            min_score=min_score,
        )
        if s0 < 0:
            return MatchResult(np.asarray(seed, float).copy(), 0.0, s0, np.zeros((3, 3)),
                               np.eye(3) * 1e6, False, len(pts))
        pose, score = coarse, s0
        if self.params.refine_iterations > 0:
            mu = np.asarray(seed, float)
            pose, score, _, cost = self._refine(grid, pts, coarse, mu, prior_information)
            if prior_information is not None and self.params.refine_from_seed:
                # the lattice winner ignores the prior: where the scan leaves a direction
                # open (a corridor) it may lie anywhere along it, so the refinement from
                # the seed competes on the full objective (scan and prior)
                p2, s2, _, c2 = self._refine(grid, pts, mu, mu, prior_information)
                if c2 < cost:
                    pose, score = p2, s2
        # information: point-to-line Fisher information of the points that fit the map
        # (the curvature of Σ(1 - L)² vanishes at a perfect fit, so it is not used)
        like = _point_likelihoods(grid, pts, pose)
        info = fisher_information(pts, point_normals(pts), pose, self.params.point_noise,
                                  weights=(like > 0.5).astype(float) * self.params.point_weight)
        if prior_information is not None:
            info = info + np.asarray(prior_information, float)
        cov = _covariance(info)
        return MatchResult(pose, score, s0, info, cov, True, len(pts))


def _point_likelihoods(grid: LikelihoodGrid, pts: np.ndarray, pose: np.ndarray) -> np.ndarray:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    x = pose[0] + c * pts[:, 0] - s * pts[:, 1]
    y = pose[1] + s * pts[:, 0] + c * pts[:, 1]
    cols = np.floor((x - grid.origin_x) / grid.resolution).astype(np.int64)
    rows = np.floor((y - grid.origin_y) / grid.resolution).astype(np.int64)
    h, w = grid.shape
    ok = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    out = np.zeros(len(pts))
    out[ok] = grid.data[rows[ok], cols[ok]]
    return out


def point_normals(points: np.ndarray, max_gap: float = 0.3) -> np.ndarray:
    """(N, 2) unit normals of scan points from their neighbours in scan order.

    A point whose two neighbours are not both within ``max_gap`` gets a zero normal.
    """
    pts = np.asarray(points, float).reshape(-1, 2)
    out = np.zeros_like(pts)
    if len(pts) < 3:
        return out
    prev, nxt = pts[:-2], pts[2:]
    mid = pts[1:-1]
    ok = (np.hypot(*(mid - prev).T) <= max_gap) & (np.hypot(*(nxt - mid).T) <= max_gap)
    t = nxt - prev
    norm = np.hypot(t[:, 0], t[:, 1])
    ok &= norm > 1e-9
    nn = np.zeros_like(t)
    nn[ok, 0] = -t[ok, 1] / norm[ok]
    nn[ok, 1] = t[ok, 0] / norm[ok]
    out[1:-1] = nn
    return out


def facing_normals(points: np.ndarray, origin, max_gap: float = 0.15) -> np.ndarray:
    """:func:`point_normals` turned to face ``origin`` (the sensor that saw the points):
    the side of the surface the sensor was on. Zero where no normal is known.

    >>> pts = np.array([[1.0, -0.1], [1.0, 0.0], [1.0, 0.1]])
    >>> facing_normals(pts, (0.0, 0.0))[1].tolist()
    [-1.0, 0.0]
    """
    pts = np.asarray(points, float).reshape(-1, 2)
    n = point_normals(pts, max_gap)
    o = np.asarray(origin, float)[:2]
    away = ((o - pts) * n).sum(1) < 0.0
    n[away] *= -1.0
    return n


def fisher_information(
    points: np.ndarray, normals: np.ndarray, pose: np.ndarray, sigma: float,
    weights: np.ndarray | None = None,
) -> np.ndarray:
    """Point-to-line information ``Σ w JᵀJ / σ²`` of a scan at ``pose`` (Censi 2007).

    ``J_i = [n_i, n_i · ∂(R p_i)/∂θ]`` with the normals rotated into the world: a
    featureless corridor gives no information along its axis.
    """
    pts = np.asarray(points, float).reshape(-1, 2)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    rx = c * pts[:, 0] - s * pts[:, 1]
    ry = s * pts[:, 0] + c * pts[:, 1]
    nx = c * normals[:, 0] - s * normals[:, 1]
    ny = s * normals[:, 0] + c * normals[:, 1]
    j = np.column_stack([nx, ny, nx * (-ry) + ny * rx])
    if weights is not None:
        j = j * np.sqrt(np.asarray(weights, float))[:, None]
    return (j.T @ j) / sigma**2


def _covariance(hm: np.ndarray) -> np.ndarray:
    """Inverse of the (regularised) Hessian of the refinement objective."""
    hh = 0.5 * (hm + hm.T) + np.diag([1e-6, 1e-6, 1e-6])
    try:
        cov = np.linalg.inv(hh)
    except np.linalg.LinAlgError:
        cov = np.eye(3) * 1e6
    return 0.5 * (cov + cov.T)


# --------------------------------------------------------------------------------------
# motion filter
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class MotionFilterParams:
    """Minimum motion (m, rad) or time (s) between two nodes; ``max_time <= 0`` disables time."""

    min_translation: float = 0.2
    min_rotation: float = math.radians(10.0)
    max_time: float = 0.0

    def __post_init__(self) -> None:
        if self.min_translation < 0 or self.min_rotation < 0:
            raise ConfigError("motion filter thresholds must be non-negative")


class MotionFilter:
    """Lets a scan through after enough motion (or time) since the last accepted one."""

    def __init__(self, params: MotionFilterParams | None = None) -> None:
        self.params = params or MotionFilterParams()
        self._last: np.ndarray | None = None
        self._last_t = 0.0

    def accept(self, odom: np.ndarray, stamp: float) -> bool:
        """True (and remember the pose) when ``odom`` moved enough from the last accepted."""
        odom = np.asarray(odom, float)
        if self._last is None:
            self._last, self._last_t = odom.copy(), stamp
            return True
        p = self.params
        d = math.hypot(odom[0] - self._last[0], odom[1] - self._last[1])
        a = abs(wrap_angle(odom[2] - self._last[2]))
        t = stamp - self._last_t
        if d >= p.min_translation or a >= p.min_rotation or (p.max_time > 0 and t >= p.max_time):
            self._last, self._last_t = odom.copy(), stamp
            return True
        return False
