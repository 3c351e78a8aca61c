"""Wall alignment: signed face distances pinned on a tiny grid, known offsets recovered."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import Pose2D
from cleanbot.core.types import LaserScan
from cleanbot.localization.wall_align import (
    WallAligner,
    WallAlignParams,
    _signed_face_distance,
)
from cleanbot.maps.grid import OccupancyGrid

RES = 0.05
# a room whose inner faces are x = 0.5, x = 3.5, y = 0.5, y = 2.5 (cell borders)
X0, X1, Y0, Y1 = 0.5, 3.5, 0.5, 2.5


def room(extra=()):
    data = np.full((60, 80), 100, np.int8)
    data[int(Y0 / RES):int(Y1 / RES), int(X0 / RES):int(X1 / RES)] = 0
    for r, c in extra:
        data[r, c] = 100
    return OccupancyGrid(data, RES)


def scan_from(pose: Pose2D, n=360, blob=None, walls=(True, True, True, True)) -> LaserScan:
    """Exact ranges to the room's faces (and to a disc ``blob`` = (x, y, r)) from ``pose``."""
    a = -math.pi + 2 * math.pi * np.arange(n) / n
    dx, dy = np.cos(pose.theta + a), np.sin(pose.theta + a)
    big = 1e9
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        cand = [
            np.where(dx < 0, (X0 - pose.x) / dx, big) if walls[0] else np.full(n, big),
            np.where(dx > 0, (X1 - pose.x) / dx, big) if walls[1] else np.full(n, big),
            np.where(dy < 0, (Y0 - pose.y) / dy, big) if walls[2] else np.full(n, big),
            np.where(dy > 0, (Y1 - pose.y) / dy, big) if walls[3] else np.full(n, big),
        ]
    r = np.min(np.vstack(cand), axis=0)
    if blob is not None:
        bx, by, br = blob
        ox, oy = pose.x - bx, pose.y - by
        b = ox * dx + oy * dy
        disc = b * b - (ox * ox + oy * oy - br * br)
        hit = np.where(disc >= 0, -b - np.sqrt(np.maximum(disc, 0)), big)
        r = np.where((hit > 0) & (hit < r), hit, r)
    r = np.where(r < 8.0, r, np.inf)
    return LaserScan(ranges=r, angle_min=-math.pi, angle_increment=2 * math.pi / n,
                     range_min=0.05, range_max=8.0)


def test_signed_face_distance_pinned():
    occ = np.zeros((5, 5), bool)
    occ[2, 2] = True  # the square [2, 3] x [2, 3] (res 1)
    d, gx, gy, ok = _signed_face_distance(occ, 1.0, 0.0, 0.0, 0.5, 2.5, 3)
    assert ok and d == pytest.approx(1.5) and (gx, gy) == (-1.0, 0.0)
    d, gx, gy, ok = _signed_face_distance(occ, 1.0, 0.0, 0.0, 4.0, 4.0, 3)
    assert ok and d == pytest.approx(math.sqrt(2.0))
    assert (gx, gy) == pytest.approx((math.sqrt(0.5), math.sqrt(0.5)))
    # inside: negative, and the gradient points out through the nearest face
    d, gx, gy, ok = _signed_face_distance(occ, 1.0, 0.0, 0.0, 2.2, 2.5, 3)
    assert ok and d == pytest.approx(-0.2) and (gx, gy) == pytest.approx((-1.0, 0.0))
    # on a face: distance 0, the face's outward normal (into the free cell)
    d, gx, gy, ok = _signed_face_distance(occ, 1.0, 0.0, 0.0, 2.4, 2.0, 3)
    assert ok and d == 0.0 and (gx, gy) == (0.0, -1.0)
    # nothing within the search window
    assert not _signed_face_distance(occ, 1.0, 0.0, 0.0, 0.2, 0.2, 1)[3]


@settings(max_examples=25, deadline=None)
@given(dx=st.floats(-0.03, 0.03), dy=st.floats(-0.03, 0.03), th=st.floats(-math.pi, math.pi))
def test_recovers_a_known_offset_in_a_corner(dx, dy, th):
    true = Pose2D(0.8, 0.75, th)
    est = Pose2D(true.x + dx, true.y + dy, th)
    tx, ty, used = WallAligner(room()).shift(scan_from(true), est, est)
    assert used >= 50
    assert tx == pytest.approx(-dx, abs=2e-3) and ty == pytest.approx(-dy, abs=2e-3)


def test_one_wall_fixes_only_its_normal():
    true = Pose2D(2.0, 0.75, 0.3)
    est = Pose2D(2.02, 0.77, 0.3)
    # only the south wall within reach (the others are out of the scan)
    scan = scan_from(true, walls=(False, False, True, False))
    tx, ty, _ = WallAligner(room()).shift(scan, est, est)
    assert ty == pytest.approx(-0.02, abs=2e-3)
    assert abs(tx) < 1e-3  # nothing says where along the wall: held at zero


def test_a_person_next_to_the_robot_is_left_out():
    true = Pose2D(0.8, 0.75, 0.0)
    est = Pose2D(0.815, 0.74, 0.0)
    scan = scan_from(true, blob=(1.2, 1.0, 0.12))  # not on the map
    tx, ty, _ = WallAligner(room()).shift(scan, est, est)
    assert tx == pytest.approx(-0.015, abs=2e-3) and ty == pytest.approx(0.01, abs=2e-3)


@settings(max_examples=25, deadline=None)
@given(dx=st.floats(-0.06, 0.06), dy=st.floats(-0.06, 0.06), dth=st.floats(-0.04, 0.04),
       th=st.floats(-math.pi, math.pi))
def test_the_pose_stage_recovers_heading_and_position_from_the_whole_room(dx, dy, dth, th):
    # a person stands by; the estimate is off by up to 8.5 cm and 2.3 degrees
    true = Pose2D(1.3, 1.1, th)
    est = Pose2D(true.x + dx, true.y + dy, th + dth)
    scan = scan_from(true, blob=(1.9, 1.6, 0.15))
    fixed, used = WallAligner(room()).correct(scan, est, est)
    assert used >= 200
    assert fixed.x == pytest.approx(true.x, abs=2e-3)
    assert fixed.y == pytest.approx(true.y, abs=2e-3)
    assert abs(math.remainder(fixed.theta - true.theta, 2 * math.pi)) < 2e-3


def test_the_pose_stage_leaves_an_estimate_it_cannot_fix_alone():
    true = Pose2D(1.3, 1.1, 0.2)
    far = Pose2D(1.6, 1.1, 0.2)  # 30 cm off: beyond max_pose_shift
    assert WallAligner(room()).correct(scan_from(true), far, far)[0] == far
    off = WallAligner(room(), WallAlignParams(pose_reach=0.0))
    assert off.correct(scan_from(true), far, far)[0] == far  # stage switched off
    with pytest.raises(ConfigError):
        WallAlignParams(pose_inliers=(0.1, 0.0))


def test_no_correction_without_walls_in_reach_or_when_too_large():
    centre = Pose2D(2.0, 1.5, 0.0)  # 1 m from every wall: nothing within 0.8 m
    assert WallAligner(room()).shift(scan_from(centre), centre, centre)[:2] == (0.0, 0.0)
    true = Pose2D(0.8, 0.75, 0.0)
    far = Pose2D(0.845, 0.795, 0.0)  # 6.4 cm off: beyond max_shift, not trusted
    assert WallAligner(room()).shift(scan_from(true), far, far)[:2] == (0.0, 0.0)
    with pytest.raises(ConfigError):
        WallAlignParams(reach=0.0)
