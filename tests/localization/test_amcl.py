"""AMCL: resampling and KLD pins, initial-pose checks, and end-to-end drives in the simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cleanbot.core.errors import CleanbotError, ConfigError
from cleanbot.core.geometry import Pose2D
from cleanbot.core.types import LaserScan
from cleanbot.localization import (
    Amcl,
    AmclParams,
    InitialPoseOccupied,
    InitialPoseOutsideMap,
    LocalizationError,
    SpinToLocalize,
    kld_limit,
    low_variance_resample,
)
from cleanbot.maps.grid import OccupancyGrid


def test_kld_limit_pins():
    # Fox 2003 / Nav2 pf_resample_limit with pf_err 0.05, pf_z 0.99
    assert kld_limit(np.array([0, 1, 2, 3, 50, 500]), 0.05, 0.99).tolist() == [
        0, 0, 20, 37, 588, 5303]
    k = np.arange(1, 400)
    n = kld_limit(k, 0.05, 0.99)
    assert np.all(np.diff(n) > 0)  # more occupied bins need more particles
    assert np.all(kld_limit(k, 0.02, 0.99) >= n)  # a tighter bound needs more


@settings(max_examples=50, derandomize=True, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=30), st.integers(1, 200),
       st.integers(0, 2**31))
def test_low_variance_resampling_counts_are_within_one_of_expected(w, n, seed):
    w = np.asarray(w)
    if w.sum() <= 0:
        w = np.ones_like(w)
    idx = low_variance_resample(w, n, np.random.default_rng(seed))
    counts = np.bincount(idx, minlength=w.size)
    expected = n * w / w.sum()
    assert counts.sum() == n
    assert np.all(np.abs(counts - expected) < 1.0 + 1e-9)
    assert np.all(counts[w == 0] == 0)


@settings(max_examples=40, derandomize=True, deadline=None)
@given(st.floats(-2.0, 1.0), st.integers(0, 2**31))
def test_kld_count_is_the_first_sample_count_that_covers_its_bins(log_spread, seed):
    from cleanbot.localization.amcl import _kld_stop

    rng = np.random.default_rng(seed)
    s = 10.0**log_spread
    parts = np.column_stack([rng.normal(3, s, 600), rng.normal(-2, s, 600),
                             rng.uniform(-math.pi, math.pi, 600) * min(1.0, s)])
    n = _kld_stop(parts, np.arange(600), 0.5, math.radians(10), 0.05, 0.99, 50, 600)
    k = np.array([len({(math.floor(x / 0.5), math.floor(y / 0.5),
                        math.floor((t + math.pi) / math.radians(10)))
                       for x, y, t in parts[:i].tolist()}) for i in range(1, 601)])
    need = np.maximum(kld_limit(k, 0.05, 0.99), 50)
    ok = np.flatnonzero(np.arange(1, 601) >= need)
    assert n == (ok[0] + 1 if ok.size else 600)


@settings(max_examples=40, derandomize=True, deadline=None)
@given(st.integers(0, 2**31))
def test_kld_count_reads_the_particles_in_the_given_order(seed):
    from cleanbot.localization.amcl import _kld_stop

    rng = np.random.default_rng(seed)
    parts = rng.normal(0.0, 0.6, (300, 3))
    order = rng.permutation(300)
    args = (0.5, math.radians(10), 0.05, 0.99, 20, 300)
    assert _kld_stop(parts, order, *args) == _kld_stop(parts[order], np.arange(300), *args)


def test_the_cluster_mean_is_that_of_the_heaviest_bin_and_its_neighbours():
    from cleanbot.localization.amcl import cluster_mean

    # three particles near (1.1, 1.1, 0.1) in one bin, two heavier ones 3 m off in another
    parts = np.array([[1.1, 1.1, 0.1], [1.2, 1.1, 0.1], [1.1, 1.3, 0.4],
                      [4.1, 1.1, 0.0], [4.2, 1.1, 0.0]])
    w = np.array([0.15, 0.15, 0.2, 0.2, 0.3])
    x, y, t = cluster_mean(parts, w, 0.5, math.radians(10), 0.5, 0.5)
    # the heaviest bin is the pair's (0.5, against 0.3 and 0.2 in two bins near (1, 1))
    assert (round(x, 6), round(y, 6), round(t, 6)) == (4.16, 1.1, 0.0)
    # a tie goes to the bin with the lower key (the one nearer the origin here)
    w = np.array([0.2, 0.2, 0.2, 0.1, 0.3])
    x, y, _ = cluster_mean(parts, w, 0.5, math.radians(10), 0.5, 0.5)
    assert (round(x, 6), round(y, 6)) == (1.133333, 1.166667)
    w = np.array([0.3, 0.3, 0.2, 0.1, 0.1])
    x, y, t = cluster_mean(parts, w, 0.5, math.radians(10), 0.5, 0.5)
    # the first two share a bin (mass 0.6); the third joins them by distance
    assert (round(x, 6), round(y, 6)) == (1.1375, 1.15)
    assert t == pytest.approx(math.atan2(0.6 * math.sin(0.1) + 0.2 * math.sin(0.4),
                                         0.6 * math.cos(0.1) + 0.2 * math.cos(0.4)))


def _box_map():
    data = np.zeros((40, 60), np.int8)
    data[[0, -1], :] = 100
    data[:, [0, -1]] = 100
    data[10:20, 20:30] = 100
    data[30:, 50:] = -1
    return OccupancyGrid(data, 0.05, Pose2D(1.0, 2.0, 0.0))


def test_initial_pose_outside_the_map_or_in_a_wall_is_a_clear_error():
    amcl = Amcl(_box_map(), rng=np.random.default_rng(0))
    with pytest.raises(InitialPoseOutsideMap, match="outside the map"):
        amcl.set_initial_pose(Pose2D(0.0, 0.0, 0.0))
    with pytest.raises(InitialPoseOccupied, match="occupied"):
        amcl.set_initial_pose(Pose2D(2.2, 2.7, 0.0))  # in the box
    with pytest.raises(InitialPoseOccupied, match="unknown"):
        amcl.set_initial_pose(Pose2D(3.8, 3.9, 0.0))
    with pytest.raises(LocalizationError, match="3x3"):
        amcl.set_initial_pose(Pose2D(1.5, 2.5, 0.0), np.eye(2))
    with pytest.raises(LocalizationError, match="not started"):
        amcl.update(LaserScan(np.ones(4), 0.0, 1.0, 0.1, 3.5), Pose2D(), 0.0)
    assert issubclass(LocalizationError, CleanbotError)


def test_params_are_validated():
    with pytest.raises(ConfigError):
        AmclParams(min_particles=500, max_particles=100)
    with pytest.raises(ConfigError):
        AmclParams(sigma_hit=-0.1)
    with pytest.raises(ConfigError):
        AmclParams(recovery_alpha_fast=2.0)
    with pytest.raises(ConfigError):
        AmclParams(laser_max_beams=10.5)


def test_global_localization_spreads_max_particles_over_free_cells():
    g = _box_map()
    amcl = Amcl(g, AmclParams(max_particles=3000, min_clearance=0.0), rng=np.random.default_rng(2))
    amcl.global_localization()
    p = amcl.particles
    assert p.shape == (3000, 3)
    r, c = g.world_to_cell(p[:, 0], p[:, 1])
    assert g.in_bounds(r, c).all() and (g.data[r, c] == 0).all()
    assert abs(p[:, 2].mean()) < 0.15  # yaw uniform


def test_gated_scans_reuse_the_correction():
    g = _box_map()
    amcl = Amcl(g, rng=np.random.default_rng(0))
    amcl.set_initial_pose(Pose2D(1.6, 2.6, 0.0), np.diag([0.01, 0.01, 0.01]))
    scan = LaserScan(np.full(36, 0.5), 0.0, 2 * math.pi / 36, 0.1, 3.5)
    e1 = amcl.update(scan, Pose2D(0.0, 0.0, 0.0), 0.0)
    assert e1.updated and e1.covariance.shape == (3, 3)
    e2 = amcl.update(scan, Pose2D(0.01, 0.0, 0.0), 0.2)
    assert not e2.updated
    want = e1.map_to_odom @ Pose2D(0.01, 0.0, 0.0)
    assert e2.pose.distance_to(want) < 1e-12 and e2.stamp == 0.2
    e3 = amcl.update(scan, Pose2D(0.5, 0.0, 0.0), 0.4)
    assert e3.updated


def _box_scan(g, pose, n=90):
    from cleanbot.sensors.lidar import raycast

    angles = np.arange(n) * 2 * math.pi / n
    r = raycast(g.data >= 65, g.resolution, g.origin.x, g.origin.y, pose.x, pose.y, angles,
                3.5, theta=pose.theta)
    return LaserScan(r, 0.0, 2 * math.pi / n, 0.1, 3.5)


@pytest.mark.parametrize("max_fit, injected", [(AmclParams().recovery_max_fit, False),
                                               (1.0, True)])
def test_a_dip_of_the_likelihood_averages_injects_only_when_the_fit_is_poor(max_fit, injected):
    # a person hides an eighth of the walls: w_fast drops below w_slow, but the estimate
    # still explains the scan, so no particles are scattered over the floor by default
    g = _box_map()
    amcl = Amcl(g, AmclParams(recovery_max_fit=max_fit), rng=np.random.default_rng(0))
    truth = Pose2D(1.8, 2.8, 0.3)
    amcl.set_initial_pose(truth, np.diag([0.01, 0.01, 0.01]))
    calls = []
    real = amcl._injection
    amcl._injection = lambda n, *a: calls.append(n) or real(n, *a)

    def step(k, hide=False):
        turn = 0.2 * (k % 2)  # turning on the spot, back and forth
        scan = _box_scan(g, Pose2D(truth.x, truth.y, truth.theta + turn))
        if hide:
            scan.ranges[:12] = 0.4  # a person close by on one side
        return amcl.update(scan, Pose2D(0.0, 0.0, turn), 0.2 * k)

    for k in range(30):
        step(k)
    assert not calls and amcl.w_slow > 0
    for k in range(30, 40):
        est = step(k, hide=True)
    assert amcl.w_fast < amcl.w_slow and est.fit >= AmclParams().recovery_max_fit
    assert bool(calls) == injected
    assert est.pose.distance_to(Pose2D(truth.x, truth.y, truth.theta + 0.2)) < 0.05


def test_spin_to_localize_stops_after_the_turns():
    spin = SpinToLocalize(angular_speed=-1.0, max_turns=1.0)
    cmds = []
    while (c := spin.step("uncertain", 0.5)) is not None:
        cmds.append(c)
    assert len(cmds) == math.ceil(2 * math.pi / 0.5) and all(c.w == -1.0 for c in cmds)
    assert spin.done and not spin.succeeded
    with pytest.raises(ConfigError):
        SpinToLocalize(angular_speed=0.0)


# ---------------------------------------------------------------------- scenarios

@pytest.fixture(scope="module")
def home():
    from cleanbot.sim.world import load_world

    w = load_world("home")
    return w, w.ground_truth_map(resolution=0.05)


def _drive(home, **kw):
    from cleanbot.mission.localization_run import simulate_localization

    w, g = home
    return simulate_localization(w, g, **kw)


@pytest.mark.slow
def test_tracking_is_accurate_and_deterministic(home):
    w, _ = home
    s = w.resolve_start(0)
    init = Pose2D(s.x + 0.1, s.y - 0.08, s.theta + 0.05)
    a = _drive(home, seconds=25.0, seed=4, initial=init)
    pos, yaw = a.errors()
    assert a.collisions == 0
    assert pos[10:].mean() < 0.03 and np.degrees(yaw[10:].mean()) < 1.0
    assert a.status[-1] == "localized"
    b = _drive(home, seconds=25.0, seed=4, initial=init)
    assert a.estimate == b.estimate and a.n_particles == b.n_particles


@pytest.mark.slow
def test_global_localization_converges_and_the_particle_count_shrinks(home):
    run = _drive(home, seconds=20.0, seed=11, initial=None)
    pos, yaw = run.errors()
    # KLD: the spread-out cloud after the first scan needs many particles, the converged
    # one only min_particles
    assert run.n_particles[0] >= 2 * run.n_particles[-1]
    assert run.n_particles[-1] == AmclParams().min_particles
    assert pos[-10:].max() < 0.1 and run.status[-1] == "localized"


@pytest.mark.slow
def test_kidnapped_robot_is_found_again(home):
    w, _ = home
    run = _drive(home, seconds=30.0, seed=5, initial=w.resolve_start(5), kidnap_at=(10.0,))
    pos, _ = run.errors()
    t = np.asarray(run.times)
    assert run.kidnap_times
    jumped = (t > run.kidnap_times[0]) & (t < run.kidnap_times[0] + 0.5)
    assert pos[jumped].max() > 0.5  # the robot was really carried away
    assert pos[t > 25.0].max() < 0.1


def test_while_re_localizing_the_estimate_stays_with_the_pose_it_had():
    # a kidnap check is running: a look-alike place leads the hypotheses but does not
    # dominate yet. The estimate follows the hypothesis that continues the pose the filter
    # had (moved on by the odometry); once that hypothesis is pruned, the leader
    g = _box_map()
    amcl = Amcl(g, rng=np.random.default_rng(0))
    held = Pose2D(1.6, 2.6, 0.0)
    amcl._enter_global(held)
    amcl._held_m2o = held @ Pose2D().inverse()  # entered at odom = origin
    odom = Pose2D(0.3, 0.0, 0.0)  # driven 0.3 m since
    amcl.hypotheses.add(np.array([[1.92, 2.61, 0.02], [3.6, 3.3, 0.0]]), np.array([0.0, 2.0]))
    scan = _box_scan(g, Pose2D(1.9, 2.6, 0.0))
    from cleanbot.localization.sensor_models import scan_endpoints

    pts = scan_endpoints(scan, Pose2D())
    est = amcl._global_estimate(pts, odom, 1.0)
    assert est.status != "localized"
    assert est.pose.distance_to(Pose2D(1.92, 2.61, 0.02)) < 1e-9
    assert est.map_to_odom.distance_to(Pose2D(1.92, 2.61, 0.02) @ odom.inverse()) < 1e-9
    amcl.hypotheses.poses = amcl.hypotheses.poses[1:]  # pruned
    amcl.hypotheses.scores = amcl.hypotheses.scores[1:]
    amcl.hypotheses.ages = amcl.hypotheses.ages[1:]
    est = amcl._global_estimate(pts, odom, 1.2)
    assert est.pose.distance_to(Pose2D(3.6, 3.3, 0.0)) < 1e-9
    # a fresh global localization holds nothing: the leader from the start
    amcl.global_localization()
    amcl.hypotheses.add(np.array([[1.92, 2.61, 0.02], [3.6, 3.3, 0.0]]), np.array([0.0, 2.0]))
    assert amcl._global_estimate(pts, odom, 1.4).pose.distance_to(Pose2D(3.6, 3.3, 0.0)) < 1e-9
