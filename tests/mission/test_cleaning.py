"""Cleaning rooms one after another (the mission's clean step), with a scripted navigator."""

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import Pose2D
from cleanbot.coverage.planner import CoverageParams
from cleanbot.coverage.tracker import CoverageTracker
from cleanbot.maps.grid import OccupancyGrid
from cleanbot.mission.cleaning import clean_rooms
from cleanbot.robot.description import load_robot_model

ROBOT = load_robot_model()


def _two_rooms():
    """A 4 m x 2 m box on a 5 cm grid, split into a west and an east room (masks)."""
    data = np.zeros((40, 80), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    grid = OccupancyGrid(data, 0.05)
    west = np.zeros(data.shape, bool)
    west[:, :40] = True
    return grid, [("west", west), ("east", ~west)]


class ScriptedNav:
    """Drives every path exactly (stamping the tracker) unless ``blocked``: then it does not
    move and reports ``"blocked"``, as a robot facing someone in a doorway."""

    def __init__(self, tracker: CoverageTracker, pose: Pose2D) -> None:
        self.tracker = tracker
        self.pose = pose
        self.io = SimpleNamespace(done=False)
        self.blocked = False

    def _result(self, ok, reason, driven):
        driven = np.asarray(driven, float)
        dist = float(np.sum(np.hypot(*np.diff(driven, axis=0).T))) if len(driven) > 1 else 0.0
        return SimpleNamespace(succeeded=ok, reason=reason, driven=driven, distance=dist,
                               duration=dist / 0.2, collisions=0)

    def navigate_to(self, goal: Pose2D):
        if self.blocked:
            return self._result(False, "blocked", [[self.pose.x, self.pose.y]])
        driven = [[self.pose.x, self.pose.y], [goal.x, goal.y]]
        self.pose = goal
        return self._result(True, None, driven)

    def follow_path(self, xy):
        xy = np.asarray(xy, float)
        if self.blocked:
            return self._result(False, "blocked", [[self.pose.x, self.pose.y]])
        self.tracker.add_path(xy)
        self.pose = Pose2D(xy[-1, 0], xy[-1, 1])
        return self._result(True, None, xy)


def test_a_blocked_room_is_tried_again_after_the_others():
    grid, rooms = _two_rooms()
    covered = {}
    for retry in (False, True):
        tracker = CoverageTracker(grid, ROBOT.cleaning_width)
        nav = ScriptedNav(tracker, Pose2D(0.5, 1.0))
        nav.blocked = True  # someone stands in the west room's way ...

        def on_room(res, nav=nav):
            nav.blocked = False  # ... and has gone when the east room is done

        retried = []
        results = clean_rooms(nav, grid, ROBOT, rooms, cleaned=tracker.cleaned,
                              on_room=on_room, retry=retry, on_retry=retried.append)
        west, east = results
        assert east.succeeded and east.coverage > 0.9
        covered[retry] = west.coverage
        if retry:
            assert [r.name for r in retried] == ["west"]
            assert west.succeeded and "retry" in west.reasons
            assert west.reasons.index("retry") > 0  # the first try's reasons are kept
        else:
            assert not west.succeeded and not retried
    assert covered[False] < 0.5 < 0.9 < covered[True]


def test_a_room_that_succeeds_is_not_driven_twice():
    grid, rooms = _two_rooms()
    tracker = CoverageTracker(grid, ROBOT.cleaning_width)
    nav = ScriptedNav(tracker, Pose2D(0.5, 1.0))
    retried = []
    results = clean_rooms(nav, grid, ROBOT, rooms, cleaned=tracker.cleaned,
                          on_retry=retried.append)
    assert all(r.succeeded and "retry" not in r.reasons for r in results)
    assert not retried


def test_a_second_try_with_nothing_reachable_left_is_a_room_done():
    # what is still dirty lies only where the body cannot go (here: the wall itself)
    from cleanbot.mission.cleaning import RoomResult, _clean_room

    grid, _ = _two_rooms()
    tracker = CoverageTracker(grid, ROBOT.cleaning_width)
    nav = ScriptedNav(tracker, Pose2D(0.5, 1.0))
    rest = np.zeros(grid.shape, bool)
    rest[:, 0] = True
    for leftover in (False, True):
        res = RoomResult(name="west", coverage=0.0, succeeded=False)
        _clean_room(nav, grid, ROBOT, res, rest, tracker.cleaned, (), None, None, None,
                    leftover=leftover)
        assert res.succeeded == leftover
        assert (res.error is None) == leftover


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_the_guarded_map_only_grows_obstacles_into_free_space_next_to_them(seed):
    from scipy import ndimage

    from cleanbot.mission.cleaning import guarded_map

    rng = np.random.default_rng(seed)
    data = rng.choice(np.array([0, 100, -1], np.int8), size=(24, 30), p=[0.8, 0.15, 0.05])
    grid = OccupancyGrid(data, 0.05)
    out = guarded_map(grid, small_area=float(rng.uniform(0.0, 0.05)))
    before, after = grid.occupied_mask(), out.occupied_mask()
    assert (after >= before).all()  # nothing removed
    added = after & ~before
    assert (grid.free_mask() | ~added).all()  # only free cells become obstacles
    assert (~added | ndimage.binary_dilation(before, structure=np.ones((3, 3), bool))).all()
    assert ((out.data == grid.data) | added).all()  # unknown cells stay unknown


def test_the_guarded_map_leaves_the_middle_of_a_long_wall_alone():
    from cleanbot.mission.cleaning import guarded_map

    data = np.zeros((20, 70), np.int8)
    data[8:10, 2:68] = 100  # a wall 10 cm thick and 3.3 m long (0.33 m², not small)
    data[15, 35] = 100  # a leg
    out = guarded_map(OccupancyGrid(data, 0.05))
    grown = (out.data == 100) & (data != 100)
    assert not grown[6:12, 4:66].any()  # along the wall: nothing
    assert grown[14:17, 34:37].sum() == 8  # the leg, one cell all round
    assert grown[6:12, 0:4].any() and grown[6:12, 66:70].any()  # both wall ends
    # lengthened by a cell, with its corners; not thickened where it ends
    assert np.array_equal(np.flatnonzero(grown[:, 1]), [7, 8, 9, 10])
    assert np.array_equal(np.flatnonzero(grown[:, 68]), [7, 8, 9, 10])
    assert not grown[:, 2:68][:14].any() and grown[:12].sum() == 8


def test_the_guarded_map_grows_a_wall_corner_outwards():
    from cleanbot.mission.cleaning import guarded_map

    data = np.zeros((40, 40), np.int8)
    data[5:7, 5:35] = 100  # an L of walls 10 cm thick, 1.5 m long (0.29 m², not small)
    data[5:35, 5:7] = 100
    out = guarded_map(OccupancyGrid(data, 0.05))
    grown = (out.data == 100) & (data != 100)
    assert grown[4, 4]  # the outer corner, diagonally
    assert not grown[7:34, 7].any() and not grown[7, 7:34].any()  # not the inner faces
    assert grown[5:7, 35].all() and grown[35, 5:7].all()  # both ends lengthened


def test_the_guarded_map_grows_obstacles_only_where_scans_hit():
    from cleanbot.mission.cleaning import guarded_map

    data = np.zeros((12, 70), np.int8)
    data[4, 4] = 100  # a leg; scans also hit the cells east and north-east of it
    data[8:10, 10:68] = 100  # a wall (0.29 m²): its west end was hit just beyond, not its east
    hits = (data == 100) * 9
    hits[4, 5], hits[5, 5], hits[0, 0], hits[8, 9] = 2, 1, 3, 1  # (0, 0): nothing there
    grid = OccupancyGrid(data, 0.05)
    grown = (guarded_map(grid, hits=hits).data == 100) & (data != 100)
    assert np.array_equal(np.argwhere(grown), [[4, 5], [5, 5], [8, 9]])
    without = (guarded_map(grid).data == 100) & (data != 100)  # no hits: the geometry alone
    assert without[3:6, 3:6].sum() == 8 and without[7:11, 68].all() and without[7:11, 9].all()
    assert not without[:, 11:67].any()
    # a leg hit just beyond two of its faces: the corner between them grows too
    hits[4, 5], hits[5, 4] = 2, 1
    grown = (guarded_map(grid, hits=hits).data == 100) & (data != 100)
    assert np.array_equal(np.argwhere(grown[:7, :7]), [[4, 5], [5, 4], [5, 5]])
    with pytest.raises(ConfigError):
        guarded_map(grid, hits=hits[:5])


def test_the_cleaning_navigator_keeps_one_margin_on_the_estimate_and_more_in_the_plan_on_truth():
    # on the wall-aligned estimate, the controller, the blockage checks and the room plans
    # all keep the same margin from the walls (the robot runs a little beyond it, and the
    # first ring of cells along a wall is cleaned only from under a centimetre away); on
    # the true pose the plan keeps a few millimetres more than the controller
    from cleanbot.mission.cleaning import cleaning_navigator, guarded_map

    grid, _ = _two_rooms()
    grid.data[20, 60] = 100  # a leg: the guarded map grows it
    io = SimpleNamespace()
    nav, params = cleaning_navigator(io, grid, ROBOT, pose_source=SimpleNamespace())
    assert nav.controller.params.footprint_margin == params.clearance_margin == 0.005
    assert params.overlap == pytest.approx(CoverageParams().overlap + 0.02)  # lanes overlap more
    assert nav.params.footprint_margin == 0.005
    assert np.array_equal(nav.grid.data, guarded_map(grid).data)
    nav, params = cleaning_navigator(io, grid, ROBOT)
    assert nav.controller.params.footprint_margin == 0.004
    assert params.clearance_margin == 0.008 and params.overlap == CoverageParams().overlap
    assert nav.grid is grid
