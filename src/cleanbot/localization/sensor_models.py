"""Likelihood-field range sensor model (Thrun, Burgard, Fox, *Probabilistic Robotics*,
2005, §6.4, table 6.3) and a scan-to-distance-field pose refinement.

The field is precomputed once per map: the Euclidean distance ``d`` from every cell
centre to the nearest occupied cell (:func:`cleanbot.maps.distance.distance_to_mask`
between centres, less half a cell: the distance to the obstacle's face, where a lidar
beam ends), capped at ``max_dist``. A beam end point at distance ``d`` has the likelihood

    p(z | x) = z_hit · exp(-d² / (2 sigma_hit²)) + z_rand / z_max

(the Gaussian is left unnormalised, as in Nav2's ``likelihood_field`` model, so that a
perfect hit scores ``z_hit + z_rand / z_max`` and a value in (0, 1] reads as a fit).
A scan's log-likelihood is the sum of the beams' log-likelihoods. End points outside the
map score as if they were ``max_dist`` away from any obstacle.

**Max-range policy.** Readings below ``range_min`` (``nan``) are always skipped. In the
plain model (end points only: :meth:`LikelihoodField.fit`, the refinement) readings
without a return (``inf``) are skipped too — there is no end point to look up. The
filter's weights use the free-space-aware variant (:func:`make_beams`): every beam also
carries probes along its path that must lie in free space (negative information: a beam
may not pass through a wall, a pose may not lie on one). A beam whose probe meets an
obstacle cell scores as a random reading (``z_rand / z_max``); a no-return beam whose
probes (up to ``range_max``) are all free scores as a perfect hit — it is fully
consistent with the map. This is what tells apart places whose walls look alike but
whose open space differs (cluttered offices, long corridors).

Particle weights use a nearest-cell lookup in a table of ``log p`` (numba); the pose
refinement and the fit use the bilinearly interpolated distance itself, so that they are
not limited by the cell size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import Pose2D, compose_arrays, wrap_angle
from cleanbot.core.jit import parallel_kernel
from cleanbot.core.linalg import solve_sym3
from cleanbot.core.types import LaserScan
from cleanbot.maps.distance import distance_to_mask
from cleanbot.maps.grid import OccupancyGrid

__all__ = ["LikelihoodField", "Beams", "make_beams", "scan_endpoints", "select_beams"]


def scan_endpoints(scan: LaserScan, sensor_pose: Pose2D | None = None) -> np.ndarray:
    """(B, 2) end points of the scan's valid readings in the robot (``base_footprint``) frame.

    ``sensor_pose`` is the lidar's mounting pose in ``base_footprint`` (the origin when
    omitted).

    >>> s = LaserScan(np.array([1.0, np.inf, 2.0, np.nan]), 0.0, math.pi / 2, 0.1, 3.5)
    >>> scan_endpoints(s, Pose2D(0.1, 0.0, 0.0)).round(6).tolist()
    [[1.1, 0.0], [-1.9, 0.0]]
    """
    a = scan.angle_min + scan.angle_increment * np.arange(len(scan.ranges))
    r = np.asarray(scan.ranges, dtype=float)
    with np.errstate(invalid="ignore"):
        m = np.isfinite(r) & (r >= scan.range_min) & (r <= scan.range_max)
    a, r = a[m], r[m]
    sensor_pose = sensor_pose or Pose2D()
    c, s = math.cos(sensor_pose.theta), math.sin(sensor_pose.theta)
    lx, ly = r * np.cos(a), r * np.sin(a)
    return np.column_stack([sensor_pose.x + c * lx - s * ly, sensor_pose.y + s * lx + c * ly])


def select_beams(points: np.ndarray, max_beams: int) -> np.ndarray:
    """At most ``max_beams`` rows of ``points``, evenly spaced over the valid readings.

    >>> select_beams(np.arange(10.0).reshape(5, 2), 2).tolist()
    [[0.0, 1.0], [4.0, 5.0]]
    """
    n = points.shape[0]
    if max_beams <= 0 or n <= max_beams:
        return points
    idx = (np.arange(max_beams) * n) // max_beams
    return points[idx]


@dataclass(frozen=True, eq=False)
class Beams:
    """A beam subset prepared for the free-space-aware likelihood (robot frame).

    ``ends`` (B, 2) end points (meaningless where ``hit`` is false: no return),
    ``hit`` (B,) whether the beam returned, ``probes`` (B, K, 2) points along the beam that
    must lie in free space.
    """

    ends: np.ndarray
    hit: np.ndarray
    probes: np.ndarray

    def __len__(self) -> int:
        return int(self.hit.shape[0])


def make_beams(
    scan: LaserScan,
    sensor_pose: Pose2D | None = None,
    max_beams: int = 60,
    n_probes: int = 8,
    *,
    start: float = 0.2,
    margin: float = 0.15,
) -> Beams:
    """``max_beams`` beams evenly spaced over the scan's usable readings, with free-space probes.

    Usable readings are returns within the limits and no-return readings (``inf``); readings
    below ``range_min`` (``nan``) are left out. Each beam gets ``n_probes`` evenly spaced
    points from ``start`` m to ``margin`` m short of its end (``range_max`` for a beam
    without return); a beam too short for that gets probes at the sensor origin (no test).

    >>> s = LaserScan(np.array([1.0, np.inf, np.nan, 0.3]), 0.0, math.pi / 2, 0.1, 3.5)
    >>> b = make_beams(s, n_probes=2)
    >>> b.hit.tolist(), b.probes[0].round(3).tolist()
    ([True, False, True], [[0.2, 0.0], [0.85, 0.0]])
    """
    r = np.asarray(scan.ranges, dtype=float)
    a = scan.angle_min + scan.angle_increment * np.arange(r.size)
    with np.errstate(invalid="ignore"):
        hit = np.isfinite(r) & (r >= scan.range_min) & (r <= scan.range_max)
        miss = ~hit & ~np.isnan(r) & (r > scan.range_max)
    use = np.flatnonzero(hit | miss)
    if max_beams > 0 and use.size > max_beams:
        use = use[(np.arange(max_beams) * use.size) // max_beams]
    a, r, h = a[use], r[use], hit[use]
    sensor_pose = sensor_pose or Pose2D()
    reach = np.where(h, r, scan.range_max)
    c, s = math.cos(sensor_pose.theta), math.sin(sensor_pose.theta)
    ux, uy = np.cos(a), np.sin(a)
    ends_l = np.column_stack([np.where(h, reach, 0.0) * ux, np.where(h, reach, 0.0) * uy])
    stop = reach - np.where(h, margin, 0.05)
    k = max(int(n_probes), 0)
    if k:
        f = np.arange(k) / max(k - 1, 1) if k > 1 else np.array([0.0])
        d = start + (stop - start)[:, None] * f[None, :]
        d = np.where((stop > start)[:, None], d, 0.0)
    else:
        d = np.zeros((use.size, 0))
    px, py = d * ux[:, None], d * uy[:, None]

    def to_robot(x, y):
        return sensor_pose.x + c * x - s * y, sensor_pose.y + s * x + c * y

    ex, ey = to_robot(ends_l[:, 0], ends_l[:, 1])
    qx, qy = to_robot(px, py)
    return Beams(
        ends=np.column_stack([ex, ey]),
        hit=np.ascontiguousarray(h),
        probes=np.ascontiguousarray(np.stack([qx, qy], axis=-1).reshape(use.size, k, 2)),
    )


@parallel_kernel
def _log_likelihoods_free(px, py, pth, ex, ey, hit, qx, qy, table, occ, outside, log_rand,
                          log_best, inv_res, out):
    """Free-space-aware scan log-likelihood of every particle (grid frame).

    A particle on an obstacle cell scores every beam as a random reading; a beam whose
    probes meet an obstacle cell scores as a random reading; otherwise a returned beam
    scores its end point and a beam without return scores as a perfect hit.
    """
    h, w = table.shape
    nb = ex.shape[0]
    nk = qx.shape[1]
    for i in prange(px.shape[0]):
        c = math.cos(pth[i])
        s = math.sin(pth[i])
        x0 = px[i]
        y0 = py[i]
        cx = x0 * inv_res
        cy = y0 * inv_res
        if cx >= 0.0 and cy >= 0.0 and cx < w and cy < h and occ[int(cy), int(cx)]:
            out[i] = nb * log_rand
            continue
        tot = 0.0
        for b in range(nb):
            crossed = False
            for k in range(nk):
                gx = (x0 + c * qx[b, k] - s * qy[b, k]) * inv_res
                gy = (y0 + s * qx[b, k] + c * qy[b, k]) * inv_res
                if gx >= 0.0 and gy >= 0.0 and gx < w and gy < h and occ[int(gy), int(gx)]:
                    crossed = True
                    break
            if crossed:
                tot += log_rand
            elif hit[b]:
                gx = (x0 + c * ex[b] - s * ey[b]) * inv_res
                gy = (y0 + s * ex[b] + c * ey[b]) * inv_res
                if gx >= 0.0 and gy >= 0.0 and gx < w and gy < h:
                    tot += table[int(gy), int(gx)]
                else:
                    tot += outside
            else:
                tot += log_best
        out[i] = tot


@parallel_kernel
def _log_likelihoods(px, py, pth, bx, by, table, outside, inv_res, out):
    """Sum over beams of ``table[cell of end point]`` for every particle (grid frame)."""
    h, w = table.shape
    nb = bx.shape[0]
    for i in prange(px.shape[0]):
        c = math.cos(pth[i])
        s = math.sin(pth[i])
        x0 = px[i]
        y0 = py[i]
        tot = 0.0
        for b in range(nb):
            gx = (x0 + c * bx[b] - s * by[b]) * inv_res
            gy = (y0 + s * bx[b] + c * by[b]) * inv_res
            if gx >= 0.0 and gy >= 0.0 and gx < w and gy < h:
                tot += table[int(gy), int(gx)]
            else:
                tot += outside
        out[i] = tot


class LikelihoodField:
    """The likelihood field of one map, with the lookups the filter needs.

    Parameters
    ----------
    grid : the map; cells with occupancy >= ``occupied_threshold`` are obstacles.
    sigma_hit : standard deviation (m) of a hit around the nearest obstacle.
    z_hit, z_rand : mixture weights of the hit and the random-reading terms.
    z_max : the sensor's maximum range (m): the random term is uniform over ``[0, z_max]``.
    max_dist : distances are capped at this (m) (Nav2 ``laser_likelihood_max_dist``).
    occupied_threshold : occupancy (0..100) from which a cell is an obstacle.

    Examples
    --------
    >>> g = OccupancyGrid(np.zeros((1, 5), np.int8), 0.1); g.data[0, 4] = 100
    >>> f = LikelihoodField(g, sigma_hit=0.1, z_hit=1.0, z_rand=0.0, z_max=3.5)
    >>> f.dist.round(6).tolist()
    [[0.35, 0.25, 0.15, 0.05, 0.0]]
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        *,
        sigma_hit: float = 0.08,
        z_hit: float = 0.9,
        z_rand: float = 0.1,
        z_max: float = 3.5,
        max_dist: float = 2.0,
        occupied_threshold: int = 65,
    ) -> None:
        for name, v in (("sigma_hit", sigma_hit), ("z_max", z_max), ("max_dist", max_dist)):
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"likelihood field {name} must be positive, got {v}")
        if not (z_hit >= 0 and z_rand >= 0 and z_hit + z_rand > 0):
            raise ConfigError(f"z_hit and z_rand must be >= 0, not both 0 (got {z_hit}, {z_rand})")
        if z_rand == 0 and z_hit > 0:
            # log(0) far from obstacles: keep the field finite
            z_rand = 1e-9
        self.grid = grid
        self.sigma_hit = float(sigma_hit)
        self.z_hit = float(z_hit)
        self.z_rand = float(z_rand)
        self.z_max = float(z_max)
        self.max_dist = float(max_dist)
        self.resolution = grid.resolution
        self.origin = grid.origin
        self._to_grid = grid.origin.inverse()
        occ = np.ascontiguousarray(grid.occupied_mask(occupied_threshold))
        self.occupied = occ
        #: distance (m) from each cell centre to the nearest obstacle cell's surface
        #: (centre distance less half a cell), capped
        half = 0.5 * grid.resolution
        d = distance_to_mask(occ, grid.resolution)
        self.dist = np.clip(d - half, 0.0, self.max_dist)
        #: the same on a grid twice as fine (obstacle cells split in four), for the
        #: interpolated lookups of the refinement and the fit: interpolating between
        #: centres that are closer together keeps the wall faces where they are
        fine = np.repeat(np.repeat(occ, 2, axis=0), 2, axis=1)
        self.fine_resolution = half
        self.fine_dist = np.ascontiguousarray(
            np.clip(distance_to_mask(fine, half) - 0.5 * half, 0.0, self.max_dist)
        )
        self.log_table = np.ascontiguousarray(self.log_p(self.dist), dtype=np.float64)
        self.log_outside = float(self.log_p(np.array(self.max_dist)))
        #: log-likelihood of a perfect hit (the best a beam can score)
        self.log_best = float(self.log_p(np.array(0.0)))
        #: log-likelihood of a random reading (a beam through an obstacle scores this)
        self.log_rand = float(math.log(self.z_rand / self.z_max))

    # ------------------------------------------------------------------ model
    def log_p(self, d: np.ndarray) -> np.ndarray:
        """Log-likelihood of beams whose end points lie ``d`` metres from an obstacle."""
        d = np.asarray(d, dtype=float)
        return np.log(
            self.z_hit * np.exp(-0.5 * np.square(d / self.sigma_hit)) + self.z_rand / self.z_max
        )

    def to_grid_frame(self, poses: np.ndarray) -> np.ndarray:
        """Map-frame poses (N, 3) expressed in the grid frame (origin at the lower-left corner)."""
        o = self.origin
        if o.x == 0.0 and o.y == 0.0 and o.theta == 0.0:
            return np.asarray(poses, dtype=float)
        return compose_arrays(self._to_grid.as_array(), poses)

    def log_likelihoods(self, poses: np.ndarray, points: np.ndarray | Beams) -> np.ndarray:
        """Scan log-likelihood (sum over beams) for every pose.

        Parameters
        ----------
        poses : (N, 3) robot poses in the map frame.
        points : (B, 2) beam end points in the robot frame (:func:`scan_endpoints`): the
            plain likelihood field; or :class:`Beams` (:func:`make_beams`): the likelihood
            field with the free-space test of each beam's probes (negative information:
            a beam may not pass through an obstacle, a pose may not lie on one).
        """
        g = np.ascontiguousarray(self.to_grid_frame(np.asarray(poses, float).reshape(-1, 3)))
        if isinstance(points, Beams):
            out = np.empty(g.shape[0])
            b = points
            _log_likelihoods_free(
                np.ascontiguousarray(g[:, 0]), np.ascontiguousarray(g[:, 1]),
                np.ascontiguousarray(g[:, 2]), np.ascontiguousarray(b.ends[:, 0]),
                np.ascontiguousarray(b.ends[:, 1]), b.hit,
                np.ascontiguousarray(b.probes[:, :, 0]), np.ascontiguousarray(b.probes[:, :, 1]),
                self.log_table, self.occupied, self.log_outside, self.log_rand, self.log_best,
                1.0 / self.resolution, out,
            )
            return out
        pts = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 2))
        out = np.empty(g.shape[0])
        _log_likelihoods(
            np.ascontiguousarray(g[:, 0]), np.ascontiguousarray(g[:, 1]),
            np.ascontiguousarray(g[:, 2]), np.ascontiguousarray(pts[:, 0]),
            np.ascontiguousarray(pts[:, 1]), self.log_table, self.log_outside,
            1.0 / self.resolution, out,
        )
        return out

    # ------------------------------------------------------------------ interpolation
    def _grid_pose(self, pose: Pose2D) -> np.ndarray:
        return self.to_grid_frame(pose.as_array()[None, :])[0].copy()

    def distances(self, pose: Pose2D, points: np.ndarray) -> np.ndarray:
        """Bilinearly interpolated obstacle distance (m) of every end point seen from ``pose``.

        End points outside the map are ``max_dist`` away.
        """
        g = self._grid_pose(pose)
        pts = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
        out = np.empty(pts.shape[0])
        _distances(g[0], g[1], g[2], pts, self.fine_dist, self.fine_resolution, self.max_dist,
                   out)
        return out

    def fit(self, pose: Pose2D, points: np.ndarray) -> float:
        """Mean hit likelihood ``exp(-d² / 2 sigma_hit²)`` of the end points, in [0, 1].

        ``nan`` when there are no end points.
        """
        if points.shape[0] == 0:
            return float("nan")
        d = self.distances(pose, points)
        return float(np.mean(np.exp(-0.5 * np.square(d / self.sigma_hit))))

    def refine(
        self,
        pose: Pose2D,
        points: np.ndarray,
        *,
        iterations: int = 8,
        huber: float = 0.03,
        outlier: float = 0.25,
    ) -> tuple[Pose2D, int]:
        """Gauss–Newton alignment of the end points with the distance field.

        Minimises the robust (Huber, ``huber`` m) sum of squared interpolated distances
        over the end points that lie within ``outlier`` m of an obstacle (people and
        moved furniture are left out). Returns the refined pose and the number of end
        points used (0: nothing to align with, ``pose`` unchanged).
        """
        if points.shape[0] < 3 or iterations <= 0:
            return pose, 0
        g = self._grid_pose(pose)
        pts = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
        used = _refine_one(g, pts, self.fine_dist, self.fine_resolution, huber, outlier,
                           int(iterations))
        if used < 3:
            return pose, 0
        refined = self.origin @ Pose2D(g[0], g[1], wrap_angle(float(g[2])))
        return refined, used

    def refine_many(
        self,
        poses: np.ndarray,
        points: np.ndarray,
        *,
        iterations: int = 3,
        huber: float = 0.03,
        outlier: float = 0.25,
    ) -> np.ndarray:
        """:meth:`refine` for many map-frame poses (N, 3) at once; returns the refined poses."""
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        if points.shape[0] < 3 or iterations <= 0 or poses.shape[0] == 0:
            return poses.copy()
        g = np.ascontiguousarray(self.to_grid_frame(poses), dtype=float).copy()
        pts = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
        _refine_many(g, pts, self.fine_dist, self.fine_resolution, huber, outlier,
                     int(iterations))
        o = self.origin
        if o.x == 0.0 and o.y == 0.0 and o.theta == 0.0:
            return g
        return compose_arrays(o.as_array(), g)


