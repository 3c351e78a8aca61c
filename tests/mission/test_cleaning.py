"""Cleaning rooms one after another (the mission's clean step), with a scripted navigator."""

from types import SimpleNamespace

import numpy as np

from cleanbot.core.geometry import Pose2D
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
