"""Cleaning named rooms one after another: plan each room's zig-zag on what is still dirty,
drive it, and track what the cleaning strip covered along the path the robot drove (as
its pose source tells it; a mission measures the true path's cleaning beside it)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from cleanbot.core.errors import CleanbotError, ConfigError

__all__ = ["RoomResult", "CleaningHead", "zone_coverage", "true_floor_coverage", "clean_rooms",
           "open_spot", "still_to_clean", "cleaning_navigator", "guarded_map", "marked_keepout"]


class CleaningHead:
    """Whether the brushes run: off while the robot drives to a room, on while it cleans.
    Whatever tracks the cleaned cells stamps the robot's path only while ``on``."""

    def __init__(self, on: bool = False) -> None:
        self.on = on


@dataclass
class RoomResult:
    name: str
    coverage: float  # of what the strip can reach in the room (the coverage metric's A)
    succeeded: bool
    reasons: list[str] = field(default_factory=list)
    skipped: list[dict] = field(default_factory=list)  # narrow spaces left out
    distance: float = 0.0
    error: str | None = None


def zone_coverage(grid, zone: np.ndarray, cleaned: np.ndarray, robot, keepout=()) -> float:
    """Cleaned share of what the cleaning strip can reach in ``zone`` (a map mask): the
    zone's free cells within half a cleaning width of where the robot's centre may go,
    outside the ``keepout`` zones (no-go zones, drop-offs the cliff sensors found)."""
    from cleanbot.coverage.regions import coverage_regions
    from cleanbot.maps.layers.keepout import as_zones, rasterize_zones

    keep = as_zones(keepout)
    reg = coverage_regions(grid.free_mask(), zone, grid.resolution,
                           body_radius=robot.body_radius, cleaning_width=robot.cleaning_width,
                           keepout=rasterize_zones(keep, grid) if keep else None)
    part = cleaned[reg.window.slices]
    return float((part & reg.A).sum() / max(1, int(reg.A.sum())))


def true_floor_coverage(grid, cleaned: np.ndarray, truth, floor: np.ndarray, robot) -> float:
    """Cleaned share of what the cleaning strip can reach of the true ``floor``.

    ``floor`` is a mask on the cells of the ground-truth grid ``truth`` (e.g. its free
    cells the robot can reach from its dock, drop-offs excluded); ``cleaned`` a mask on the
    cells of the robot's map ``grid``, sampled at the truth's cell centres. Unlike
    :func:`zone_coverage` on the robot's own map, neither a wall drawn too thick nor floor
    beyond a drop-off that only the cliff sensors can find changes what counts.
    """
    from cleanbot.coverage.regions import coverage_regions
    from cleanbot.exploration.evaluation import sample_like
    from cleanbot.maps.grid import OccupancyGrid

    floor = np.asarray(floor, bool)
    reg = coverage_regions(floor, floor, truth.resolution, body_radius=robot.body_radius,
                           cleaning_width=robot.cleaning_width)
    marks = OccupancyGrid(np.where(cleaned, 100, 0).astype(np.int8), grid.resolution,
                          grid.origin)
    done = sample_like(marks, truth)[reg.window.slices] == 100
    return float((done & reg.A).sum() / max(1, int(reg.A.sum())))


def open_spot(grid, mask: np.ndarray):
    """The free cell of ``mask`` farthest from any obstacle (a good goal for "go to room")."""
    from scipy import ndimage

    free = grid.free_mask()
    clearance = ndimage.distance_transform_edt(free)
    cand = np.where(mask & free, clearance, -1.0)
    if cand.max() <= 0:
        raise ConfigError("the room has no free cell")
    r, c = np.unravel_index(int(np.argmax(cand)), cand.shape)
    return grid.cell_to_world(r, c)


def still_to_clean(mask: np.ndarray, cleaned: np.ndarray, width_cells: float) -> np.ndarray:
    """The part of ``mask`` a room's plan covers: all of it but the cleaned areas at least
    two cleaning widths (``width_cells``, in cells) across.

    A strip the robot cleaned on its way through — a detour round a person, a transit
    with the brushes on — is left in: cut out, it would leave slivers on both sides
    narrower than the robot, which no lane reaches, and the rest of the room unplanned.

    >>> m = np.ones((30, 30), bool); c = np.zeros_like(m)
    >>> c[:, 10:14] = True                   # a transit strip four cells wide
    >>> int(still_to_clean(m, c, 6).sum())   # re-planned whole
    900
    >>> c[:, :20] = True                     # two thirds of the room cleaned
    >>> int(still_to_clean(m, c, 6).sum())
    300
    """
    from scipy import ndimage

    r = max(1, int(math.ceil(width_cells)))
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    disc = xx * xx + yy * yy <= r * r
    # opening: what a disc two widths across fits into; the border counts as cleaned so
    # that a cleaned area against the map's edge is not shrunk by it
    wide = ndimage.binary_opening(np.pad(cleaned, r + 1, constant_values=True), disc)
    wide = wide[r + 1 : -(r + 1), r + 1 : -(r + 1)] & cleaned
    return mask & ~wide