@njit(cache=True, inline="always")
def _bilinear(dist, inv_res, gx, gy):
    """Distance, d/dx, d/dy at grid point (gx, gy) (m); ``inside`` flag."""
    h, w = dist.shape
    u = gx * inv_res - 0.5
    v = gy * inv_res - 0.5
    if not (u >= 0.0 and v >= 0.0 and u <= w - 1 and v <= h - 1):
        return 0.0, 0.0, 0.0, False
    i0 = min(int(u), w - 2) if w > 1 else 0
    j0 = min(int(v), h - 2) if h > 1 else 0
    i1 = min(i0 + 1, w - 1)
    j1 = min(j0 + 1, h - 1)
    fu = u - i0
    fv = v - j0
    d00 = dist[j0, i0]
    d10 = dist[j0, i1]
    d01 = dist[j1, i0]
    d11 = dist[j1, i1]
    val = (d00 * (1 - fu) + d10 * fu) * (1 - fv) + (d01 * (1 - fu) + d11 * fu) * fv
    dx = ((d10 - d00) * (1 - fv) + (d11 - d01) * fv) * inv_res
    dy = ((d01 - d00) * (1 - fu) + (d11 - d10) * fu) * inv_res
    return val, dx, dy, True


@njit(cache=True)
def _distances(x, y, th, pts, dist, res, max_dist, out):
    c = math.cos(th)
    s = math.sin(th)
    inv_res = 1.0 / res
    for i in range(pts.shape[0]):
        gx = x + c * pts[i, 0] - s * pts[i, 1]
        gy = y + s * pts[i, 0] + c * pts[i, 1]
        val, _, _, inside = _bilinear(dist, inv_res, gx, gy)
        out[i] = val if inside else max_dist


