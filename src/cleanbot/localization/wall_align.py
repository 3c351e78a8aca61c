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
from cleanbot.core.geometry import Pose2D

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
def _signed_face_distance(occ, res, ox, oy, x, y, search):
    """Signed distance (m) from (x, y) to the nearest face of an occupied cell (negative
    inside one) and its gradient; ``found`` is False when no face lies within ``search``
    cells."""
    fc = (x - ox) / res
    fr = (y - oy) / res
    c0 = int(math.floor(fc))
    r0 = int(math.floor(fr))
    h, w = occ.shape
    inside = 0 <= r0 < h and 0 <= c0 < w and occ[r0, c0]
    best2 = 1e18
    bx = 0.0
    by = 0.0
    br = 0
    bc = 0
    for r in range(max(0, r0 - search), min(h, r0 + search + 1)):
        dy = max(r - fr, 0.0, fr - (r + 1))
        if dy * dy >= best2:
            continue
        for c in range(max(0, c0 - search), min(w, c0 + search + 1)):
            # outside: the nearest occupied square; inside: the nearest free one
            if occ[r, c] == inside:
                continue
            dx = max(c - fc, 0.0, fc - (c + 1))
            d2 = dx * dx + dy * dy
            if d2 < best2:
                best2 = d2
                bx = min(max(fc, c), c + 1.0)
                by = min(max(fr, r), r + 1.0)
                br = r
                bc = c
    if best2 >= 1e17:
        return 0.0, 0.0, 0.0, False
    d = math.sqrt(best2)
    if d > 1e-9:
        # away from that square
        gx = (fc - bx) / d
        gy = (fr - by) / d
    else:
        # right on its face: the face's outward normal
        ax = fc - (bc + 0.5)
        ay = fr - (br + 0.5)
        gx = math.copysign(1.0, ax) if abs(ax) >= abs(ay) else 0.0
        gy = 0.0 if abs(ax) >= abs(ay) else math.copysign(1.0, ay)
    if inside:
        return -d * res, -gx, -gy, True
    return d * res, gx, gy, True


@njit(cache=True)
def _align(occ, res, ox, oy, px, py, inlier, prior, iterations):
    """Gauss–Newton for the translation of the points (px, py); returns (tx, ty, inliers)."""
    search = int(math.ceil(inlier / res)) + 1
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
                                                  search)
            if not ok or abs(e) > inlier:
                continue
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
        self._occ = np.ascontiguousarray(grid.occupied_mask())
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
        c, s = math.cos(sensor_pose.theta), math.sin(sensor_pose.theta)
        x = sensor_pose.x + c * pts[:, 0] - s * pts[:, 1]
        y = sensor_pose.y + s * pts[:, 0] + c * pts[:, 1]
        near = np.hypot(x - centre.x, y - centre.y) <= p.reach
        if int(near.sum()) < p.min_points:
            return 0.0, 0.0, int(near.sum())
        tx, ty, used = _align(self._occ, self._res, self._ox, self._oy,
                              np.ascontiguousarray(x[near]), np.ascontiguousarray(y[near]),
                              p.inlier, p.prior, p.iterations)
        if used < p.min_points or math.hypot(tx, ty) > p.max_shift:
            return 0.0, 0.0, used
        return tx, ty, used
