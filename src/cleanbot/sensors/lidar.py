"""Planar lidar: exact ray casting on a boolean grid, and a noisy range-finder model.

Ray casting is shared by the simulator, localization (beam models) and SLAM tests, so its
core is a pure function on arrays. A ray walks the grid exactly, cell boundary by cell
boundary (Amanatides & Woo, "A Fast Voxel Traversal Algorithm for Ray Tracing", 1987),
but in open space it leaps ahead by the clearance read from a distance transform of the
blocked grid (sphere tracing): no blocked cell can be nearer than that, so the leap never
skips a hit, and the last few cells before an obstacle are again walked exactly. The
returned range is the exact distance at which the ray enters its first blocked cell.
Moving obstacles (people, pets) are circles, intersected analytically.

Ranges follow REP 117: no return within ``max_range`` is ``inf``; the simulated sensor
reports readings under ``range_min`` as ``nan``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import Pose2D
from cleanbot.core.jit import parallel_kernel
from cleanbot.core.types import LaserScan
from cleanbot.robot.model import LidarSpec

__all__ = [
    "distance_field",
    "raycast",
    "raycast_poses",
    "ray_circle_distance",
    "RayCaster",
    "LidarSimulator",
]

# A point anywhere in a cell and a point anywhere in a blocked cell are at least
# (centre distance - sqrt(2)) cells apart; 1.5 keeps a margin against rounding.
_SAFETY_CELLS = 1.5
# Leap only when the leap is worth at least this many cells; walk exactly otherwise.
_LEAP_MIN_CELLS = 1.0
# While walking exactly, go back to leaping once a cell's clearance exceeds this.
_RELEAP_CELLS = 3.0


def distance_field(blocked: np.ndarray, resolution: float) -> np.ndarray:
    """Distance (m) from every cell centre to the nearest blocked cell centre.

    Blocked cells hold 0. A grid without any blocked cell holds a distance larger than the
    grid's diagonal everywhere. Computed with :func:`scipy.ndimage.distance_transform_edt`;
    returned as ``float32`` (compact, and exact enough for the leaps it serves).

    >>> b = np.zeros((1, 5), bool); b[0, 4] = True
    >>> distance_field(b, 0.5).tolist()
    [[2.0, 1.5, 1.0, 0.5, 0.0]]
    """
    from scipy.ndimage import distance_transform_edt

    blocked = np.asarray(blocked, dtype=bool)
    if blocked.ndim != 2:
        raise ConfigError(f"blocked grid must be 2-D, got shape {blocked.shape}")
    if resolution <= 0:
        raise ConfigError(f"grid resolution must be positive, got {resolution}")
    if not blocked.any():
        far = 2.0 * (blocked.shape[0] + blocked.shape[1] + 1) * resolution
        return np.full(blocked.shape, far, dtype=np.float32)
    return (distance_transform_edt(~blocked) * resolution).astype(np.float32)


@njit(cache=True, inline="always")
def ray_circle_distance(x0, y0, dx, dy, cx, cy, r):
    """Distance along the unit ray ``(x0, y0) + t (dx, dy)``, ``t >= 0``, to a circle.

    Returns ``inf`` when the ray misses, ``0`` when it starts inside the circle.
    """
    fx = x0 - cx
    fy = y0 - cy
    c = fx * fx + fy * fy - r * r
    if c <= 0.0:
        return 0.0
    b = fx * dx + fy * dy
    if b >= 0.0:  # pointing away from the centre, and outside
        return np.inf
    disc = b * b - c
    if disc < 0.0:
        return np.inf
    return -b - math.sqrt(disc)


@njit(cache=True)
def _cast_grid(blocked, dist, inv_res, gx, gy, dx, dy, t_stop):
    """Grid distance (cells) along a unit ray from grid point (gx, gy), or inf.

    ``dist`` is the distance field in metres; ``inv_res`` converts it to cells. The ray
    stops without a hit at ``t_stop`` cells or where it leaves the grid.
    """
    h, w = blocked.shape
    # Clip the ray to the grid box [0, w] x [0, h] (slab method).
    t0 = 0.0
    t1 = t_stop
    if dx != 0.0:
        ta = (0.0 - gx) / dx
        tb = (w - gx) / dx
        if ta > tb:
            ta, tb = tb, ta
        t0 = max(t0, ta)
        t1 = min(t1, tb)
    elif gx < 0.0 or gx >= w:
        return np.inf
    if dy != 0.0:
        ta = (0.0 - gy) / dy
        tb = (h - gy) / dy
        if ta > tb:
            ta, tb = tb, ta
        t0 = max(t0, ta)
        t1 = min(t1, tb)
    elif gy < 0.0 or gy >= h:
        return np.inf
    if t0 > t1:
        return np.inf

    step_x = 1 if dx > 0.0 else -1
    step_y = 1 if dy > 0.0 else -1
    tdx = 1.0 / abs(dx) if dx != 0.0 else np.inf
    tdy = 1.0 / abs(dy) if dy != 0.0 else np.inf

    t = t0
    # nudge a ray that starts on the grid's edge into the grid
    first = True
    while t <= t1:
        px = gx + t * dx
        py = gy + t * dy
        ix = int(math.floor(px))
        iy = int(math.floor(py))
        if first:
            if ix >= w:
                ix = w - 1
            if iy >= h:
                iy = h - 1
            if ix < 0:
                ix = 0
            if iy < 0:
                iy = 0
            first = False
        elif ix < 0 or iy < 0 or ix >= w or iy >= h:
            return np.inf
        if blocked[iy, ix]:
            return t
        leap = dist[iy, ix] * inv_res - _SAFETY_CELLS
        if leap >= _LEAP_MIN_CELLS:
            t += leap
            continue
        # exact traversal from the current cell
        if dx > 0.0:
            tmx = t + (ix + 1 - px) / dx
        elif dx < 0.0:
            tmx = t + (ix - px) / dx
        else:
            tmx = np.inf
        if dy > 0.0:
            tmy = t + (iy + 1 - py) / dy
        elif dy < 0.0:
            tmy = t + (iy - py) / dy
        else:
            tmy = np.inf
        while True:
            if tmx < tmy:
                t = tmx
                tmx += tdx
                ix += step_x
            else:
                t = tmy
                tmy += tdy
                iy += step_y
            if t > t1 or ix < 0 or iy < 0 or ix >= w or iy >= h:
                return np.inf
            if blocked[iy, ix]:
                return t
            leap = dist[iy, ix] * inv_res - _SAFETY_CELLS
            if leap >= _RELEAP_CELLS:
                # the point at t lies on this cell's closed square: leap from here
                t += leap
                break
    return np.inf


@parallel_kernel
def _cast_scan(blocked, dist, res, ox, oy, x, y, theta, angles, max_range, circles, out):
    inv_res = 1.0 / res
    gx = (x - ox) * inv_res
    gy = (y - oy) * inv_res
    n_circ = circles.shape[0]
    for i in prange(angles.shape[0]):
        a = theta + angles[i]
        dx = math.cos(a)
        dy = math.sin(a)
        best = max_range
        hit = np.inf
        for k in range(n_circ):
            tc = ray_circle_distance(x, y, dx, dy, circles[k, 0], circles[k, 1], circles[k, 2])
            if tc <= best:
                best = tc
                hit = tc
        tg = _cast_grid(blocked, dist, inv_res, gx, gy, dx, dy, best * inv_res)
        if tg != np.inf:
            tg *= res
            if tg <= best:
                hit = tg
        out[i] = hit


_cast_scan_serial = _cast_scan.serial  # for compiled callers


@parallel_kernel
def _cast_poses(blocked, dist, res, ox, oy, poses, angles, max_range, circles, out):
    for j in prange(poses.shape[0]):
        _cast_scan_serial(
            blocked, dist, res, ox, oy, poses[j, 0], poses[j, 1], poses[j, 2],
            angles, max_range, circles, out[j],
        )


_NO_CIRCLES = np.zeros((0, 3))


def _prepare(blocked, resolution, dist, circles):
    blocked = np.ascontiguousarray(blocked, dtype=np.bool_)
    if dist is None:
        dist = distance_field(blocked, resolution)
    elif dist.shape != blocked.shape:
        raise ConfigError(
            f"distance field shape {dist.shape} does not match grid shape {blocked.shape}"
        )
    if circles is None:
        circles = _NO_CIRCLES
    else:
        circles = np.ascontiguousarray(circles, dtype=np.float64).reshape(-1, 3)
    return blocked, np.ascontiguousarray(dist), circles


def raycast(
    blocked: np.ndarray,
    resolution: float,
    origin_x: float,
    origin_y: float,
    x: float,
    y: float,
    angles: np.ndarray,
    max_range: float,
    *,
    theta: float = 0.0,
    dist: np.ndarray | None = None,
    circles: np.ndarray | None = None,
) -> np.ndarray:
    """True ranges from ``(x, y)`` along world directions ``theta + angles``.

    Parameters
    ----------
    blocked : (H, W) bool array, ``[row, col] = [iy, ix]``, row 0 at ``origin_y``.
    resolution, origin_x, origin_y : the grid's cell size and the world position of its
        corner ``(row 0, col 0)``.
    x, y : ray origin (m).
    angles : (B,) beam directions (rad), relative to ``theta``.
    max_range : no hit farther than this (m).
    theta : heading added to every angle.
    dist : the grid's :func:`distance_field`; computed when omitted (pass it when casting
        repeatedly: computing it dominates a single scan).
    circles : (K, 3) array of ``(cx, cy, radius)`` obstacles besides the grid.

    Returns
    -------
    (B,) float64 ranges: distance to the first blocked cell boundary or circle, ``inf``
    when nothing lies within ``max_range`` or the ray leaves the grid, ``0`` when the
    origin is inside an obstacle.

    Examples
    --------
    >>> room = np.zeros((100, 100), bool); room[:, 90:] = True
    >>> raycast(room, 0.01, 0.0, 0.0, 0.2, 0.5, np.array([0.0, np.pi]), 3.5).round(6).tolist()
    [0.7, inf]
    """
    blocked, dist, circles = _prepare(blocked, resolution, dist, circles)
    angles = np.ascontiguousarray(angles, dtype=np.float64)
    out = np.empty(angles.shape[0])
    _cast_scan(
        blocked, dist, float(resolution), float(origin_x), float(origin_y),
        float(x), float(y), float(theta), angles, float(max_range), circles, out,
    )
    return out


def raycast_poses(
    blocked: np.ndarray,
    resolution: float,
    origin_x: float,
    origin_y: float,
    poses: np.ndarray,
    angles: np.ndarray,
    max_range: float,
    *,
    dist: np.ndarray | None = None,
    circles: np.ndarray | None = None,
) -> np.ndarray:
    """:func:`raycast` from many sensor poses at once: ``poses`` (N, 3) → ranges (N, B)."""
    blocked, dist, circles = _prepare(blocked, resolution, dist, circles)
    poses = np.ascontiguousarray(poses, dtype=np.float64).reshape(-1, 3)
    angles = np.ascontiguousarray(angles, dtype=np.float64)
    out = np.empty((poses.shape[0], angles.shape[0]))
    _cast_poses(
        blocked, dist, float(resolution), float(origin_x), float(origin_y),
        poses, angles, float(max_range), circles, out,
    )
    return out


class RayCaster:
    """A grid prepared for repeated ray casting (its distance field computed once).

    Parameters
    ----------
    blocked, resolution, origin_x, origin_y : as for :func:`raycast`.
    """

    def __init__(
        self, blocked: np.ndarray, resolution: float, origin_x: float = 0.0,
        origin_y: float = 0.0,
    ) -> None:
        self.blocked = np.ascontiguousarray(blocked, dtype=np.bool_)
        self.resolution = float(resolution)
        self.origin_x = float(origin_x)
        self.origin_y = float(origin_y)
        self.dist = distance_field(self.blocked, self.resolution)

    @classmethod
    def from_raster(cls, raster) -> RayCaster:
        """From a :class:`~cleanbot.sim.world_raster.WorldRaster` (its ``blocked`` grid)."""
        return cls(raster.blocked, raster.resolution, raster.origin_x, raster.origin_y)

    def cast(
        self, x: float, y: float, theta: float, angles: np.ndarray, max_range: float,
        circles: np.ndarray | None = None, out: np.ndarray | None = None,
    ) -> np.ndarray:
        """True ranges from ``(x, y)`` along ``theta + angles`` (see :func:`raycast`)."""
        if out is None:
            out = np.empty(len(angles))
        _cast_scan(
            self.blocked, self.dist, self.resolution, self.origin_x, self.origin_y,
            float(x), float(y), float(theta), angles, float(max_range),
            _NO_CIRCLES if circles is None else circles, out,
        )
        return out

    def cast_poses(
        self, poses: np.ndarray, angles: np.ndarray, max_range: float,
        circles: np.ndarray | None = None,
    ) -> np.ndarray:
        """True ranges (N, B) from sensor poses (N, 3)."""
        return raycast_poses(
            self.blocked, self.resolution, self.origin_x, self.origin_y, poses, angles,
            max_range, dist=self.dist, circles=circles,
        )


class LidarSimulator:
    """A 360° range finder: true ranges → a noisy, quantised :class:`LaserScan`.

    Parameters
    ----------
    spec : the lidar's numbers (beams, limits, noise, resolution, mounting pose).
    rng : the generator of its measurement noise.

    Each reading is the true range plus Gaussian noise of ``spec.noise_std``, rounded to
    a multiple of ``spec.range_resolution``; readings above ``range_max`` become ``inf``
    (no return, REP 117) and readings below ``range_min`` become ``nan`` (too close).
    """

    def __init__(self, spec: LidarSpec, rng: np.random.Generator) -> None:
        if spec.n_beams <= 0:
            raise ConfigError(f"lidar needs at least one beam, got {spec.n_beams}")
        if not 0.0 <= spec.range_min < spec.range_max:
            raise ConfigError(
                f"lidar range limits must satisfy 0 <= min < max, got "
                f"{spec.range_min}..{spec.range_max}"
            )
        self.spec = spec
        self.rng = rng
        self.angles = spec.angle_min + spec.angle_increment * np.arange(spec.n_beams)
        self._buf = np.empty(spec.n_beams)

    def sensor_pose(self, body_pose: Pose2D) -> Pose2D:
        """Pose of the lidar frame in the world for a body (base_footprint) pose."""
        return body_pose @ self.spec.pose

    def measure(self, true_ranges: np.ndarray, stamp: float = 0.0) -> LaserScan:
        """Apply noise, quantisation and the range limits to true ranges (``inf`` = no hit)."""
        s = self.spec
        r = np.asarray(true_ranges, dtype=float)
        if r.shape != (s.n_beams,):
            raise ConfigError(f"expected {s.n_beams} true ranges, got shape {r.shape}")
        with np.errstate(invalid="ignore"):
            r = r + s.noise_std * self.rng.standard_normal(s.n_beams)
            if s.range_resolution > 0.0:
                r = np.round(r / s.range_resolution) * s.range_resolution
            r[r > s.range_max] = np.inf
            r[r < s.range_min] = np.nan
        return LaserScan(
            ranges=r,
            angle_min=s.angle_min,
            angle_increment=s.angle_increment,
            range_min=s.range_min,
            range_max=s.range_max,
            stamp=float(stamp),
            frame_id=s.frame,
        )

    def true_ranges(
        self, caster: RayCaster, body_pose: Pose2D, circles: np.ndarray | None = None
    ) -> np.ndarray:
        """Noise-free ranges of every beam for a body pose (``inf`` = nothing in range).

        Rays are cast a little past ``range_max`` so that noise can push a reading that
        is just out of range back in (and one just in range out).
        """
        return self._true_ranges(caster, body_pose, circles, np.empty(self.spec.n_beams))

    def _true_ranges(self, caster, body_pose, circles, out):
        p = self.sensor_pose(body_pose)
        reach = self.spec.range_max + 5.0 * self.spec.noise_std + self.spec.range_resolution
        return caster.cast(p.x, p.y, p.theta, self.angles, reach, circles, out=out)

    def scan(
        self, caster: RayCaster, body_pose: Pose2D, stamp: float = 0.0,
        circles: np.ndarray | None = None,
    ) -> LaserScan:
        """A full noisy scan from ``body_pose`` on ``caster``'s grid plus ``circles``."""
        return self.measure(self._true_ranges(caster, body_pose, circles, self._buf), stamp)