@njit(cache=True)
def _gauss_newton_system(x, y, th, pts, dist, res, huber, outlier, H, b):
    """Accumulate the robust normal equations H, b at grid pose (x, y, th); count used."""
    c = math.cos(th)
    s = math.sin(th)
    inv_res = 1.0 / res
    for i in range(3):
        b[i] = 0.0
        for j in range(3):
            H[i, j] = 0.0
    used = 0
    for i in range(pts.shape[0]):
        qx = pts[i, 0]
        qy = pts[i, 1]
        gx = x + c * qx - s * qy
        gy = y + s * qx + c * qy
        r, dx, dy, inside = _bilinear(dist, inv_res, gx, gy)
        if not inside or r >= outlier:
            continue
        used += 1
        w = 1.0 if r <= huber else huber / r
        j0 = dx
        j1 = dy
        j2 = dx * (-s * qx - c * qy) + dy * (c * qx - s * qy)
        H[0, 0] += w * j0 * j0
        H[0, 1] += w * j0 * j1
        H[0, 2] += w * j0 * j2
        H[1, 1] += w * j1 * j1
        H[1, 2] += w * j1 * j2
        H[2, 2] += w * j2 * j2
        b[0] += w * j0 * r
        b[1] += w * j1 * r
        b[2] += w * j2 * r
    H[1, 0] = H[0, 1]
    H[2, 0] = H[0, 2]
    H[2, 1] = H[1, 2]
    return used


