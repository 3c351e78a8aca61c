"""Local wall alignment: the translation that puts the walls the lidar sees next to the
robot onto the map's wall faces.

A localizer's estimate is good to a centimetre or two against the map as a whole, and a
SLAM map draws each wall face somewhere inside the cells its hits fell in. Neither
matters for going from room to room; both matter for a cleaning pass that has to run a
few millimetres from the walls. :class:`WallAligner` takes one scan and the estimated
pose, and finds by Gauss–Newton the translation ``t`` that minimises the squared signed
distances of the scan's nearby end points (within ``reach`` of the robot) to the faces of
the map's occupied cells (negative inside them), with a weak prior that keeps ``t`` at
zero along directions no wall constrains (a straight wall fixes only its normal).
Readings farther than ``inlier`` from any face (a person, a chair moved) are left out.

Applied to the estimate, ``t`` makes the map's faces sit where the lidar sees the walls
relative to the robot, so that clearances measured on the map are true clearances
(:class:`~cleanbot.mission.pose_sources.WallAlignedPose` wraps a pose source with it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import Pose2D, transform_points
from cleanbot.maps.distance import nearest_square

__all__ = ["WallAlignParams", "WallAligner"]


@dataclass(frozen=True, kw_only=True)
class WallAlignParams:
    reach: float = 0.8  # m: scan end points this near the robot are used
    inlier: float = 0.05  # m: points farther than this from a face are ignored
    prior: float = 4.0  # weight (in points) holding the translation at zero
    max_shift: float = 0.06  # m: a larger solution is not trusted (no correction)
    min_points: int = 12  # fewer inliers: no correction
    iterations: int = 5

    def __post_init__(self) -> None:
        if not (self.reach > 0 and self.inlier > 0 and self.prior > 0 and self.max_shift > 0):
            raise ConfigError("wall alignment reach, inlier, prior and max_shift must be > 0")
        if self.min_points < 2 or self.iterations < 1:
            raise ConfigError("wall alignment needs min_points >= 2 and iterations >= 1")


@njit(cache=True)
def _signed_face_distance(occ, res, ox, oy, x, y, max_d):
    """Signed distance (m) from (x, y) to the nearest face of an occupied cell of ``occ``
    (1: occupied; negative inside one) and its gradient; ``found`` is False when no face
    lies nearer than ``max_d`` m."""
    fc = (x - ox) / res
    fr = (y - oy) / res
    c0 = int(math.floor(fc))
    r0 = int(math.floor(fr))
    h, w = occ.shape
    inside = 0 <= r0 < h and 0 <= c0 < w and occ[r0, c0] == 1
    # outside: the nearest occupied square; inside: the nearest free one
    best2, bx, by, found = nearest_square(occ, 0 if inside else 1, res, ox, oy, x, y, max_d)
    if not found:
        return 0.0, 0.0, 0.0, False
    d = math.sqrt(best2)
    if d > 1e-9:
        # away from that square
        gx = (fc - bx) / d
        gy = (fr - by) / d
    else:
        # right on a face of the point's own cell: its normal, away from the other side
        ax = (c0 + 0.5) - fc
        ay = (r0 + 0.5) - fr
        gx = math.copysign(1.0, ax) if abs(ax) >= abs(ay) else 0.0
        gy = 0.0 if abs(ax) >= abs(ay) else math.copysign(1.0, ay)
    if inside:
        return -d * res, -gx, -gy, True
    return d * res, gx, gy, True


@njit(cache=True)
def _align(occ, res, ox, oy, px, py, inlier, prior, iterations):
    """Gauss–Newton for the translation of the points (px, py); returns (tx, ty, inliers)."""
    tx = 0.0
    ty = 0.0
    used = 0
    for _it in range(iterations):
        hxx = prior
        hxy = 0.0
        hyy = prior
        bx = prior * tx
        by = prior * ty
        used = 0
        for i in range(px.shape[0]):
            e, gx, gy, ok = _signed_face_distance(occ, res, ox, oy, px[i] + tx, py[i] + ty,
                                                  inlier)
            if not ok:
                continue  # no face within ``inlier``: an outlier
            used += 1
            hxx += gx * gx
            hxy += gx * gy
            hyy += gy * gy
            bx += gx * e
            by += gy * e
        det = hxx * hyy - hxy * hxy
        if det <= 1e-12:
            break
        dx = -(hyy * bx - hxy * by) / det
        dy = -(hxx * by - hxy * bx) / det
        tx += dx
        ty += dy
        if dx * dx + dy * dy < 1e-10:
            break
    return tx, ty, used


class WallAligner:
    """Finds the wall-alignment translation of a scan on ``grid`` (see the module)."""

    def __init__(self, grid, params: WallAlignParams | None = None) -> None:
        self.params = params or WallAlignParams()
        self._occ = np.ascontiguousarray(grid.occupied_mask(), dtype=np.uint8)
        self._res = float(grid.resolution)
        self._ox = float(grid.origin.x)
        self._oy = float(grid.origin.y)

    def shift(self, scan, sensor_pose: Pose2D, centre: Pose2D) -> tuple[float, float, int]:
        """``(tx, ty, inliers)``: the map-frame translation for the scan taken from
        ``sensor_pose`` (the lidar's estimated pose) by a robot at ``centre``; ``(0, 0,
        inliers)`` when too few points see a wall or the solution is not trusted."""
        p = self.params
        pts = scan.points()
        if len(pts) == 0:
            return 0.0, 0.0, 0
        world = transform_points(sensor_pose, pts)
        x, y = world[:, 0], world[:, 1]
        near = np.hypot(x - centre.x, y - centre.y) <= p.reach
        if int(near.sum()) < p.min_points:
            return 0.0, 0.0, int(near.sum())
        tx, ty, used = _align(self._occ, self._res, self._ox, self._oy,
                              np.ascontiguousarray(x[near]), np.ascontiguousarray(y[near]),
                              p.inlier, p.prior, p.iterations)
        if used < p.min_points or math.hypot(tx, ty) > p.max_shift:
            return 0.0, 0.0, used
        return tx, ty, used
