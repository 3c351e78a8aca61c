"""Exploration scenarios in the simulator: SLAM, frontiers, navigator, cliff sensors."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from cleanbot.core.geometry import Pose2D
from cleanbot.exploration.evaluation import explored_fraction, map_agreement, reachable_free
from cleanbot.mission.explorer import (
    Explorer,
    ExplorerParams,
    crop_to_known,
    look_around_angle,
)
from cleanbot.robot.description import load_robot_model
from cleanbot.sim.simulator import Simulator
from cleanbot.sim.world import Cliff, Furniture, Room, Wall, World, box_polygon

ROBOT = load_robot_model()


def world(name, inner=(), cliffs=(), furniture=(), size=(5.0, 3.0), start=(0.7, 0.7)):
    w, h = size
    outer = Wall(points=((0, 0), (w, 0), (w, h), (0, h), (0, 0)), thickness=0.1)
    return World(name=name, walls=(outer, *inner), furniture=tuple(furniture),
                 cliffs=tuple(cliffs),
                 rooms=(Room(name="all", polygon=((0, 0), (w, 0), (w, h), (0, h))),),
                 start=Pose2D(start[0], start[1], 0.0))


def explore(w, time_limit=400.0, seed=0):
    sim = Simulator(w, ROBOT, seed=seed)
    start = sim.pose
    ex = Explorer(sim, ROBOT, params=ExplorerParams(time_limit=time_limit), initial=start)
    return sim, ex, ex.run()


def figures(w, res, start):
    truth = w.ground_truth_map(0.05)
    drops = w.ground_truth_map(0.05, drop_as_occupied=True)
    reach = reachable_free(drops, (start.x, start.y))
    drop = (drops.data >= 65) & (truth.data < 65)
    return explored_fraction(res.map, truth, reach), map_agreement(res.map, truth, drop)


class TurnRecorder:
    """Stands in for the navigator: records the goals of the turn on the spot."""

    def __init__(self, pose):
        self.pose, self.goals = pose, []

    def navigate_to(self, goal, check_yaw=False):
        assert check_yaw
        self.goals.append(goal)
        self.pose = goal
        return SimpleNamespace(succeeded=True)


def test_look_around_turns_the_blind_sector_plus_a_short_turn_in_steps():
    all_round = SimpleNamespace(angle_min=0.0, angle_max=2.0 * math.pi)
    front = SimpleNamespace(angle_min=-0.75 * math.pi, angle_max=0.75 * math.pi)  # 270°
    assert look_around_angle(all_round, 0.8) == pytest.approx(0.8)
    assert look_around_angle(front, 0.8) == pytest.approx(0.5 * math.pi + 0.8)
    assert look_around_angle(front, 10.0) == pytest.approx(2.0 * math.pi)
    assert ROBOT.lidar.angle_max - ROBOT.lidar.angle_min == pytest.approx(2.0 * math.pi)
    assert look_around_angle(ROBOT.lidar, ExplorerParams().look_around_turn) < 0.5 * math.pi
    for angle, steps in ((0.8, 1), (0.5 * math.pi + 0.8, 2), (2.0 * math.pi, 3)):
        nav = TurnRecorder(Pose2D(1.0, 2.0, 0.3))
        Explorer._spin(None, nav, angle)
        assert len(nav.goals) == steps
        assert all((g.x, g.y) == (1.0, 2.0) for g in nav.goals)
        yaws = np.unwrap([0.3] + [g.theta for g in nav.goals])
        assert yaws[-1] - yaws[0] == pytest.approx(angle)
        assert np.all(np.diff(yaws) <= 2.0 * math.pi / 3.0 + 1e-9)


@pytest.mark.slow
def test_two_rooms_are_explored_to_completion_and_the_robot_comes_back():
    w = world("two_rooms",
              inner=(Wall(points=((2.5, 0.0), (2.5, 2.0)), thickness=0.1),),
              furniture=(Furniture(name="box", polygon=box_polygon(3.8, 0.8, 0.6, 0.6)),))
    sim, ex, res = explore(w)
    assert res.reason == "complete" and res.returned_home
    assert res.collisions == 0 and sim.collisions == 0 and not res.fell
    explored, agreement = figures(w, res, w.start)
    assert explored >= 0.98 and agreement >= 0.97
    assert sim.pose.distance_to(w.start) < 0.3
    assert res.sim_time < 300.0
    # the robot went into the second room to see it
    assert res.true_path[:, 0].max() > 2.6


@pytest.mark.slow
def test_frontier_behind_a_gap_narrower_than_the_robot_is_given_up_not_retried():
    gap = (Wall(points=((2.5, 0.0), (2.5, 1.36)), thickness=0.1),
           Wall(points=((2.5, 1.64), (2.5, 3.0)), thickness=0.1))  # 0.18 m clear
    w = world("gap", inner=gap, start=(0.7, 1.5))
    sim, ex, res = explore(w)
    assert res.reason == "complete"
    assert res.unreachable >= 1 or res.blacklisted >= 1
    assert res.true_path[:, 0].max() < 2.5 - ROBOT.body_radius
    assert len(res.goals) < 15 and res.sim_time < 250.0
    assert res.collisions == 0 and not res.fell


@pytest.mark.slow
def test_the_robot_never_enters_the_stairs():
    stairs = Cliff(name="stairs", polygon=((2.6, 0.05), (3.4, 0.05), (3.4, 1.15), (2.6, 1.15)))
    w = world("stairs_corridor", cliffs=(stairs,), size=(6.0, 1.2), start=(0.6, 0.6))
    sim, ex, res = explore(w, time_limit=300.0)
    assert not sim.done and not res.fell
    assert res.reason == "complete"
    # the body never got over the drop-off: its centre stays a body radius short of it
    assert res.true_path[:, 0].max() < 2.6
    assert res.collisions == 0
    explored, _ = figures(w, res, w.start)
    assert explored >= 0.9  # the floor up to the stairs, but for the band forbidden there
    if res.cliff_events:
        assert res.cliff_zones and all(z[:, 0].min() >= 2.3 for z in res.cliff_zones)
    cropped = crop_to_known(res.map)
    assert cropped.shape == res.map.shape  # already cropped to what is known
    assert np.all(cropped.data[0, :] == -1) and np.all(cropped.data[:, -1] == -1)


def test_a_small_frontier_still_there_after_a_visit_is_not_visited_again():
    # a frontier whose goal was reached (and looked round) but is still there: a small
    # one is blacklisted at once, a large one after max_attempts visits
    sim = Simulator(world("tiny"), ROBOT, seed=0)
    ex = Explorer(sim, ROBOT, initial=sim.pose)

    def cand(x, gain):
        return SimpleNamespace(goal=Pose2D(x, 1.0), gain=gain, frontier=SimpleNamespace(
            xy=np.array([[x + 0.2, 1.0], [x + 0.25, 1.0], [x + 0.3, 1.0]])))

    small = cand(1.0, ex.params.look_around_min_gain * 0.5)
    ex._failed(small, "still there")
    assert ex._is_blacklisted(small.frontier)
    large = cand(3.0, ex.params.look_around_min_gain * 4.0)
    for _ in range(ex.params.max_attempts - 1):
        ex._failed(large, "still there")
        assert not ex._is_blacklisted(large.frontier)
    ex._failed(large, "still there")
    assert ex._is_blacklisted(large.frontier)
