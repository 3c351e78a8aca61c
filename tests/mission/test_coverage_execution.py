"""Driving coverage plans in the simulator, measured from the robot's real path."""

import numpy as np
import pytest

from cleanbot.core.geometry import Pose2D
from cleanbot.coverage.planner import plan_coverage, plan_figures
from cleanbot.coverage.tracker import CoverageTracker
from cleanbot.mission.coverage_execution import coverage_navigator, execute_plan
from cleanbot.robot.description import load_robot_model
from cleanbot.sim.simulator import Simulator
from cleanbot.sim.world import Furniture, Room, Wall, World, box_polygon

ROBOT = load_robot_model()


def furnished_room() -> World:
    """A 4 m x 3 m room with a four-legged table and a chair."""
    outer = Wall(points=((0, 0), (4, 0), (4, 3), (0, 3), (0, 0)), thickness=0.1)
    table = Furniture(name="table", kind="raised", polygon=box_polygon(2.4, 1.6, 1.2, 0.7))
    chair = Furniture(name="chair", kind="solid", polygon=box_polygon(1.2, 0.8, 0.4, 0.4))
    return World(name="room", walls=(outer,), furniture=(table, chair),
                 rooms=(Room(name="room", polygon=((0.05, 0.05), (3.95, 0.05), (3.95, 2.95),
                                                   (0.05, 2.95))),),
                 start=Pose2D(0.5, 2.5, 0.0))


@pytest.mark.slow
def test_execution_cleans_a_furnished_room():
    world = furnished_room()
    grid = world.ground_truth_map(0.05)
    sim = Simulator(world, ROBOT, seed=3)
    zone = np.array(world.rooms[0].polygon)
    plan = plan_coverage(grid, zone, ROBOT, start=sim.pose)
    planned = plan_figures(plan, grid, ROBOT.cleaning_width)["coverage"]
    tracker = CoverageTracker(grid, ROBOT.cleaning_width, plan.regions.window)
    nav = coverage_navigator(sim, grid, ROBOT, tracker=tracker)
    run = execute_plan(nav, plan, tracker)
    assert run.collisions == 0
    assert planned >= 0.9
    # measured with seed 3: planned 0.990, driven 0.912 (0.637 before the tracker learnt
    # to drive parallel to a lane beside a leg and to turn short of a corner it cannot
    # reach, and before the mop-up of unclean stretches). The goal (0.97) is NOT
    # reached yet; this pins the current level so that a regression shows.
    assert planned >= 0.98
    assert run.coverage >= 0.88
    # the lanes were driven as lanes: most of the real path lies within 10 cm of the plan
    from scipy.spatial import cKDTree

    from cleanbot.mission.navigator import densify

    d, _ = cKDTree(densify(plan.route, 0.02)).query(run.driven)
    assert np.mean(d < 0.10) > 0.6


def test_unclean_stretches_of_the_route_are_found_nearest_first():
    from cleanbot.maps.grid import OccupancyGrid
    from cleanbot.mission.coverage_execution import _unclean_stretches
    from cleanbot.mission.navigator import densify

    grid = OccupancyGrid(np.zeros((40, 60), np.int8), resolution=0.05, origin=Pose2D())
    tracker = CoverageTracker(grid, 0.3)
    # two lanes along y = 0.5 and y = 1.5 m, x 0.2 .. 2.8
    route = densify(np.array([[0.2, 0.5], [2.8, 0.5], [2.8, 1.5], [0.2, 1.5]]), 0.05)
    target = np.zeros((40, 60), bool)
    target[4:36, 4:56] = True
    tracker.cleaned[:] = True
    assert _unclean_stretches(route, tracker, target, Pose2D()) == []
    # a patch missed on each lane: x 1.0 .. 1.3 on the first, x 2.0 .. 2.2 on the second
    tracker.cleaned[8:12, 20:26] = False
    tracker.cleaned[28:32, 40:44] = False
    got = _unclean_stretches(route, tracker, target, Pose2D(3.0, 1.5))
    assert len(got) == 2
    # nearest first from (3, 1.5): the second lane's patch, driven in the route's direction
    assert np.all(np.abs(got[0][:, 1] - 1.5) < 1e-9) and got[0][0, 0] > got[0][-1, 0]
    assert got[0][:, 0].min() < 2.0 and got[0][:, 0].max() > 2.2
    assert np.all(np.abs(got[1][:, 1] - 0.5) < 1e-9)
    assert got[1][:, 0].min() < 1.0 and got[1][:, 0].max() > 1.3
    # stretches stay near their patch (a strip's reach plus the padding)
    assert got[1][:, 0].min() > 1.0 - 0.15 - 0.2 and got[1][:, 0].max() < 1.3 + 0.15 + 0.2


def test_route_pieces_keep_short_gaps_and_stop_short_of_long_ones():
    from types import SimpleNamespace

    from cleanbot.mission.coverage_execution import _reachable

    truth = np.ones(60, bool)
    truth[10:14] = False  # a short run the navigator can drive round
    truth[30:45] = False  # floor beyond a drop-off
    nav = SimpleNamespace(reachable_points=lambda xy: truth[: len(xy)])
    ok = _reachable(nav, np.zeros((60, 2)), min_gap=10, margin=4)
    assert ok[:26].all() and not ok[26:49].any() and ok[49:].all()
    # a navigator that cannot tell: everything is driven
    assert _reachable(SimpleNamespace(), np.zeros((5, 2))).all()


