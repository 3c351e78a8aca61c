"""SLAM on the simulator's own sensors: matching its scans, closing a loop, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cleanbot.core.geometry import Pose2D
from cleanbot.slam.evaluation import absolute_trajectory_error
from cleanbot.slam.mapper import MapperParams
from cleanbot.slam.scan_matching import (
    LikelihoodGrid,
    ScanMatcher,
    ScanMatcherParams,
    scan_to_points,
)


@pytest.fixture(scope="module")
def home():
    from cleanbot.sim.world import load_world

    return load_world("home")


@pytest.fixture(scope="module")
def robot():
    from cleanbot.robot.description import load_robot_model

    return load_robot_model()


def _world_points(pose: Pose2D, pts: np.ndarray) -> np.ndarray:
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    return np.column_stack([pose.x + c * pts[:, 0] - s * pts[:, 1],
                            pose.y + s * pts[:, 0] + c * pts[:, 1]])


@pytest.mark.parametrize("offset", [(0.12, -0.08, 0.06), (-0.2, 0.1, -0.1), (0.05, 0.18, 0.0)])
def test_matcher_recovers_a_known_offset_on_simulator_scans(home, robot, offset):
    from cleanbot.sim.simulator import Simulator

    ref_pose = Pose2D(2.0, 1.6, 0.3)
    sim = Simulator(home, robot, seed=3, start=ref_pose, actors=False)
    ref = scan_to_points(sim.scan_now(), 3.5)
    true = Pose2D(ref_pose.x + offset[0], ref_pose.y + offset[1], ref_pose.theta + offset[2])
    sim.teleport(true)
    pts = scan_to_points(sim.scan_now(), 3.5)
    grid = LikelihoodGrid.from_points(_world_points(ref_pose, ref), 0.025, 0.02, margin=0.6)
    res = ScanMatcher(ScanMatcherParams(linear_window=0.3, angular_window=0.15)).match(
        grid, pts, ref_pose.as_array())
    assert res.success and res.score > 0.6
    assert math.hypot(res.pose[0] - true.x, res.pose[1] - true.y) < 0.01
    assert abs(res.pose[2] - true.theta) < math.radians(0.3)


def test_lidar_preset(robot):
    p = MapperParams.for_lidar(robot.lidar)
    assert p.max_range == pytest.approx(robot.lidar.range_max)
    assert p.occupancy_params().hit_depth == pytest.approx(3 * robot.lidar.noise_std)
    assert p.occupancy_params().clear_range == pytest.approx(robot.lidar.range_max)
    assert MapperParams.for_lidar(robot.lidar, sigma=0.03).sigma == 0.03


@pytest.mark.slow
def test_a_simulated_loop_closes(home):
    from cleanbot.mission.slam_run import simulate_slam

    run = simulate_slam(home, seed=1, goals=7)
    est, truth, odo = run.arrays()
    assert run.goals_reached == 7
    assert run.mapper.n_loop_closures > 0
    err = absolute_trajectory_error(est, truth).mean
    odo_err = absolute_trajectory_error(odo, truth).mean
    assert err < 0.03 and err < odo_err / 4


@pytest.mark.slow
def test_same_seed_same_map(home):
    from cleanbot.mission.slam_run import simulate_slam

    a = simulate_slam(home, seed=5, goals=2)
    b = simulate_slam(home, seed=5, goals=2)
    np.testing.assert_array_equal(a.mapper.trajectory(), b.mapper.trajectory())
    ga, gb = a.mapper.map(), b.mapper.map()
    assert ga.shape == gb.shape and np.array_equal(ga.data, gb.data)
    assert (ga.data == 100).sum() > 100