def clean_rooms(nav, grid, robot, rooms: Sequence[tuple[str, np.ndarray]], *, cleaned,
                keepout=(), on_room: Callable[[RoomResult], None] | None = None,
                on_plan: Callable | None = None, head: CleaningHead | None = None,
                params=None, retry: bool = True,
                on_retry: Callable[[RoomResult], None] | None = None,
                tracker=None, aim: bool = True, plan_grid=None) -> list[RoomResult]:
    """Clean ``rooms`` (name, map mask) in the given order with ``nav``.

    ``cleaned`` is the map-sized mask of cells already clean (updated by whoever tracks the
    robot's path — along the pose the navigator drives on, which is all a robot knows —
    e.g. a :class:`~cleanbot.coverage.tracker.CoverageTracker` on the navigator's control
    cycle); each room is planned on its cells that are still dirty, so
    a resumed or repeated job does not clean twice. ``on_plan(plan)`` is called with each
    room's plan before it is driven, ``on_room(result)`` after each room. With a ``head``,
    the brushes are off on the way to each room's first lane and on along its route.
    ``params`` are the planner's :class:`~cleanbot.coverage.planner.CoverageParams`.
    ``plan_grid`` is the map the routes are planned on, if not ``grid`` (the cleaning
    navigator's :func:`guarded_map`); coverage is always measured on ``grid``.
    ``tracker`` is the map-sized :class:`~cleanbot.coverage.tracker.CoverageTracker` that
    fills ``cleaned``, if any: with it, the stretches of each room's route left unclean
    are driven again (the mop-up of :func:`~cleanbot.mission.coverage_execution.execute_plan`),
    moved towards what they left unclean with ``aim`` — right up to where the body may
    come by the map, so only on a pose the map agrees with to the millimetre (ground
    truth): on a localizer's estimate, and a SLAM map whose table legs may sit a cell
    off, the stretches are driven again as planned.

    With ``retry``, a room whose route could not be driven to its end (someone stood in
    the way) is tried once more after all the others, on what is still dirty in it — by
    then whoever blocked it has usually moved on; ``on_retry(result)`` follows with the
    room's updated result (reasons, distance and coverage of both tries).
    """
    results = []
    fell = False
    for name, mask in rooms:
        res = RoomResult(name=name, coverage=0.0, succeeded=False)
        _clean_room(nav, grid, robot, res, mask, cleaned, keepout, on_plan, head, params,
                    tracker, aim, plan_grid=plan_grid)
        results.append(res)
        if on_room is not None:
            on_room(res)
        fell = bool(getattr(nav.io, "done", False))
        if fell:
            break  # the robot fell: nothing more to do
    if not retry or fell:
        return results
    masks = dict(rooms)
    for res in results:
        if res.succeeded or res.error is not None:
            continue
        again = RoomResult(name=res.name, coverage=0.0, succeeded=False)
        _clean_room(nav, grid, robot, again, masks[res.name], cleaned, keepout, on_plan,
                    head, params, tracker, aim, leftover=True, plan_grid=plan_grid)
        res.reasons += ["retry"] + again.reasons + ([again.error] if again.error else [])
        res.distance += again.distance
        res.coverage = again.coverage
        res.succeeded = again.succeeded
        if on_retry is not None:
            on_retry(res)
        if getattr(nav.io, "done", False):
            break
    return results


def _clean_room(nav, grid, robot, res: RoomResult, mask, cleaned, keepout, on_plan, head,
                params, tracker=None, aim: bool = True, leftover: bool = False,
                plan_grid=None) -> None:
    """Plan ``mask`` minus what is ``cleaned`` (:func:`still_to_clean`), drive it, and
    fill in ``res``. With ``leftover`` (a second try), a rest of which nothing is floor
    the robot can reach is a room done, not a failure."""
    from cleanbot.coverage.planner import plan_coverage
    from cleanbot.coverage.zone import CoverageError
    from cleanbot.mission.coverage_execution import execute_plan, try_drive

    # the drop-offs and bumps the navigator marked while cleaning the rooms before count
    keepout = marked_keepout(nav, keepout)
    try:
        start = nav.pose if nav.pose is not None else None
        todo = still_to_clean(mask, cleaned, robot.cleaning_width / grid.resolution)
        plan = plan_coverage(grid if plan_grid is None else plan_grid, todo, robot,
                             start=start, keepout=keepout, params=params)
    except CoverageError as e:
        if leftover:
            res.succeeded = True  # what is still dirty lies where the body cannot go
        else:
            res.error = str(e)
    except CleanbotError as e:
        res.error = str(e)
    else:
        res.skipped = [s.as_dict() for s in plan.skipped]
        if on_plan is not None:
            on_plan(plan)
        if head is not None:
            head.on = False
            try_drive(nav, plan.start)  # to the first lane, brushes off
            head.on = True
        view = tracker.view(plan.regions.window) if tracker is not None else None
        run = execute_plan(nav, plan, view, grid=grid, aim=aim)
        if head is not None:
            head.on = False
        res.succeeded = run.succeeded
        res.reasons = list(run.reasons)
        res.distance = run.distance
    res.coverage = zone_coverage(grid, mask, cleaned, robot, keepout)


