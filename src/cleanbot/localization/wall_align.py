"""Local wall alignment: the correction that puts the walls the lidar sees onto the map's
wall faces.

A localizer's estimate is good to a centimetre or two against the map as a whole, and a
SLAM map draws each wall face somewhere inside the cells its hits fell in. Neither
matters for going from room to room; both matter for a cleaning pass that has to run a
few millimetres from the walls. :class:`WallAligner` takes one scan and the estimated
pose and corrects the pose in two stages, both by Gauss–Newton on the signed distances
of scan end points to the faces of the map's occupied cells (negative inside them):

1. :meth:`WallAligner.correct`, the pose stage: heading and position from all end points
   within ``pose_reach`` (the walls of the whole room), with inlier radii that shrink from
   run to run (``pose_inliers``), so that an estimate some centimetres and a degree or two
   off is pulled in before the narrow radius judges the fit — a heading error alone moves
   the points of a wall a metre away by 2 cm per degree.
2. :meth:`WallAligner.shift`: the translation ``t`` from the end points near the robot
   (within ``reach``), with a weak prior that keeps ``t`` at zero along directions no
   wall constrains (a straight wall fixes only its normal).

Readings farther than the inlier radius from any face (a person, a chair moved) are left
out. Applied to the estimate, the correction makes the map's faces sit where the lidar
sees the walls relative to the robot, so that clearances measured on the map are true
clearances (:class:`~cleanbot.mission.pose_sources.WallAlignedPose` wraps a pose source
with it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import Pose2D, transform_points
from cleanbot.core.linalg import solve_sym3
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
    # the pose stage before it: heading and position from all end points within
    # ``pose_reach``, with inlier radii shrinking from the first to the last (0: no stage)
    pose_reach: float = 3.5
    pose_inliers: tuple[float, ...] = (0.15, 0.08, 0.04)
    pose_prior: float = 1.0  # weight (in points) holding the pose at the estimate
    max_pose_shift: float = 0.2  # m: a larger solution is not trusted (no correction)
    max_rotation: float = 0.06  # rad: likewise
    min_pose_points: int = 60

    def __post_init__(self) -> None:
        if not (self.reach > 0 and self.inlier > 0 and self.prior > 0 and self.max_shift > 0):
            raise ConfigError("wall alignment reach, inlier, prior and max_shift must be > 0")
        if self.min_points < 2 or self.iterations < 1:
            raise ConfigError("wall alignment needs min_points >= 2 and iterations >= 1")
        if not (self.pose_reach >= 0 and self.pose_prior > 0 and self.max_pose_shift > 0
                and self.max_rotation > 0 and self.min_pose_points >= 3
                and all(r > 0 for r in self.pose_inliers)):
            raise ConfigError("wall alignment pose stage: reach >= 0, prior, limits and "
                              "inlier radii > 0, min_pose_points >= 3")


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


@njit(cache=True)
def _align_pose(occ, res, ox, oy, px, py, cx, cy, inliers, prior, iterations):
    """Gauss–Newton for the rigid motion (rotation ``th`` about (cx, cy), then translation)
    of the points (px, py), one run per inlier radius, each from the last one's solution;
    returns (tx, ty, th, inliers of the last run)."""
    tx = 0.0
    ty = 0.0
    th = 0.0
    used = 0
    h = np.empty((3, 3))
    b = np.empty(3)
    step = np.empty(3)
    for radius in inliers:
        for _it in range(iterations):
            c = math.cos(th)
            s = math.sin(th)
            for i in range(3):
                for j in range(3):
                    h[i, j] = prior if i == j else 0.0
            b[0] = prior * tx
            b[1] = prior * ty
            b[2] = prior * th
            used = 0
            for i in range(px.shape[0]):
                dx = px[i] - cx
                dy = py[i] - cy
                rx = c * dx - s * dy
                ry = s * dx + c * dy
                e, gx, gy, ok = _signed_face_distance(occ, res, ox, oy, cx + rx + tx,
                                                      cy + ry + ty, radius)
                if not ok:
                    continue
                used += 1
                gt = gx * (-ry) + gy * rx  # d e / d th
                j0, j1, j2 = gx, gy, gt
                h[0, 0] += j0 * j0
                h[0, 1] += j0 * j1
                h[0, 2] += j0 * j2
                h[1, 1] += j1 * j1
                h[1, 2] += j1 * j2
                h[2, 2] += j2 * j2
                b[0] += j0 * e
                b[1] += j1 * e
                b[2] += j2 * e
            if solve_sym3(h, b, step) == 0.0:
                return tx, ty, th, 0
            tx -= step[0]
            ty -= step[1]
            th -= step[2]
            if step[0] * step[0] + step[1] * step[1] < 1e-8 and abs(step[2]) < 1e-4:
                break  # settled to a tenth of a millimetre
    return tx, ty, th, used


class WallAligner:
    """Finds the wall-alignment correction of a scan on ``grid`` (see the module)."""

    def __init__(self, grid, params: WallAlignParams | None = None) -> None:
        self.params = params or WallAlignParams()
        self._occ = np.ascontiguousarray(grid.occupied_mask(), dtype=np.uint8)
        self._res = float(grid.resolution)
        self._ox = float(grid.origin.x)
        self._oy = float(grid.origin.y)

    def correct(self, scan, sensor_pose: Pose2D, centre: Pose2D) -> tuple[Pose2D, int]:
        """The pose stage: the robot pose ``centre`` (with ``sensor_pose``, the lidar's
        pose on it) corrected so that all the scan's end points within ``pose_reach`` lie
        on the map's faces — heading and position, from the walls of the whole room — and
        the number of inliers; ``centre`` unchanged when too few points fit or the
        correction exceeds its limits (the estimate is off by more than this stage is
        meant to fix)."""
        p = self.params
        pts = scan.points()
        if p.pose_reach <= 0 or len(pts) == 0 or not p.pose_inliers:
            return centre, 0
        world = transform_points(sensor_pose, pts)
        x, y = world[:, 0], world[:, 1]
        near = np.hypot(x - centre.x, y - centre.y) <= p.pose_reach
        if int(near.sum()) < p.min_pose_points:
            return centre, int(near.sum())
        tx, ty, th, used = _align_pose(
            self._occ, self._res, self._ox, self._oy, np.ascontiguousarray(x[near]),
            np.ascontiguousarray(y[near]), float(centre.x), float(centre.y),
            np.asarray(p.pose_inliers, np.float64), p.pose_prior, p.iterations)
        if (used < p.min_pose_points or math.hypot(tx, ty) > p.max_pose_shift
                or abs(th) > p.max_rotation):
            return centre, used
        return Pose2D(centre.x + tx, centre.y + ty, centre.theta + th), used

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
