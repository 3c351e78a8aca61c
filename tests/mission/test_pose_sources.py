"""The navigator on AMCL's pose instead of the simulator's ground truth."""

import numpy as np
import pytest

from cleanbot.core.geometry import Pose2D
from cleanbot.core.types import Twist
from cleanbot.mission.navigator import Navigator
from cleanbot.mission.pose_sources import AmclPose, GroundTruthPose, interpolate_pose
from cleanbot.robot.description import load_robot_model
from cleanbot.sim.simulator import Simulator
from cleanbot.sim.world import load_world


def test_interpolate_pose_wraps_the_angle():
    p = interpolate_pose(Pose2D(0, 0, 3.0), Pose2D(1, 0, -3.0), 0.0, 1.0, 0.5)
    assert abs(abs(p.theta) - np.pi) < 0.01
    assert interpolate_pose(None, Pose2D(1, 2, 0), 0.0, 1.0, 0.5) == Pose2D(1, 2, 0)


@pytest.mark.slow
@pytest.mark.parametrize("initial", ["start", None])
def test_navigates_on_the_amcl_pose(initial):
    robot = load_robot_model()
    world = load_world("home")
    grid = world.ground_truth_map(0.05)
    sim = Simulator(world, robot, seed=3)
    start = world.resolve_start() if initial == "start" else None
    source = AmclPose(grid, robot, initial=start, seed=3)
    nav = Navigator(sim, grid, robot, pose_source=source)
    goal = Pose2D(8.0, 6.5)
    errors = []
    nav.on_cycle = lambda n, obs, pose: errors.append(pose.distance_to(obs.pose))
    res = nav.navigate_to(goal)
    assert res.succeeded, res.reason
    assert res.collisions == 0
    assert sim.pose.distance_to(goal) < nav.params.xy_tolerance + 0.05
    assert source.status == "localized"
    tail = np.asarray(errors[len(errors) // 2:])
    assert tail.mean() < 0.05


def test_ground_truth_source_returns_the_observation_pose():
    class Obs:
        pose = Pose2D(1, 2, 3)

    assert GroundTruthPose().update(Obs()) == Pose2D(1, 2, 3)


def test_wall_aligned_pose_takes_the_offset_out_near_walls():
    # an estimate 2 cm off, next to the lounge's south-west corner of the true map
    from cleanbot.mission.pose_sources import WallAlignedPose

    robot = load_robot_model()
    world = load_world("home")
    grid = world.ground_truth_map(0.05)
    sim = Simulator(world, robot, seed=1, start=Pose2D(0.45, 0.35, 0.4))

    class Off:
        status = "localized"

        def update(self, obs):
            return Pose2D(obs.pose.x + 0.02, obs.pose.y - 0.015, obs.pose.theta)

    source = WallAlignedPose(Off(), grid, robot)
    assert source.status == "localized"  # the inner source's attributes show through
    errs = []
    for _ in range(10):
        obs = sim.step(Twist(), 0.1)
        errs.append(source.update(obs).distance_to(obs.pose))
    assert errs[0] > 0.02  # before the first scan: the inner estimate
    assert max(errs[-5:]) < 0.006