@njit(cache=True)
def _refine_one(g, pts, dist, res, huber, outlier, iterations):
    """Gauss–Newton alignment of grid-frame pose ``g`` (3,) in place, damped by 1e-3 of
    the diagonal; the number of end points used at the last step (< 3: failed, ``g`` then
    holds no result)."""
    H = np.empty((3, 3))
    b = np.empty(3)
    step = np.empty(3)
    used = 0
    for _ in range(iterations):
        used = _gauss_newton_system(g[0], g[1], g[2], pts, dist, res, huber, outlier, H, b)
        if used < 3:
            return 0
        for i in range(3):
            H[i, i] += 1e-6 + 1e-3 * H[i, i]
        if not abs(solve_sym3(H, b, step)) > 1e-18:
            return 0
        for i in range(3):
            g[i] -= step[i]
        if abs(step[0]) + abs(step[1]) < 1e-5 and abs(step[2]) < 1e-5:
            break
    return used


@parallel_kernel
def _refine_many(poses, pts, dist, res, huber, outlier, iterations):
    """Gauss–Newton refinement of every grid-frame pose in place (3x3 solves by Cramer)."""
    for k in prange(poses.shape[0]):
        H = np.empty((3, 3))
        b = np.empty(3)
        step = np.empty(3)
        x = poses[k, 0]
        y = poses[k, 1]
        th = poses[k, 2]
        for _ in range(iterations):
            used = _gauss_newton_system(x, y, th, pts, dist, res, huber, outlier, H, b)
            if used < 3:
                break
            for i in range(3):
                H[i, i] += 1e-6 + 1e-3 * H[i, i]
            if not abs(solve_sym3(H, b, step)) > 1e-18:
                break
            # keep a step within half a metre / half a radian (a far-off start)
            sx = min(max(-step[0], -0.5), 0.5)
            sy = min(max(-step[1], -0.5), 0.5)
            st = min(max(-step[2], -0.5), 0.5)
            x += sx
            y += sy
            th += st
            if abs(sx) + abs(sy) < 1e-5 and abs(st) < 1e-5:
                break
        poses[k, 0] = x
        poses[k, 1] = y
        poses[k, 2] = math.atan2(math.sin(th), math.cos(th))
