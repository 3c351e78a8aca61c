"""The online mapper on synthetic drives: a loop closes, results are deterministic."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import Pose2D, compose_arrays, relative_arrays
from cleanbot.maps.grid import OccupancyGrid
from cleanbot.slam.evaluation import absolute_trajectory_error
from cleanbot.slam.mapper import Mapper, MapperParams

from .synthetic import cast_scan, corridor_loop_segments


def loop_route(step: float = 0.1) -> np.ndarray:
    """Ground truth: 1.2 laps around the middle of the square corridor (x, y, θ)."""
    corners = np.array([[1.0, 1.0], [9.0, 1.0], [9.0, 9.0], [1.0, 9.0]])
    pts = []
    for lap in range(2):
        for k in range(4):
            a, b = corners[k], corners[(k + 1) % 4]
            n = int(round(np.hypot(*(b - a)) / step))
            th = math.atan2(*(b - a)[::-1])
            for i in range(n):
                pts.append([*(a + (b - a) * i / n), th])
            if lap == 1 and k == 1:
                return np.array(pts)
    return np.array(pts)


def drive(route: np.ndarray, seed: int):
    """Scans from the true poses and odometry with a heading bias and noise."""
    rng = np.random.default_rng(seed)
    segs = corridor_loop_segments()
    odo = [route[0].copy()]
    for k in range(1, len(route)):
        d = relative_arrays(route[k - 1], route[k])
        d = d * (1.0 + rng.normal(0.0, 0.02, 3))
        d[2] += 0.02 * abs(d[0]) + rng.normal(0.0, 0.003)  # ~1.1°/m heading drift
        odo.append(compose_arrays(odo[-1], d))
    scans = [cast_scan(segs, p, noise=0.01, rng=rng) for p in route]
    return scans, np.array(odo)


def run(params: MapperParams, scans, odo) -> Mapper:
    m = Mapper(params)
    for k, (s, o) in enumerate(zip(scans, odo, strict=True)):
        m.update(s, Pose2D.from_array(o), 0.2 * k)
    m.finish()
    return m


@pytest.fixture(scope="module")
def loop_drive():
    route = loop_route()
    scans, odo = drive(route, seed=7)
    params = MapperParams(max_range=3.5, match_max_range=3.5)
    return route, scans, odo, params


def test_loop_closure_reduces_the_error(loop_drive):
    route, scans, odo, params = loop_drive
    with_lc = run(params, scans, odo)
    without = run(MapperParams(max_range=3.5, match_max_range=3.5, loop_closure=False),
                  scans, odo)
    est = with_lc.update_poses()[:, 1:]
    est0 = without.update_poses()[:, 1:]
    assert with_lc.n_loop_closures > 0
    err = absolute_trajectory_error(est, route).rmse
    err0 = absolute_trajectory_error(est0, route).rmse
    odo_err = absolute_trajectory_error(odo, route).rmse
    assert err < 0.08
    assert err < err0 and err < odo_err / 4
    # on the second lap (over the first one's map) the closures keep the error down
    lap2 = np.hypot(*(est[-40:, :2] - route[-40:, :2]).T).mean()
    lap2_0 = np.hypot(*(est0[-40:, :2] - route[-40:, :2]).T).mean()
    assert lap2 < lap2_0


def test_map_and_trajectory(loop_drive):
    route, scans, odo, params = loop_drive
    m = run(params, scans[:60], odo[:60])
    g = m.map()
    assert isinstance(g, OccupancyGrid) and g.resolution == pytest.approx(0.05)
    assert (g.data == 100).sum() > 100 and (g.data == 0).sum() > 1000
    traj = m.trajectory()
    assert traj.shape == (m.num_nodes, 4)
    assert m.num_nodes < 60  # the motion filter dropped scans (0.1 m steps, 0.2 m filter)
    assert m.update_poses().shape == (60, 4)
    coarse = m.map(resolution=0.1)
    assert coarse.resolution == pytest.approx(0.1)
    # map -> odom correction maps the last odometry pose onto the last map pose
    res = m.update(scans[60], Pose2D.from_array(odo[60]), 12.0)
    back = res.correction @ Pose2D.from_array(odo[60])
    assert back.distance_to(res.pose) < 1e-9


def test_same_input_same_result(loop_drive):
    route, scans, odo, params = loop_drive
    a = run(params, scans[:80], odo[:80])
    b = run(params, scans[:80], odo[:80])
    np.testing.assert_array_equal(a.trajectory(), b.trajectory())
    assert np.array_equal(a.map().data, b.map().data)


def test_params_validation():
    with pytest.raises(ConfigError):
        MapperParams(resolution=0.0)
    with pytest.raises(ConfigError):
        MapperParams(local_map_nodes=0)


def test_points_where_recent_nodes_saw_floor_are_left_out():
    # a 4 m x 3 m room seen from its middle; then the same view with a pet (a small box)
    # standing 1 m ahead, where the first scan saw the floor through to the far wall
    room = np.array([[0, 0, 4, 0], [4, 0, 4, 3], [4, 3, 0, 3], [0, 3, 0, 0]], float)
    pet = np.array([[2.9, 1.4, 3.0, 1.4], [3.0, 1.4, 3.0, 1.6], [3.0, 1.6, 2.9, 1.6],
                    [2.9, 1.6, 2.9, 1.4]], float)
    pose = np.array([2.0, 1.5, 0.0])
    first = cast_scan(room, pose)
    second = cast_scan(np.vstack([room, pet]), pose)
    m = Mapper(MapperParams(moving_nodes=6))
    m.update(first, Pose2D.from_array(pose), 0.0)
    pts = m._body_points(second)
    kept = m._static_points(pts, pose)
    gone = len(pts) - len(kept)
    assert gone > 0
    # exactly the pet's points are gone: every kept point is on the room's walls
    world = kept + pose[:2]
    on_wall = ((np.abs(world[:, 0]) < 1e-6) | (np.abs(world[:, 0] - 4) < 1e-6)
               | (np.abs(world[:, 1]) < 1e-6) | (np.abs(world[:, 1] - 3) < 1e-6))
    assert on_wall.all()
    near_pet = np.hypot(pts[:, 0] - 0.9, pts[:, 1]) < 0.2
    assert gone == int(near_pet.sum())
    # with the filter off every point is kept
    off = Mapper(MapperParams())
    off.update(first, Pose2D.from_array(pose), 0.0)
    assert len(off._static_points(pts, pose)) == len(pts)
