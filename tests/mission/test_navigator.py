"""Navigator scenarios in the simulator (global plan + DWA + recoveries)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cleanbot.core.errors import GoalOccupied, GoalOutsideMap
from cleanbot.core.geometry import Pose2D
from cleanbot.mission.navigator import Navigator
from cleanbot.robot.description import load_robot_model
from cleanbot.sim.simulator import Simulator
from cleanbot.sim.world import ActorSpec, Room, Wall, World

ROBOT = load_robot_model()


def hall(actors=(), inner_walls=()) -> World:
    """A 6 m x 3 m hall, optionally with inner walls and actors."""
    outer = Wall(points=((0, 0), (6, 0), (6, 3), (0, 3), (0, 0)), thickness=0.1)
    return World(
        name="hall",
        walls=(outer, *inner_walls),
        rooms=(Room(name="hall", polygon=((0, 0), (6, 0), (6, 3), (0, 3))),),
        actors=tuple(actors),
        start=Pose2D(0.6, 1.5, 0.0),
    )


def navigator(world, seed=0):
    sim = Simulator(world, ROBOT, seed=seed)
    return sim, Navigator(sim, world.ground_truth_map(0.05), ROBOT)


@pytest.mark.slow
def test_reaches_goal_with_a_person_crossing_its_path():
    person = ActorSpec(name="walker", kind="person", radius=0.2, speed=0.5,
                       waypoints=((3.0, 0.4), (3.0, 2.6)), loop=False)
    sim, nav = navigator(hall([person]))
    res = nav.navigate_to(Pose2D(5.4, 1.5, 0.0))
    assert res.succeeded, res.reason
    assert res.collisions == 0 and sim.collisions == 0
    assert res.final_pose.distance_to(Pose2D(5.4, 1.5)) <= nav.params.xy_tolerance
    # the walker really was in the way: some scan saw it near the straight line
    assert res.distance < 1.5 * 4.8


@pytest.mark.slow
def test_recoveries_free_a_robot_boxed_in_by_a_person():
    # a dead-end bay 1 m wide: x in [0, 2], y in [1, 2]; a person stands in its mouth for a
    # while, then walks away; the goal is out in the hall
    bay = (
        Wall(points=((0.05, 1.0), (2.0, 1.0)), thickness=0.1),
        Wall(points=((0.05, 2.0), (2.0, 2.0)), thickness=0.1),
    )
    person = ActorSpec(name="blocker", kind="person", radius=0.25, speed=0.4,
                       waypoints=((2.3, 1.5), (2.31, 1.5), (5.0, 0.5)), loop=False,
                       pause_s=12.0)
    world = hall([person], bay)
    sim, nav = navigator(world)
    res = nav.navigate_to(Pose2D(4.5, 2.5, 0.0))
    assert res.succeeded, res.reason
    assert res.recoveries, "the blocked exit should have needed recoveries"
    assert res.collisions == 0


@pytest.mark.slow
def test_unreachable_goal_fails_with_no_path_and_does_not_hang():
    wall = Wall(points=((3.0, 0.0), (3.0, 3.0)), thickness=0.1)  # splits the hall in two
    sim, nav = navigator(hall(inner_walls=(wall,)))
    res = nav.navigate_to(Pose2D(5.0, 1.5, 0.0))
    assert not res.succeeded
    assert res.reason == "no path"
    assert res.duration < 120.0


def test_goal_outside_map_or_in_a_wall_is_a_clear_error():
    sim, nav = navigator(hall())
    with pytest.raises(GoalOutsideMap):
        nav.navigate_to(Pose2D(50.0, 1.0))
    with pytest.raises(GoalOccupied):
        nav.navigate_to(Pose2D(6.0, 1.5))


@pytest.mark.slow
def test_follow_waypoints_and_final_yaw():
    sim, nav = navigator(hall())
    goals = [Pose2D(2.0, 2.3), Pose2D(5.0, 0.7), Pose2D(3.0, 1.5, math.pi / 2)]
    results = nav.follow_waypoints(goals[:2])
    assert all(r.succeeded for r in results)
    last = nav.navigate_to(goals[2], check_yaw=True)
    assert last.succeeded
    assert abs(math.remainder(last.final_pose.theta - math.pi / 2, 2 * math.pi)) <= 0.2
    # the driven path never left the free space by more than the body radius
    grid = hall().ground_truth_map(0.05)
    for r in [*results, last]:
        rows, cols = grid.world_to_cell(r.driven[:, 0], r.driven[:, 1])
        assert np.all(grid.data[rows, cols] == 0)


@pytest.mark.slow
def test_follow_path_drives_lanes_and_detours_around_a_person():
    ys = np.arange(0.5, 2.31, 0.3)
    lanes = []
    for i, y in enumerate(ys):
        xs = (0.6, 5.4) if i % 2 == 0 else (5.4, 0.6)
        lanes += [(xs[0], y), (xs[1], y)]
    lanes = np.array(lanes)
    # a person walks slowly across the lanes, then stands on one of them for good
    person = ActorSpec(name="walker", kind="person", radius=0.2, speed=0.1,
                       waypoints=((3.0, 0.3), (3.0, 1.4)), loop=False, pause_s=1e6)
    sim, nav = navigator(hall([person]))
    nav.navigate_to(Pose2D(*lanes[0]))
    res = nav.follow_path(lanes)
    assert res.succeeded, res.reason
    assert res.collisions == 0
    from cleanbot.mission.navigator import densify

    dense = densify(lanes, 0.02)
    d = np.min(np.hypot(res.driven[:, None, 0] - dense[None, :, 0],
                        res.driven[:, None, 1] - dense[None, :, 1]), axis=1)
    # the robot drove the lanes: most of its path lies within 10 cm of them ...
    assert np.mean(d < 0.10) > 0.8
    # ... except where it went round the person, never touching them
    gap = np.hypot(res.driven[:, 0] - 3.0, res.driven[:, 1] - 1.4)
    assert gap.min() >= 0.2 + ROBOT.body_radius
    assert np.mean(d[gap < 0.6] < 0.05) < 0.5
    # and it drove every lane (each lane's quarter points passed within 0.15 m)
    for y in ys:
        for x in (1.5, 4.5):
            assert np.hypot(res.driven[:, 0] - x, res.driven[:, 1] - y).min() < 0.15


def test_set_map_and_keepout_change_what_is_planned():
    sim, nav = navigator(hall())
    goal = Pose2D(5.0, 1.5)
    nav._start()
    straight = nav.make_plan(sim.pose, goal)
    assert straight.length() < 4.8
    # a virtual wall across the hall with a gap at the top forces a detour through the gap
    nav.add_keepout([(3.0, 0.0), (3.0, 2.2)])
    around = nav.make_plan(sim.pose, goal)
    assert around.length() > straight.length() + 0.5
    assert np.max(around.xy[:, 1]) > 2.2
    # a new, larger map (the hall seen from further away) replaces the old one
    bigger = World(name="big", walls=(Wall(points=((0, 0), (8, 0), (8, 3), (0, 3), (0, 0))),),
                   rooms=(Room(name="big", polygon=((0, 0), (8, 0), (8, 3), (0, 3))),))
    nav.set_map(bigger.ground_truth_map(0.05))
    assert nav.global_costmap.costmap.shape == bigger.ground_truth_map(0.05).shape
    far = nav.make_plan(sim.pose, Pose2D(7.0, 1.5))
    assert np.max(far.xy[:, 1]) > 2.2  # the keepout wall still holds


@pytest.mark.slow
def test_cliff_sensors_keep_the_robot_out_of_the_stairs():
    from cleanbot.sim.world import load_world

    world = load_world("home")
    stairs = world.cliffs[0]
    xs, ys = zip(*stairs.polygon, strict=True)
    goal = Pose2D((min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2)  # the map shows floor
    sim = Simulator(world, ROBOT, seed=0)
    nav = Navigator(sim, world.ground_truth_map(0.05), ROBOT)
    res = nav.navigate_to(goal)
    assert not sim.done and not res.reason == "fell"
    assert not res.succeeded and res.reason == "no path"
    assert nav.cliff_events >= 1 and "cliff" in res.recoveries
    # the drop-off is now forbidden: a second attempt fails at once without moving
    again = nav.navigate_to(goal)
    assert again.reason == "no path" and again.distance < 0.05


def test_follow_path_beginning_across_the_room_is_joined_on_a_plan():
    # a wall stands between the robot and the path's first point: pursuing that point
    # directly cannot work; the navigator plans its way there first, then drives it
    wall = Wall(points=((2.0, 0.0), (2.0, 2.2)), thickness=0.1)
    sim, nav = navigator(hall(inner_walls=(wall,)))
    lane = np.array([[3.0, 0.6], [5.0, 0.6], [5.0, 0.9], [3.0, 0.9]])
    res = nav.follow_path(lane)
    assert res.succeeded, res.reason
    assert res.collisions == 0
    assert np.hypot(res.driven[:, 0] - 4.0, res.driven[:, 1] - 0.6).min() < 0.1
    assert nav.pose.distance_to(Pose2D(3.0, 0.9)) < 0.15
    # it went round the wall's free end (y > 2.2), not through it
    assert res.driven[np.abs(res.driven[:, 0] - 2.0) < 0.1, 1].min() > 2.2


def test_route_points_beyond_a_drop_off_found_since_are_unreachable_but_not_past_a_bump():
    sim, nav = navigator(hall())
    route = np.column_stack([np.linspace(0.6, 5.4, 97), np.full(97, 1.5)])
    assert nav.reachable_points(route).all()
    # the cliff sensors found a drop-off across the hall at x = 4 m: beyond it is cut off
    nav.add_keepout([(3.9, 0.0), (4.1, 0.0), (4.1, 3.0), (3.9, 3.0)], name="cliff:left")
    ok = nav.reachable_points(route)
    assert ok[route[:, 0] < 3.5].all() and not ok[route[:, 0] > 4.5].any()
    # a bump mark across the hall does not cut the route: the drive loop goes round it
    sim, nav = navigator(hall())
    nav.add_keepout([(2.9, 0.0), (3.1, 0.0), (3.1, 3.0), (2.9, 3.0)], name="bump")
    assert nav.reachable_points(route).all()


def test_a_drop_off_mark_ends_at_the_walls_round_the_stairs():
    # the explorer's wide mark (0.6 m deep, 1 m wide), made by the front sensor of a robot
    # that meets the stairs' edge diagonally next to the wall between stairs and lounge:
    # the band must forbid the stairs, not the lounge floor beyond that wall
    from types import SimpleNamespace

    from shapely.geometry import Polygon, box

    from cleanbot.mission.navigator import NavigatorParams
    from cleanbot.sim.world import load_world

    world = load_world("home")
    sim = Simulator(world, ROBOT, seed=0)
    nav = Navigator(sim, world.ground_truth_map(0.05), ROBOT,
                    params=NavigatorParams(cliff_mark_depth=0.6, cliff_mark_width=1.0))
    pose = Pose2D(1.25, 4.3, math.radians(-150.0))
    nav._mark_cliff(SimpleNamespace(triggered={"left_front": True}), pose)
    zones = [z for z in nav.keepout_zones if z.name == "cliff:left_front"]
    assert len(zones) == 1
    band = Polygon(zones[0].points)
    lounge = box(0.05, 0.05, 6.45, 3.95)  # the lounge's floor, short of the wall's faces
    assert band.intersection(lounge).area < 1e-4
    # and it still covers the floor of the stairs ahead of the sensor
    stairs = Polygon(world.cliffs[0].polygon)
    assert band.intersection(stairs).area > 0.2


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([None, 1, 10, 40]))
def test_the_route_ahead_is_the_stretch_past_the_nearest_vertex(seed, search):
    from cleanbot.mission.navigator import _ahead_of

    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 60))
    xy = np.cumsum(rng.normal(0.0, 0.08, (n, 2)), axis=0)
    xy[rng.random(n) < 0.1] = xy[0]  # repeated vertices, zero-length steps
    x, y = rng.normal(0.0, 0.5, 2)
    look = float(rng.uniform(0.0, 2.0))
    # the rule written out with numpy
    d = np.hypot(xy[:search, 0] - x, xy[:search, 1] - y)
    i = int(np.argmin(d))
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy[i:], axis=0).T))])
    want = xy[i:][(along <= look) & (along > 0.25)]
    cut = np.flatnonzero(along > look)
    if cut.size:  # nothing beyond the first vertex past the look-ahead
        want = xy[i:][: cut[0]][(along[: cut[0]] > 0.25)]
    got = _ahead_of(xy, x, y, -1 if search is None else search, look, 0.25)
    np.testing.assert_array_equal(got, want)
