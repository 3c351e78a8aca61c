"""Scan matching: exact branch-and-bound, offset recovery on synthetic rooms, motion filter."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cleanbot.core.errors import ConfigError
from cleanbot.slam.scan_matching import (
    LikelihoodGrid,
    MotionFilter,
    MotionFilterParams,
    ScanMatcher,
    ScanMatcherParams,
    _branch_and_bound,
    _discretize,
    _score_cells,
    scan_to_points,
)

from .synthetic import cast_scan, room_segments


def world_points(scan, pose):
    pts = scan_to_points(scan, 10.0)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.column_stack([pose[0] + c * pts[:, 0] - s * pts[:, 1],
                            pose[1] + s * pts[:, 0] + c * pts[:, 1]])


REF_POSE = np.array([2.5, 2.0, 0.3])


@pytest.fixture(scope="module")
def room_grid():
    rng = np.random.default_rng(1)
    scan = cast_scan(room_segments(), REF_POSE, noise=0.005, rng=rng)
    return LikelihoodGrid.from_points(world_points(scan, REF_POSE), 0.05, 0.05, margin=1.0)


def test_likelihood_grid_peaks_on_the_points():
    g = LikelihoodGrid.from_points(np.array([[0.025, 0.025]]), 0.05, 0.05, margin=0.0)
    r, c = np.unravel_index(np.argmax(g.data), g.shape)
    assert g.data[r, c] == pytest.approx(1.0, abs=1e-6)
    x = g.origin_x + (c + 0.5) * g.resolution
    y = g.origin_y + (r + 0.5) * g.resolution
    assert (x, y) == pytest.approx((0.025, 0.025))
    assert g.score(np.zeros(3), np.array([[0.025, 0.025]])) == pytest.approx(1.0, abs=1e-3)


def test_pyramid_bounds_every_block():
    rng = np.random.default_rng(0)
    g = LikelihoodGrid(rng.random((13, 11)).astype(np.float32), 0.0, 0.0, 0.1)
    lv = g.levels(4)
    for h in range(4):
        s = 1 << h
        for r in range(13):
            for c in range(11):
                assert lv[h, r, c] == g.data[r : r + s, c : c + s].max()


@settings(max_examples=15, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000))
def test_branch_and_bound_equals_exhaustive_search(seed):
    rng = np.random.default_rng(seed)
    data = (rng.random((40, 40)) ** 4).astype(np.float32)
    g = LikelihoodGrid(data, 0.0, 0.0, 0.1)
    pts = rng.uniform(-1.0, 1.0, (25, 2))
    thetas = np.array([-0.1, 0.0, 0.07])
    cx, cy = _discretize(pts[:, 0], pts[:, 1], 2.0, 2.0, thetas, 0.0, 0.0, 0.1)
    w = 5
    best = max(
        (_score_cells(data, cx[a], cy[a], dx, dy), a, dx, dy)
        for a in range(3) for dx in range(-w, w + 1) for dy in range(-w, w + 1)
    )
    top = 3
    s, a, dx, dy = _branch_and_bound(g.levels(top + 1), top, cx, cy, w, w, 0.0)
    assert s == pytest.approx(best[0], rel=1e-9)
    assert _score_cells(data, cx[a], cy[a], dx, dy) == pytest.approx(best[0], rel=1e-9)


@settings(max_examples=12, deadline=None, derandomize=True)
@given(
    dx=st.floats(-0.25, 0.25), dy=st.floats(-0.25, 0.25), dth=st.floats(-0.2, 0.2),
    seed=st.integers(0, 1000),
)
def test_matcher_recovers_a_known_offset(room_grid, dx, dy, dth, seed):
    true = REF_POSE + np.array([dx, dy, dth])
    rng = np.random.default_rng(seed)
    scan = cast_scan(room_segments(), true, noise=0.01, rng=rng)
    m = ScanMatcher(ScanMatcherParams(linear_window=0.3, angular_window=0.25))
    res = m.match(room_grid, scan_to_points(scan, 3.5), REF_POSE)
    assert res.success
    assert np.hypot(*(res.pose[:2] - true[:2])) < 0.02
    assert abs(res.pose[2] - true[2]) < math.radians(0.6)
    assert res.score > 0.6
    assert np.all(np.linalg.eigvalsh(res.covariance) > 0)


def test_matcher_reports_failure_below_min_score(room_grid):
    m = ScanMatcher(ScanMatcherParams(min_score=0.9))
    pts = np.random.default_rng(0).uniform(-3, 3, (50, 2))
    res = m.match(room_grid, pts, REF_POSE)
    assert not res.success and res.search_score < 0


def test_prior_decides_along_a_corridor():
    # two parallel walls: x is unobservable, the prior keeps it at the seed
    xs = np.arange(-3.0, 3.0, 0.02)
    walls = np.concatenate([np.column_stack([xs, xs * 0 + 1.0]),
                            np.column_stack([xs, xs * 0 - 1.0])])
    g = LikelihoodGrid.from_points(walls, 0.05, 0.05, margin=1.0)
    scan_pts = walls[(walls[:, 0] > -2) & (walls[:, 0] < 2)] - np.array([0.0, 0.04])
    m = ScanMatcher(ScanMatcherParams(linear_window=0.3, angular_window=0.1))
    info = np.diag([400.0, 400.0, 3000.0])
    res = m.match(g, scan_pts, np.array([0.1, 0.0, 0.0]), prior_information=info)
    assert res.pose[0] == pytest.approx(0.1, abs=0.03)
    assert res.pose[1] == pytest.approx(0.04, abs=0.01)
    # the covariance along the corridor is the prior's, across it much smaller
    assert res.covariance[0, 0] > 50 * res.covariance[1, 1]


def test_motion_filter():
    f = MotionFilter(MotionFilterParams(min_translation=0.2, min_rotation=0.1, max_time=5.0))
    assert f.accept(np.zeros(3), 0.0)
    assert not f.accept(np.array([0.1, 0.0, 0.05]), 1.0)
    assert f.accept(np.array([0.21, 0.0, 0.0]), 2.0)
    assert not f.accept(np.array([0.21, 0.0, 0.09]), 3.0)
    assert f.accept(np.array([0.21, 0.0, -0.2]), 3.5)
    assert f.accept(np.array([0.21, 0.0, -0.2]), 9.0)  # time


def test_params_validation():
    with pytest.raises(ConfigError):
        ScanMatcherParams(linear_window=-1.0)
    with pytest.raises(ConfigError):
        ScanMatcherParams(min_score=1.0)
    with pytest.raises(ConfigError):
        MotionFilterParams(min_translation=-0.1)


def _objective(grid, pts, x, mu, om, point_sigma):
    d = np.asarray(x, float) - mu
    d[2] = (d[2] + math.pi) % (2 * math.pi) - math.pi
    c, s = math.cos(x[2]), math.sin(x[2])
    u = (x[0] + c * pts[:, 0] - s * pts[:, 1] - grid.origin_x) / grid.resolution - 0.5
    v = (x[1] + s * pts[:, 0] + c * pts[:, 1] - grid.origin_y) / grid.resolution - 0.5
    from cleanbot.slam.scan_matching import _bicubic

    like = np.array([_bicubic(grid.data, a, b)[0] for a, b in zip(u, v, strict=True)])
    return float(((1.0 - like) ** 2).sum() / point_sigma**2 + d @ om @ d)


@settings(max_examples=15, deadline=None, derandomize=True)
@given(dx=st.floats(-0.06, 0.06), dy=st.floats(-0.06, 0.06), dth=st.floats(-0.04, 0.04))
def test_refinement_lowers_the_objective_and_returns_its_value(room_grid, dx, dy, dth):
    rng = np.random.default_rng(5)
    scan = cast_scan(room_segments(), REF_POSE, noise=0.005, rng=rng)
    pts = scan_to_points(scan, 10.0)
    m = ScanMatcher()
    start = REF_POSE + np.array([dx, dy, dth])
    om = np.diag([100.0, 100.0, 400.0])
    x, score, hm, cost = m._refine(room_grid, pts, start, start, om)
    sigma = m.params.point_sigma
    assert cost == pytest.approx(_objective(room_grid, pts, x, start, om, sigma), rel=1e-9)
    assert cost <= _objective(room_grid, pts, start, start, om, sigma) + 1e-12
    assert np.hypot(*(x[:2] - REF_POSE[:2])) < 0.02 and abs(x[2] - REF_POSE[2]) < 0.01
    assert score == pytest.approx(room_grid.score(x, pts), rel=1e-9)
    assert np.allclose(hm, hm.T) and np.all(np.linalg.eigvalsh(hm) > 0)


def test_refinement_with_a_dominant_prior_stays_at_its_mean(room_grid):
    pts = scan_to_points(cast_scan(room_segments(), REF_POSE, noise=0.0,
                                   rng=np.random.default_rng(0)), 10.0)
    mu = REF_POSE + np.array([0.05, -0.04, 0.02])
    x, _, _ = ScanMatcher().refine(room_grid, pts, REF_POSE, prior_mean=mu,
                                   prior_information=np.eye(3) * 1e12)
    assert np.allclose(x, mu, atol=1e-5)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.sampled_from([0.0, 0.5, 1.0, 2.5, -1.0, 7.25]) | st.floats(-10, 10),
                max_size=70))
def test_the_search_orders_its_candidates_as_a_stable_sort(values):
    from cleanbot.slam.scan_matching import _ascending

    v = np.array(values, dtype=np.float64)
    np.testing.assert_array_equal(_ascending(v), np.argsort(v, kind="stable"))