def marked_keepout(nav, keepout=()) -> list:
    """``keepout`` and the drop-offs and bumps ``nav`` has marked since (its keepout
    zones named ``cliff:…`` and ``bump…``): what a room's cleaning leaves out."""
    return list(keepout) + [z for z in getattr(nav, "keepout_zones", ())
                            if z.name.startswith(("cliff:", "bump"))]


def cleaning_navigator(robot_io, grid, robot, *, keepout=(), pose_source=None,
                       margin: float | None = None, align_walls: bool = True, hits=None):
    """A coverage navigator and the matching planner parameters.

    ``margin`` is how far (m) the body keeps from walls, beyond its radius, in the plan,
    the controller and the blockage checks alike: a few millimetres on the true pose; on a
    localizer's estimate (``pose_source``), what is left of its error has to fit in it
    too. With ``align_walls`` the estimate is first corrected on the walls the lidar sees,
    heading and position on the whole room's, then position on those next to the robot
    (:class:`~cleanbot.mission.pose_sources.WallAlignedPose`), which leaves a few
    millimetres next to long walls; the navigator then drives on :func:`guarded_map`
    (``nav.grid``: plan the rooms on it too), which keeps it a cell farther from what a
    SLAM map draws least surely — small obstacles and the ends of walls (``hits``: how
    many scans hit each cell, when the map's mapper counted them) — while the alignment
    uses the map itself. On an estimate the lanes also overlap more.
    """
    from dataclasses import replace

    from cleanbot.coverage.planner import CoverageParams
    from cleanbot.mission.coverage_execution import (
        coverage_dwa_params,
        coverage_navigator,
        coverage_navigator_params,
    )
    from cleanbot.mission.pose_sources import WallAlignedPose

    drive_grid = grid
    aligned = pose_source is not None and align_walls
    if aligned:
        pose_source = WallAlignedPose(pose_source, grid, robot)
        drive_grid = guarded_map(grid, hits=hits)
    if margin is None:
        margin = 0.004 if pose_source is None else 0.005 if align_walls else 0.025
    res = grid.resolution
    nav = coverage_navigator(
        robot_io, drive_grid, robot, keepout=keepout, pose_source=pose_source,
        params=coverage_navigator_params(robot, res, footprint_margin=margin, max_recoveries=3),
        dwa=coverage_dwa_params(robot, res, footprint_margin=margin),
    )
    defaults = CoverageParams()
    if not aligned:
        plan_margin = max(defaults.clearance_margin, margin + 0.004)
    else:
        # on the wall-aligned estimate the plan keeps just the margin; its edge pass runs
        # about 3 mm beyond it (see ``_boundary_loops``: 8.3 mm from a straight wall at a
        # 5 mm margin, the robot 8.5 mm median), and the first ring of cells along a wall
        # (centres 2.5 cm from it, 1 cm beyond the strip of a body touching it) is only
        # cleaned from less than a centimetre away. 4 mm more left that ring half dirty
        plan_margin = margin
    # on an estimate the lanes overlap 2 cm more: two neighbours driven a centimetre off
    # the true pose in opposite directions still meet (measured on seeds 0-5 of the home
    # mission: 0.3 points more of the floor cleaned, in the same simulated time)
    overlap = defaults.overlap + (0.02 if pose_source is not None else 0.0)
    return nav, replace(defaults, clearance_margin=plan_margin, overlap=overlap)


