"""The surface likelihood field: segments between neighbouring hits, and the heading lock
of a field of bare hits during a turn on the spot."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import Pose2D
from cleanbot.core.types import LaserScan
from cleanbot.robot.model import LidarSpec
from cleanbot.slam.mapper import Mapper, MapperParams
from cleanbot.slam.scan_matching import (
    LikelihoodGrid,
    ScanMatcher,
    ScanMatcherParams,
    crop_surface,
    scan_surface,
    scan_to_points,
)

from .synthetic import cast_scan, room_segments

SPOT = np.array([2.6, 2.1, 0.0])


def _world(pose, pts):
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.column_stack([pose[0] + c * pts[:, 0] - s * pts[:, 1],
                            pose[1] + s * pts[:, 0] + c * pts[:, 1]])


def test_scan_surface_links_neighbours_on_one_wall_only():
    # beams 0-2 on a wall 1 m away, beam 3 far behind (a jump), beam 4 missing, 5-6 close
    r = np.array([1.0, 1.0, 1.0, 2.5, np.inf, 1.0, 1.0])
    scan = LaserScan(r, 0.0, math.radians(1.0), 0.1, 5.0)
    pts, links = scan_surface(scan, 5.0)
    assert len(pts) == 6
    assert links.tolist() == [True, True, False, False, True, False]
    assert np.allclose(pts, scan_to_points(scan, 5.0))


def test_scan_surface_closes_a_full_circle_with_a_copy_of_the_first_point():
    scan = cast_scan(room_segments(), SPOT)
    pts, links = scan_surface(scan, 3.5)
    n = len(scan_to_points(scan, 3.5))
    assert len(pts) == n + 1 and np.array_equal(pts[-1], pts[0])
    assert links[-2] and not links[-1]
    # a room seen from inside is one closed outline, broken only at depth jumps
    assert links.mean() > 0.9


def test_crop_surface_keeps_only_links_between_kept_neighbours():
    pts = np.arange(12.0).reshape(6, 2)
    links = np.array([True, True, True, False, True, True])
    keep = np.array([True, True, False, True, True, True])
    p, lk = crop_surface(pts, links, keep)
    assert np.array_equal(p, pts[keep])
    assert lk.tolist() == [True, False, False, True, False]


def test_links_must_match_the_points():
    with pytest.raises(ConfigError):
        LikelihoodGrid.from_points(np.zeros((3, 2)), 0.05, 0.02, links=np.ones(2, bool))


@settings(max_examples=25, deadline=None, derandomize=True)
@given(t=st.floats(0.0, 1.0), off=st.floats(-0.1, 0.1))
def test_segment_field_is_the_gaussian_of_the_distance_to_the_segment(t, off):
    a, b = np.array([0.31, 0.52]), np.array([0.47, 0.61])
    g = LikelihoodGrid.from_points(np.array([a, b]), 0.01, 0.02, margin=0.1,
                                   links=np.array([True, False]))
    e = (b - a) / np.linalg.norm(b - a)
    q = a + t * (b - a) + off * np.array([-e[1], e[0]])
    want = math.exp(-off * off / (2 * 0.02**2))
    # cell-centre samples, interpolated: exact to a percent of the peak
    assert g.score(np.zeros(3), q[None, :]) == pytest.approx(want, abs=0.02)


def test_segment_field_without_links_is_the_point_field():
    rng = np.random.default_rng(3)
    pts = rng.uniform(0.0, 2.0, (40, 2))
    a = LikelihoodGrid.from_points(pts, 0.025, 0.02, margin=0.2)
    b = LikelihoodGrid.from_points(pts, 0.025, 0.02, margin=0.2, links=np.zeros(40, bool))
    assert a.data.shape == b.data.shape
    assert np.array_equal(a.data, b.data)


def _spin_match(surface: bool, turn_deg: float, seed_err_deg: float) -> float:
    """Heading error (deg) of a scan taken from the spot of a reference scan, turned by
    ``turn_deg``, matched against that scan's field from a seed off by ``seed_err_deg``."""
    ref = cast_scan(room_segments(), SPOT)
    if surface:
        p, lk = scan_surface(ref, 3.5)
        grid = LikelihoodGrid.from_points(_world(SPOT, p), 0.025, 0.02, margin=0.6, links=lk)
    else:
        grid = LikelihoodGrid.from_points(_world(SPOT, scan_to_points(ref, 3.5)), 0.025, 0.02,
                                          margin=0.6)
    true = SPOT + np.array([0.0, 0.0, math.radians(turn_deg)])
    pts = scan_to_points(cast_scan(room_segments(), true), 3.5)
    seed = true + np.array([0.0, 0.0, math.radians(seed_err_deg)])
    m = ScanMatcher(ScanMatcherParams(linear_window=0.05, angular_window=math.radians(2.0)))
    res = m.match(grid, pts, seed)
    return math.degrees(math.remainder(res.pose[2] - true[2], 2 * math.pi))


@pytest.mark.parametrize(("turn", "seed_err"), [(18.4, 0.8), (37.3, -0.7), (123.6, 0.2),
                                               (200.9, 0.8)])
def test_turned_scan_from_the_same_spot_finds_its_heading_on_the_surface_field(turn, seed_err):
    # the beams of the turned scan fall between those of the reference (0.3° to 0.6°
    # off); on the surface field the match finds the true heading
    assert abs(_spin_match(True, turn, seed_err)) < 0.1


@pytest.mark.parametrize("turn", [18.4, 37.3, 123.6])
def test_field_of_bare_hits_locks_the_heading_onto_the_old_beams(turn):
    # the defect the surface field removes: on a field sharper than the beam spacing the
    # turned scan lands where its beams coincide with the reference's, 0.3° to 0.4° off
    assert abs(_spin_match(False, turn, 0.8)) > 0.25


def _turn_on_the_spot(surface: bool) -> list[float]:
    """Node heading errors (deg) of the lidar preset over a turn and a half on the spot,
    noisy ranges, odometry heading off by a random walk of 0.3° per scan."""
    rng = np.random.default_rng(7)
    spec = LidarSpec(frame="laser", pose=Pose2D(), height=0.1, n_beams=360, angle_min=0.0,
                     angle_max=2 * math.pi, range_min=0.12, range_max=3.5, noise_std=0.01,
                     range_resolution=0.0, rate_hz=5.0)
    mapper = Mapper(MapperParams.for_lidar(spec, loop_closure=False, surface_field=surface))
    errs = []
    odom_err = 0.0
    for k in range(60):
        th = math.radians(9.17 * k)
        odom_err += rng.normal(0.0, math.radians(0.3))
        scan = cast_scan(room_segments(), SPOT + np.array([0.0, 0.0, th]), noise=0.01, rng=rng)
        res = mapper.update(scan, np.array([SPOT[0], SPOT[1], th + odom_err]), 0.2 * k)
        if res.node_added:
            errs.append(math.degrees(math.remainder(res.pose.theta - th, 2 * math.pi)))
    return errs


def test_mapper_turning_on_the_spot_keeps_its_heading():
    errs = np.abs(_turn_on_the_spot(True))
    assert len(errs) >= 25
    assert errs.mean() < 0.06 and errs.max() < 0.2
    # the field of bare hits lets the heading wander by a good part of the beam spacing
    bare = np.abs(_turn_on_the_spot(False))
    assert bare.mean() > 0.25 and bare.mean() > 4.0 * errs.mean()
