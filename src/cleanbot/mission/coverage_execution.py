"""Driving a coverage plan (the thesis's Algorithm 3, Part III) and measuring what it cleaned.

The robot is taken to the plan's start with ``navigate_to``, then the whole route —
lanes, links, transits and edge pass — is handed to the navigator's ``follow_path`` as one
continuous motion (no stop at every waypoint): the navigator drives it with its local
controller, goes round whatever it senses on the route and rejoins it. If the navigator
gives up part-way (a blocked stretch, a timeout), the run resumes from the first point of
the route beyond where the robot got to, a few times at most. What was cleaned is measured
all along from the robot's real path (:class:`~cleanbot.coverage.tracker.CoverageTracker`
hooked onto the navigator's control cycle).

The navigator is anything with ``navigate_to(Pose2D)`` and ``follow_path(xy)`` returning
results with ``succeeded``, ``reason``, ``driven``, ``distance``, ``duration`` and
``collisions`` (:class:`~cleanbot.mission.navigator.Navigator`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cleanbot.core.geometry import Pose2D
from cleanbot.coverage.tracker import CoverageTracker

__all__ = ["CoverageRun", "execute_plan", "coverage_navigator", "coverage_dwa_params",
           "coverage_navigator_params", "StaticHitFilter", "try_drive"]


def coverage_dwa_params(robot, resolution: float = 0.05, *, footprint_margin: float = 0.004,
                        **overrides):
    """Local-controller settings for tight zig-zags and wall-following edge passes.

    The path tracker first (pure pursuit of a point 0.15 m ahead, stopping and turning on
    the spot at lane ends), short rollouts for the sampled fallback (so that arcs do not
    score well on the next lane), a strong pull onto the path and a weak push away from
    walls (the plan keeps its own clearance), and the exact footprint test: the body may
    come within ``footprint_margin`` of a wall, as the plan's edge pass needs, but not
    onto it. ``resolution`` is accepted for symmetry with the planner's settings.
    """
    from cleanbot.control.dwa import DWAParams

    kw = dict(lookahead=0.15, sim_time=0.8, rotate_to_heading=0.6, path_scale=4.0,
              corner_tolerance=0.005,
              obstacle_scale=0.1, lethal_cost=254, tracking=True,
              footprint_margin=float(footprint_margin))
    kw.update(overrides)
    return DWAParams.from_robot(robot, **kw)


def coverage_navigator_params(robot, resolution: float = 0.05, *,
                              footprint_margin: float = 0.004, **overrides):
    """Navigator settings for coverage: costmaps inflated by distance to obstacle cell
    edges, A* that keeps the robot's centre ``footprint_margin`` beyond its radius from
    them, the map's own walls seen again by the lidar ignored, the exact footprint test
    for blockages, a short wait for people and pets before driving round them (longer
    than a person waits before turning back, so the two do not both give up at once), and
    whatever unseen the bumper meets marked and backed off from."""
    from cleanbot.coverage.planner import transit_params
    from cleanbot.maps.layers.inflation import InflationLayerParams
    from cleanbot.mission.navigator import NavigatorParams

    kw = dict(astar=transit_params(robot, resolution, margin=footprint_margin + 0.001),
              inflation=InflationLayerParams(measure_to_edge=True),
              ignore_static_hits=1.5 * resolution, footprint_margin=float(footprint_margin),
              blocked_wait=5.0, max_recoveries=4, mark_bumps=True)
    kw.update(overrides)
    return NavigatorParams(**kw)


class StaticHitFilter:
    """A costmap wrapper that drops lidar beams ending on a wall the map already has.

    A wall face on a cell border is hit a centimetre in front of it or behind it at random
    (range noise), so the obstacle layer keeps marking the free cell in front of every
    wall, and the inflation then pushes the robot a cell further from every wall than
    the map requires — a band along every wall that an edge pass could never clean.
    Beams whose end point lies within ``tolerance`` of an occupied map cell's centre are
    the map's own walls seen again; they are set to ``nan`` (ignored: neither marking nor
    clearing). Everything else — people, pets, moved chairs — goes through unchanged.
    """

    def __init__(self, costmap, grid, tolerance: float | None = None) -> None:
        from scipy import ndimage

        self._inner = costmap
        self._grid = grid
        occ = grid.occupied_mask()
        self._dist = ndimage.distance_transform_edt(~occ) * grid.resolution if occ.any() \
            else np.full(occ.shape, np.inf)
        self.tolerance = 1.2 * grid.resolution if tolerance is None else float(tolerance)

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def _filter(self, obs):
        from dataclasses import replace

        from cleanbot.maps.costmap import ScanObservation

        scan, pose = obs.scan, obs.sensor_pose
        r = np.asarray(scan.ranges, float)
        ok = np.isfinite(r) & (r >= scan.range_min) & (r < scan.range_max)
        if not ok.any():
            return obs
        a = scan.angle_min + scan.angle_increment * np.arange(len(r))
        th = pose.theta + a[ok]
        x = pose.x + r[ok] * np.cos(th)
        y = pose.y + r[ok] * np.sin(th)
        rr, cc = self._grid.world_to_cell(x, y)
        inside = self._grid.in_bounds(rr, cc)
        near = np.zeros(len(x), bool)
        near[inside] = self._dist[rr[inside], cc[inside]] <= self.tolerance
        if not near.any():
            return obs
        new = r.copy()
        idx = np.flatnonzero(ok)[near]
        new[idx] = np.nan
        return ScanObservation(replace(scan, ranges=new), pose)

    def update(self, robot_pose=None, *observations):
        from cleanbot.maps.costmap import ScanObservation

        obs = [o if isinstance(o, ScanObservation) else ScanObservation(*o)
               for o in observations]
        return self._inner.update(robot_pose, *(self._filter(o) for o in obs))


def coverage_navigator(robot_io, grid, robot, *, keepout=(), tracker=None, dwa=None,
                       params=None, filter_static_hits: bool = True, pose_source=None):
    """A :class:`~cleanbot.mission.navigator.Navigator` set up for coverage: the
    controller of :func:`coverage_dwa_params`, the settings of
    :func:`coverage_navigator_params` (costmaps that ignore the map's own walls seen
    again by the lidar unless ``filter_static_hits`` is off), and ``tracker`` on its
    control cycle."""
    from dataclasses import replace

    from cleanbot.mission.navigator import Navigator

    if params is None:
        params = coverage_navigator_params(robot, grid.resolution)
    if not filter_static_hits:
        params = replace(params, ignore_static_hits=None)
    return Navigator(robot_io, grid, robot, keepout=keepout, params=params,
                     dwa=dwa or coverage_dwa_params(robot, grid.resolution),
                     pose_source=pose_source,
                     on_cycle=tracker.on_cycle if tracker is not None else None)


@dataclass(eq=False)
class CoverageRun:
    """The outcome of driving a plan: ``coverage`` of ``A`` from the real path."""

    coverage: float
    cleaned: np.ndarray  # cells of the plan's window
    first_time: np.ndarray  # s at which each cell was first cleaned (nan: never)
    driven: np.ndarray  # (N, 2)
    distance: float  # m
    duration: float  # simulated s
    collisions: int
    succeeded: bool
    reasons: list[str] = field(default_factory=list)
    resumes: int = 0

    def summary(self) -> dict:
        return {
            "coverage": round(self.coverage, 4),
            "distance_m": round(self.distance, 2),
            "duration_s": round(self.duration, 1),
            "collisions": int(self.collisions),
            "succeeded": bool(self.succeeded),
            "reasons": list(self.reasons),
            "resumes": int(self.resumes),
        }


def _resume_index(route: np.ndarray, driven: np.ndarray, start: int, tol: float = 0.12,
                  gap: int = 20) -> int:
    """Where to pick the route up again: the first stretch of at least ``gap`` route
    points (from ``start`` on) that the robot never passed within ``tol``; ``len(route)``
    when there is none."""
    from scipy.spatial import cKDTree

    if len(driven) == 0:
        return start
    d, _ = cKDTree(driven).query(route[start:], distance_upper_bound=tol)
    missed = np.concatenate([[0], (~np.isfinite(d)).astype(np.int8), [0]])
    edges = np.diff(missed)
    s = np.flatnonzero(edges == 1)
    e = np.flatnonzero(edges == -1)
    long_ = np.flatnonzero(e - s >= gap)
    return start + int(s[long_[0]]) if len(long_) else len(route)


def _reached_index(route: np.ndarray, driven: np.ndarray, start: int) -> int:
    """How far along ``route`` (from ``start``) a robot got that drove ``driven``: the
    progress index the navigator keeps (closest point of the next 0.6 m, never back)."""
    from cleanbot.core.geometry import Pose2D as _P
    from cleanbot.mission.navigator import _advance

    k = start
    for x, y in driven[::2]:
        k = _advance(route, k, _P(float(x), float(y)))
    return k


def _unclean_stretches(route: np.ndarray, tracker: CoverageTracker, target: np.ndarray,
                       pose: Pose2D, *, min_missed: int = 3, min_points: int = 3,
                       gap: int = 6, pad: int = 3, max_stretches: int = 40,
                       spans: bool = False) -> list:
    """Stretches of ``route`` whose cleaning strip still holds at least ``min_missed``
    unclean ``target`` cells around a point, for at least ``min_points`` points (runs
    closer than ``gap`` points merged, ``pad`` points added at both ends), in a greedy
    nearest-first order from ``pose``, each in the route's direction (with ``spans``,
    their ``(first, last)`` route indices instead)."""
    from scipy import ndimage

    miss = (target & ~tracker.cleaned).astype(np.int32)
    if not miss.any() or len(route) < 2:
        return []
    rad = tracker.radius_cells
    k = int(np.ceil(rad))
    yy, xx = np.mgrid[-k : k + 1, -k : k + 1]
    disc = (xx * xx + yy * yy <= rad * rad).astype(np.int32)
    near = ndimage.convolve(miss, disc, mode="constant")
    mx, my = tracker._to_cells(route[:, 0], route[:, 1])
    c = np.floor(mx).astype(int)
    r = np.floor(my).astype(int)
    inside = (r >= 0) & (c >= 0) & (r < near.shape[0]) & (c < near.shape[1])
    need = np.zeros(len(route), bool)
    need[inside] = near[r[inside], c[inside]] >= min_missed
    if not need.any():
        return []
    # close short gaps, then take the runs
    idx = np.flatnonzero(need)
    runs = []
    s = e = int(idx[0])
    for i in idx[1:]:
        if i - e <= gap:
            e = int(i)
        else:
            runs.append((s, e))
            s = e = int(i)
    runs.append((s, e))
    runs = [(max(0, a - pad), min(len(route) - 1, b + pad)) for a, b in runs
            if b - a + 1 >= min_points]
    out = []
    at = np.array([pose.x, pose.y])
    while runs and len(out) < max_stretches:
        d = [np.hypot(*(route[a] - at)) for a, _ in runs]
        i = int(np.argmin(d))
        a, b = runs.pop(i)
        out.append((a, b) if spans else route[a : b + 1])
        at = route[b]
    return out


def _clear_route(nav, route: np.ndarray, slack: float = 0.0015, *,
                 static: bool = False) -> np.ndarray:
    """``route`` with the points that come nearer to the map's obstacles than the
    controller lets the body come (its exact footprint radius, plus ``slack``) moved out
    to that distance — where the plan rounds a table leg on cell centres, a few
    millimetres inside the body — so that the controller and the navigator's blockage
    test do not refuse the route there and detour round the leg. With ``static``, on the
    map and the keepout zones alone (the drop-offs and bumps marked so far included), not
    on what the lidar senses now. A navigator without a global costmap or an exact
    footprint test gets the route unchanged."""
    from cleanbot.control.dwa import push_clear

    controller = getattr(nav, "controller", None)
    costmap = getattr(nav, "global_costmap", None)
    radius = getattr(getattr(controller, "params", None), "clearance_radius", 0.0)
    if costmap is None or not radius:
        return route
    cm = nav.static_costmap() if static else costmap.costmap
    return push_clear(cm.data, cm.resolution, (cm.origin.x, cm.origin.y), route,
                      radius + slack)


def _reachable(nav, route: np.ndarray, min_gap: int = 10, margin: int = 4) -> np.ndarray:
    """Which points of ``route`` to drive: those the navigator can get to on the map and
    the keepout zones (all, for a navigator that cannot tell). Runs of fewer than
    ``min_gap`` points it cannot get to (a bump mark across a lane) are kept — the
    navigator drives round them; before a longer one (floor beyond a drop-off),
    ``margin`` more points are left out, so that a piece does not end against it."""
    test = getattr(nav, "reachable_points", None)
    ok = np.ones(len(route), bool) if test is None else np.asarray(test(route), bool)
    if ok.all():
        return ok
    edges = np.diff(np.concatenate([[1], ok.astype(np.int8), [1]]))
    starts, ends = np.flatnonzero(edges == -1), np.flatnonzero(edges == 1)
    out = np.ones(len(route), bool)
    for a, b in zip(starts, ends, strict=True):
        if b - a >= min_gap:
            out[max(0, a - margin) : min(len(route), b + margin)] = False
    return out


def _aim_stretch(stretch: np.ndarray, tracker: CoverageTracker, target: np.ndarray, *,
                 reach: float = 0.13, max_shift: float = 0.05, along: float = 0.06,
                 smooth: int = 3) -> np.ndarray:
    """``stretch`` moved sideways towards the unclean ``target`` cells beside it, so that
    driving it again cleans them: each point moves along its normal until the farthest
    unclean cell abreast of it (within ``along`` m ahead or behind, on the side most of
    them lie) is within ``reach`` of it, by at most ``max_shift``; the shifts are smoothed
    over ``2 * smooth + 1`` points. Driving the same line again would miss a cell that the
    line passes at the very edge of the strip (or just beyond it) again."""
    from scipy.spatial import cKDTree

    miss = target & ~tracker.cleaned
    if len(stretch) < 2 or not miss.any():
        return stretch
    rr, cc = np.nonzero(miss)
    g = tracker.grid
    ox, oy, res = g.origin.x, g.origin.y, g.resolution
    cells = np.column_stack([ox + (cc + tracker.c0 + 0.5) * res,
                             oy + (rr + tracker.r0 + 0.5) * res])
    tree = cKDTree(cells)
    tan = np.gradient(stretch, axis=0)
    tan /= np.maximum(np.hypot(tan[:, 0], tan[:, 1]), 1e-12)[:, None]
    nrm = np.column_stack([-tan[:, 1], tan[:, 0]])
    shift = np.zeros(len(stretch))
    for i, near in enumerate(tree.query_ball_point(stretch, reach + max_shift + along)):
        if not near:
            continue
        rel = cells[near] - stretch[i]
        ahead = rel @ tan[i]
        lat = (rel @ nrm[i])[np.abs(ahead) <= along]
        if len(lat) == 0:
            continue
        side = 1.0 if np.count_nonzero(lat > 0) >= np.count_nonzero(lat < 0) else -1.0
        need = np.abs(lat[lat * side >= 0]).max() - reach
        shift[i] = side * min(max(need, 0.0), max_shift)
    if not shift.any():
        return stretch
    k = 2 * smooth + 1
    shift = np.convolve(np.pad(shift, smooth, mode="edge"), np.ones(k) / k, mode="valid")
    return stretch + shift[:, None] * nrm


def try_drive(nav, target):
    """``nav.follow_path(target)`` (a path) or ``nav.navigate_to(target)`` (a pose), or
    ``None`` when the end lies where the navigator will not go (inside a bump or drop-off
    mark made since the plan: the cliff sensors may find the stairs on the way to a room's
    first lane)."""
    from cleanbot.core.errors import GoalOccupied, GoalOutsideMap

    try:
        if isinstance(target, Pose2D):
            return nav.navigate_to(target)
        return nav.follow_path(target)
    except (GoalOccupied, GoalOutsideMap):
        return None


def execute_plan(nav, plan, tracker: CoverageTracker | None = None, *, grid=None,
                 max_resumes: int = 8, spacing: float = 0.05, skip: float = 0.5,
                 mop_up: bool | int = 3, aim: bool = True) -> CoverageRun:
    """Drive ``plan`` (a :class:`~cleanbot.coverage.planner.CoveragePlan`) with ``nav``.

    The route is driven in the pieces the robot can reach on the map and the keepout
    zones (:meth:`~cleanbot.mission.navigator.Navigator.reachable_points`, asked again
    after every blockage: floor beyond a drop-off found meanwhile is left out). When the
    navigator gives up part-way, the route is resumed ``skip`` m beyond where the robot
    got to (the navigator's own progress, detours that rejoined the route included); after
    ``max_resumes`` resumes in a row that got nowhere the rest of the route is given up.
    ``tracker`` must be the one hooked onto ``nav`` (``on_cycle=tracker.on_cycle``), or a
    :meth:`~cleanbot.coverage.tracker.CoverageTracker.view` of it; it measures the
    cleaning. Without one, coverage is measured on ``grid`` (the map) from the
    driven paths the navigator returns.

    With ``mop_up`` rounds (and a tracker), the stretches of the route whose cleaning strip
    is still partly unclean after the route (skipped round a person, a detour, a resume)
    are driven again afterwards, nearest first, until a round gains next to nothing
    (``False``: none) — with ``aim``, each moved sideways towards the cells it left unclean
    (:func:`_aim_stretch`), within the body's clearance of the map's obstacles.
    """
    from cleanbot.core.errors import ConfigError

    if tracker is None and grid is None:
        raise ConfigError("execute_plan needs a coverage tracker or the map (grid=)")
    from cleanbot.mission.navigator import densify

    reg = plan.regions
    results = []
    # a start marked since the plan (a drop-off found on the way) is left out: the route
    # is then joined at its first point the robot can get to
    to_start = try_drive(nav, Pose2D(plan.start.x, plan.start.y, plan.start.theta))
    if to_start is not None:
        results.append(to_start)
    route = _clear_route(nav, densify(np.asarray(plan.route, float), spacing))
    k = 0
    resumes = total_resumes = 0
    step = int(round(skip / spacing))
    route_done = last_ok = False
    # the route is driven in the pieces the robot can get to on the map and the keepout
    # zones: floor beyond a drop-off the cliff sensors found since the plan was made (the
    # map shows it as floor) is left out rather than tried again and again
    reach = _reachable(nav, route)
    if to_start is None or to_start.reason != "fell":
        while True:
            ahead = np.flatnonzero(reach[k:])
            if len(ahead) == 0:
                # the rest lies beyond a drop-off: done if the piece before it was driven
                route_done = last_ok
                break
            k += int(ahead[0])
            cut = np.flatnonzero(~reach[k:])
            end = k + int(cut[0]) if len(cut) else len(route)
            rest = route[k:end]
            if len(rest) < 2:
                k = end
                continue
            res = try_drive(nav, rest)
            if res is None:  # the piece's end lies in a mark the sensors made: skip it
                last_ok = False
                k = end
                continue
            results.append(res)
            last_ok = bool(res.succeeded)
            if res.reason == "fell":
                break
            if res.succeeded:
                if end >= len(route):
                    route_done = True
                    break
                k = end
                continue
            if resumes >= max_resumes:
                break
            # pick the route up right after the blockage: the robot got to ``k_at``, what
            # stopped it lies within the navigator's look-ahead beyond
            k_at = _reached_index(route, res.driven, k)
            if getattr(res, "reached", None) is not None:
                # the navigator's own progress: it also counts detours that rejoined the
                # route further on, which the driven path alone does not show (the first
                # pass at that point from ``k_at`` on: a route may pass a spot twice)
                d = np.hypot(*(route[k_at:end] - np.asarray(res.reached, float)).T)
                hit = np.flatnonzero(d < 0.5 * spacing)
                if len(hit):
                    k_at += int(hit[0])
            # only resumes that got nowhere count towards giving up: a lane blocked by a
            # pet now and then must not cost the rest of the room
            resumes = 0 if k_at >= k + step else resumes + 1
            total_resumes += 1
            k = min(len(route) - 1, max(k_at, k + 1) + step)
            if k >= len(route) - 2:
                break
            # with what the sensors marked meanwhile: a drop-off found next to a lane's
            # end pushes the end out, as the map's walls do, instead of leaving it where
            # the body cannot stand (the navigator would call the lane blocked for good)
            route = _clear_route(nav, route, static=True)
            reach = _reachable(nav, route)
    # the route itself decides success; mop-up passes after it are a bonus
    rounds = int(mop_up)  # True: one round
    fell = bool(results) and results[-1].reason == "fell"
    while rounds > 0 and tracker is not None and not fell:
        rounds -= 1
        before = tracker.coverage(reg.A)
        route = _clear_route(nav, route, static=True)
        reach = _reachable(nav, route)  # judged on the whole route, not stretch by stretch
        for a, b in _unclean_stretches(route, tracker, reg.A, nav.pose, min_missed=1,
                                       min_points=2, spans=True):
            ok = reach[a : b + 1]
            stretch = route[a : b + 1][: int(np.argmin(ok)) if not ok.all() else None]
            if len(stretch) < 2:
                continue  # (up to) a drop-off found since
            if aim:
                # towards what is still unclean, as near the walls as the body may come
                stretch = _clear_route(nav, _aim_stretch(stretch, tracker, reg.A))
            res = try_drive(nav, stretch)
            if res is None:
                continue
            results.append(res)
            if res.reason == "fell":
                fell = True
                break
        if tracker.coverage(reg.A) - before < 0.002:
            break
    driven = np.vstack([r.driven for r in results if len(r.driven)]) if results else np.empty(
        (0, 2))
    if tracker is None:
        tracker = CoverageTracker(grid, plan.cleaning_width, reg.window)
        tracker.add_path(driven)
    return CoverageRun(
        coverage=tracker.coverage(reg.A),
        cleaned=tracker.cleaned.copy(),
        first_time=tracker.first_time.copy(),
        driven=driven,
        distance=float(sum(r.distance for r in results)),
        duration=float(sum(r.duration for r in results)),
        collisions=int(sum(r.collisions for r in results)),
        succeeded=route_done and not fell,
        reasons=[r.reason for r in results if r.reason],
        resumes=total_resumes,
    )