def guarded_map(grid, *, small_area: float = 0.25, hits: np.ndarray | None = None):
    """``grid`` with its least sure obstacles grown by one cell into free space.

    A SLAM map places a long wall to the millimetre where the lidar sees it (and a pose
    aligned on it is as good), but a table leg seen from a few sides, a small table or
    the end of a wall (a door jamb) may sit a cell off. Grown all round are the obstacles
    of at most ``small_area`` m² (8-connected occupied cells). The convex ends and corners
    of larger ones — occupied cells with five or more free cells among their eight
    neighbours and at most two occupied side neighbours, not on opposite sides (the
    middle of a wall one cell thick is not an end) — grow outwards only: into the free
    neighbours within about 50° of the direction from the occupied cells around them (5 × 5)
    to the end. A wall is lengthened by a cell, not thickened where it ends, since its
    faces are placed as surely there as along the rest of it (a robot cleaning along a
    wall up to a door keeps to it to the end).

    With ``hits`` (how many scans hit each cell of ``grid``, as
    :attr:`~cleanbot.slam.occupancy.LogOddsMap.hits` counts them) the obstacles grow only
    into the free cells that a scan hit at least once: those their surface reaches into,
    seen through more often than hit (a free cell no scan ever ended in was seen through
    every time), and into the corner cells between two such sides of an obstacle cell,
    which its corner most likely reaches too, seldom hit as they are. On the home
    mission this keeps the legs, jambs and corners the robot can reach inside the
    guarded map, with a third fewer cells grown.

    >>> from cleanbot.maps.grid import OccupancyGrid
    >>> d = np.zeros((7, 9), np.int8); d[3, 2] = 100        # a leg
    >>> d[1:6, 6] = 100                                     # a thin wall: its two ends
    >>> g = guarded_map(OccupancyGrid(d, 0.05), small_area=0.01)
    >>> (g.data == 100).astype(int)
    array([[0, 0, 0, 0, 0, 1, 1, 1, 0],
           [0, 0, 0, 0, 0, 0, 1, 0, 0],
           [0, 1, 1, 1, 0, 0, 1, 0, 0],
           [0, 1, 1, 1, 0, 0, 1, 0, 0],
           [0, 1, 1, 1, 0, 0, 1, 0, 0],
           [0, 0, 0, 0, 0, 0, 1, 0, 0],
           [0, 0, 0, 0, 0, 1, 1, 1, 0]])
    """
    from scipy import ndimage

    from cleanbot.maps.grid import OccupancyGrid

    occ = grid.occupied_mask()
    free = grid.free_mask()
    if not occ.any():
        return grid
    ring = np.ones((3, 3), bool)
    labels, n = ndimage.label(occ, structure=ring)
    sizes = np.bincount(labels.ravel())[1:] * grid.resolution**2
    small = np.isin(labels, np.flatnonzero(sizes <= small_area) + 1)
    free_near = ndimage.convolve(free.astype(np.int32), ring.astype(np.int32), mode="constant")
    o = np.pad(occ, 1)
    north, south = o[2:, 1:-1], o[:-2, 1:-1]
    east, west = o[1:-1, 2:], o[1:-1, :-2]
    sides = north.astype(int) + south + east + west
    end = occ & (free_near >= 5) & (sides <= 2) & ~(north & south) & ~(east & west) & ~small
    add = ndimage.binary_dilation(small, structure=ring)
    # outwards from each end: away from the mean offset of the occupied cells around it
    k = np.arange(-2, 3, dtype=float)
    occ_f = occ.astype(float)
    er, ec = np.nonzero(end)
    n = ndimage.correlate(occ_f, np.ones((5, 5)), mode="constant")[er, ec]  # >= 1: itself
    dr = -ndimage.correlate(occ_f, np.repeat(k[:, None], 5, axis=1), mode="constant")[er, ec] / n
    dc = -ndimage.correlate(occ_f, np.repeat(k[None, :], 5, axis=0), mode="constant")[er, ec] / n
    norm = np.hypot(dr, dc)
    h, w = occ.shape
    for oy, ox in ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)):
        cos = (dr * oy + dc * ox) / np.maximum(norm * math.hypot(oy, ox), 1e-12)
        pick = (cos >= 0.6) | (norm < 1e-6)  # no direction to tell: all round
        r, c = er[pick] + oy, ec[pick] + ox
        inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
        add[r[inside], c[inside]] = True
    add &= free
    if hits is not None:
        if hits.shape != occ.shape:
            raise ConfigError(f"hits of shape {hits.shape} for a map of shape {occ.shape}")
        grown = add
        add = grown & (hits > 0)
        # a corner cell between two grown sides of an obstacle cell: the obstacle reaches
        # past both faces, so its corner most likely reaches into it too, though a scan
        # seldom ends in a corner that small
        g = np.pad(add, 1)  # ``o`` is ``occ`` padded alike
        for oy, ox in ((-1, -1), (-1, 1), (1, -1), (1, 1)):
            diag = o[1 + oy:h + 1 + oy, 1 + ox:w + 1 + ox]
            side_r = g[1 + oy:h + 1 + oy, 1:w + 1]
            side_c = g[1:h + 1, 1 + ox:w + 1 + ox]
            add |= grown & diag & side_r & side_c
    data = grid.data.copy()
    data[add] = 100
    return OccupancyGrid(data, grid.resolution, grid.origin)