def _lane():
    """A 5.8 m lane along y = 0.5 m, a point every 5 cm."""
    from cleanbot.mission.navigator import densify

    return densify(np.array([[0.1, 0.5], [5.9, 0.5]]), 0.05)


def _plan_along(route):
    """A plan whose route is ``route``, starting at (0.1, 0.5), on :func:`_empty_map`."""
    from types import SimpleNamespace

    from cleanbot.coverage.regions import Window

    return SimpleNamespace(route=route, start=Pose2D(0.1, 0.5), cleaning_width=0.3,
                           regions=SimpleNamespace(window=Window(0, 0, 20, 130),
                                                   A=np.ones((20, 130), bool)))


def _empty_map():
    from cleanbot.maps.grid import OccupancyGrid

    return OccupancyGrid(np.zeros((20, 130), np.int8), 0.05)


def _result(ok, xy):
    """A navigator result that drove ``xy`` (blocked when not ``ok``)."""
    from types import SimpleNamespace

    xy = np.asarray(xy, float)
    return SimpleNamespace(succeeded=ok, reason=None if ok else "blocked", driven=xy,
                           distance=0.0, duration=1.0, collisions=0, reached=xy[-1])


def test_a_route_whose_last_reachable_piece_stays_blocked_is_not_done():
    route = _lane()
    cut = ((route[:, 0] > 2.0) & (route[:, 0] < 2.8)) | (route[:, 0] > 4.5)

    class Nav:
        pose = Pose2D(0.1, 0.5)

        def reachable_points(self, xy):
            return ~cut[: len(xy)] if len(xy) == len(route) else np.ones(len(xy), bool)

        def navigate_to(self, goal):
            return _result(True, [[goal.x, goal.y]])

        def follow_path(self, xy):
            if xy[0][0] < 1.0:  # the first piece drives; the second is blocked for good
                return _result(True, xy)
            return _result(False, [[self.pose.x, self.pose.y]])

    run = execute_plan(Nav(), _plan_along(route), grid=_empty_map(), mop_up=False)
    assert not run.succeeded and "blocked" in run.reasons


def test_a_start_marked_since_the_plan_is_skipped_and_the_route_still_driven():
    # the cliff sensors found the stairs on the way to the first lane: its start now lies
    # in a drop-off mark, and the route is joined where the robot can get to it
    from cleanbot.core.errors import GoalOccupied

    route = _lane()
    driven = []

    class Nav:
        pose = Pose2D(3.0, 0.5)

        def navigate_to(self, goal):
            raise GoalOccupied(f"goal ({goal.x:.2f}, {goal.y:.2f}) is inside an obstacle")

        def follow_path(self, xy):
            driven.append(np.asarray(xy, float))
            return _result(True, xy)

    run = execute_plan(Nav(), _plan_along(route), grid=_empty_map(), mop_up=False)
    assert run.succeeded
    assert len(driven) == 1 and np.allclose(driven[0][-1], [5.9, 0.5])


def test_a_lane_end_a_drop_off_mark_came_too_near_to_is_pushed_out_and_driven():
    # the cliff sensors marked a drop-off next to the lane's end after the plan; the
    # navigator calls every path whose end the body cannot stand at blocked (as its
    # blockage test does); after the first blockage the rest of the route is pushed out of
    # the mark, as the map's walls push it, and driven to its new end
    from types import SimpleNamespace

    from cleanbot.control.dwa import footprint_clear
    from cleanbot.maps.costmap import Costmap2D

    route = _lane()  # (0.1, 0.5) -> (5.9, 0.5)
    free = Costmap2D.filled(20, 130, 0.05, value=0)
    marked = Costmap2D.filled(20, 130, 0.05, value=0)
    marked.data[:, 121:] = 254  # x >= 6.05: the lane's end is 0.15 m from the mark
    driven = []

    class Nav:
        pose = Pose2D(0.1, 0.5)
        controller = SimpleNamespace(params=SimpleNamespace(clearance_radius=0.17))
        global_costmap = SimpleNamespace(costmap=free)

        def static_costmap(self):
            return marked

        def navigate_to(self, goal):
            return _result(True, [[goal.x, goal.y]])

        def follow_path(self, xy):
            xy = np.asarray(xy, float)
            ok = footprint_clear(marked.data, 0.05, (0.0, 0.0), xy[:, 0], xy[:, 1], 0.17)
            if not ok.all():  # stops where the body would first touch the mark
                xy = xy[: max(1, int(np.argmin(ok)) - 20)]
                self.pose = Pose2D(*xy[-1])
                driven.append(xy)
                return _result(False, xy)
            self.pose = Pose2D(*xy[-1])
            driven.append(xy)
            return _result(True, xy)

    run = execute_plan(Nav(), _plan_along(route), grid=_empty_map(), mop_up=False)
    assert run.succeeded and "blocked" in run.reasons
    end = driven[-1][-1]
    assert 5.87 <= end[0] < 5.9  # pushed out by what the mark takes, no more
    assert footprint_clear(marked.data, 0.05, (0.0, 0.0), [end[0]], [end[1]], 0.17)[0]
