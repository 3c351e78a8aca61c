"""Autonomous mapping: frontier exploration, online, until no reachable frontier is left.

The loop (the thesis's exploration steps, made to always finish):

1. SLAM (:class:`~cleanbot.mission.slam_source.SlamPose`) supplies the pose and the map;
   every ``map_period`` seconds the map is copied onto a canvas that grows in steps (so
   the costmaps are rarely resized) and handed to the navigator (``set_map``).
2. Frontiers are detected on the map from the robot's cell (Algorithm 1,
   :func:`~cleanbot.exploration.frontiers.detect_frontiers`); cells of the cliff keepout
   zones count as occupied, so no frontier or goal lies on a drop-off found before.
3. The selector ranks them (:class:`~cleanbot.exploration.selection.PathCostSelector` or
   the explore_lite-like baseline) and the navigator drives to the best goal.
4. While driving, the current frontier is checked at every map update: once it has been
   seen from the way it is gone, and the robot re-plans to the next frontier at once.
   A selector with a ``reselect_period`` (explore_lite) re-ranks on that timer instead.
5. On arrival the robot looks around when that can show something: it turns on the spot
   by its lidar's blind sector plus a short turn (a lidar that sees all around needs no
   full turn; scans from new headings confirm cells seen once from the way, and a robot
   standing still adds none). A frontier still there after the visit, a goal the
   navigator failed to reach (``max_attempts`` times) and a goal without progress are
   blacklisted, so nothing is retried forever.
6. When no reachable frontier is left, the robot drives back to its start. A hard limit
   on simulated (and optionally wall) time always ends the run, with a report.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from cleanbot.core.errors import ConfigError, PlanningError
from cleanbot.core.geometry import Pose2D, wrap_angle
from cleanbot.core.types import Twist
from cleanbot.exploration.frontiers import (
    FrontierParams,
    classify,
    detect_frontiers,
    frontier_mask,
)
from cleanbot.exploration.selection import (
    FrontierSelector,
    PathCostSelector,
    SelectionContext,
    visible_unknown,
)
from cleanbot.maps.grid import UNKNOWN, OccupancyGrid
from cleanbot.mission.navigator import Navigator, NavigatorParams
from cleanbot.mission.slam_source import SlamPose

__all__ = [
    "ExplorerParams",
    "GoalRecord",
    "ExplorationResult",
    "Explorer",
    "look_around_gain",
    "look_around_angle",
    "crop_to_known",
    "cliff_safe_speed",
    "explored_area",
]


@dataclass(frozen=True, kw_only=True)
class ExplorerParams:
    """Parameters of :class:`Explorer`.

    Attributes
    ----------
    time_limit
        Hard limit of simulated time (s); the run ends with reason ``"time limit"``.
    wall_time_limit
        Optional hard limit of wall-clock time (s).
    map_period
        How often the SLAM map is handed to the navigator and the frontier checked (s).
    canvas_margin
        The map canvas grows by this much beyond the SLAM map when it must grow (m).
    blacklist_radius
        A frontier with at least half of its cells this close to blacklisted cells is
        blacklisted too (m).
    max_attempts
        Failed navigations to (about) the same goal, or visits after which its frontier
        is still there, before the frontier is blacklisted (one visit for a frontier
        whose expected gain is below ``look_around_min_gain``).
    look_around_min_gain
        The look-around turn on arrival happens when it could show this much unknown
        area (m²).
    look_around_turn
        How far that turn goes beyond the lidar's blind sector (rad; the whole turn is
        capped at 360°, see :func:`look_around_angle`). A lidar that sees all around
        shows nothing new in a full turn; a short one gives the map scans from new
        headings at the goal, which a robot standing still does not.
    cliff_safe_speed
        Cap the forward speed so that the robot can stop between a cliff sensor seeing a
        drop-off and its front caster reaching it (see :func:`cliff_safe_speed`): on
        unknown floor any place may be the top of a staircase.
    navigator
        The navigator's parameters; on unknown floor the band forbidden beyond a seen
        drop-off is larger than on a known map (``cliff_mark_depth``/``cliff_mark_width``).
    initial_spin, initial_spin_speed
        Turn once on the spot at the start (rad/s), before the first frontier search.
    return_home
        Drive back to the start when exploration is complete.
    frontier
        :class:`~cleanbot.exploration.frontiers.FrontierParams`.
    navigator
        :class:`~cleanbot.mission.navigator.NavigatorParams` (``astar.allow_unknown`` is
        set from the selector).
    """

    time_limit: float = 1200.0
    wall_time_limit: float | None = None
    map_period: float = 1.5
    canvas_margin: float = 3.0
    blacklist_radius: float = 0.3
    max_attempts: int = 2
    look_around_min_gain: float = 0.5
    look_around_turn: float = 0.8
    initial_spin: bool = True
    cliff_safe_speed: bool = True
    initial_spin_speed: float = 0.8
    return_home: bool = True
    frontier: FrontierParams = field(default_factory=FrontierParams)
    navigator: NavigatorParams = field(
        default_factory=lambda: NavigatorParams(cliff_mark_depth=0.6, cliff_mark_width=1.0)
    )

    def __post_init__(self) -> None:
        if not (self.time_limit > 0 and math.isfinite(self.time_limit)):
            raise ConfigError(f"time_limit must be positive, got {self.time_limit}")
        if self.wall_time_limit is not None and not self.wall_time_limit > 0:
            raise ConfigError(f"wall_time_limit must be positive, got {self.wall_time_limit}")
        if not self.map_period > 0 or not self.canvas_margin > 0:
            raise ConfigError("map_period and canvas_margin must be positive")
        if self.blacklist_radius < 0 or self.max_attempts < 1:
            raise ConfigError("blacklist_radius must be >= 0 and max_attempts >= 1")
        if not (math.isfinite(self.look_around_turn) and self.look_around_turn >= 0.0):
            raise ConfigError(f"look_around_turn must be >= 0, got {self.look_around_turn}")


@dataclass(frozen=True)
class GoalRecord:
    """One goal of the run: where, why it was chosen, and how it ended (``reached``,
    ``seen`` — the frontier disappeared on the way —, ``retargeted``, ``failed:<reason>``,
    ``no progress``)."""

    x: float
    y: float
    path_cost: float
    gain: float
    outcome: str
    time: float


@dataclass(eq=False)
class ExplorationResult:
    """What :meth:`Explorer.run` produced.

    ``map`` is the final SLAM map (cliff cells occupied) and ``hits`` how many scans hit
    each of its cells (``None`` from a pose source without them); ``path`` the robot's
    estimated path in the map frame, ``true_path`` the simulator's ground truth (empty on
    a robot without one); ``distance`` the length of ``true_path`` (else ``path``).
    """

    map: OccupancyGrid
    reason: str
    sim_time: float
    wall_time: float
    distance: float
    path: np.ndarray
    true_path: np.ndarray
    goals: list[GoalRecord]
    blacklisted: int
    unreachable: int
    collisions: int
    fell: bool
    cliff_events: int
    cliff_zones: list[np.ndarray]
    returned_home: bool
    start: Pose2D
    explored_area: float
    hits: np.ndarray | None = None

    @property
    def complete(self) -> bool:
        return self.reason == "complete"

    def summary(self) -> dict:
        """JSON-ready figures of the run."""
        return {
            "reason": self.reason,
            "complete": self.complete,
            "sim_seconds": round(self.sim_time, 2),
            "wall_seconds": round(self.wall_time, 2),
            "distance_m": round(self.distance, 3),
            "explored_area_m2": round(self.explored_area, 3),
            "goals": len(self.goals),
            "goal_outcomes": _count(g.outcome for g in self.goals),
            "blacklisted_points": self.blacklisted,
            "unreachable_frontiers": self.unreachable,
            "collisions": self.collisions,
            "fell": self.fell,
            "cliff_events": self.cliff_events,
            "returned_home": self.returned_home,
            "start": [round(self.start.x, 3), round(self.start.y, 3), round(self.start.theta, 3)],
            "map": {"width": self.map.width, "height": self.map.height,
                    "resolution": self.map.resolution,
                    "origin": [round(self.map.origin.x, 6), round(self.map.origin.y, 6)]},
        }


def _count(items) -> dict:
    out: dict[str, int] = {}
    for it in items:
        out[it] = out.get(it, 0) + 1
    return out


class _Interrupt(Exception):
    """Raised from the navigator's cycle hook to end the current goal."""

    def __init__(self, why: str) -> None:
        super().__init__(why)
        self.why = why


def look_around_gain(grid: OccupancyGrid, pose: Pose2D, lidar, *, n_rays: int = 180,
                     params: FrontierParams | None = None) -> float:
    """Unknown area (m²) a turn on the spot could show: distinct unknown cells within the
    lidar's range that rays from ``pose`` reach before an occupied cell.

    The lidar covers 360°, but the map calls a cell free only after several scans from
    different poses agree, and a robot standing still adds none; turning on the spot
    adds them (and covers a lidar's blind sector, if it has one). Where the view is
    already fully known the gain is 0 and the robot does not turn.

    >>> from types import SimpleNamespace
    >>> lidar = SimpleNamespace(range_max=1.0)
    >>> g = OccupancyGrid(np.full((40, 40), 100, np.int8), 0.1); g.data[15:25, 15:25] = 0
    >>> look_around_gain(g, Pose2D(2.05, 2.05, 0.0), lidar)
    0.0
    >>> g.data[15:25, 22:25] = -1
    >>> round(look_around_gain(g, Pose2D(2.05, 2.05, 0.0), lidar), 2)
    0.3
    """
    state = classify(grid, params)
    r0, c0 = grid.world_to_cell(pose.x, pose.y)
    if not grid.in_bounds(r0, c0):
        return 0.0
    rng = float(lidar.range_max) / grid.resolution
    return visible_unknown(state, (r0, c0), rng, n_rays) * grid.resolution**2


def look_around_angle(lidar, turn: float) -> float:
    """How far (rad) to turn on the spot to look around: the lidar's blind sector (the
    part of the circle its beams do not cover) plus ``turn``, at most a full turn.

    >>> from types import SimpleNamespace
    >>> round(look_around_angle(SimpleNamespace(angle_min=0.0, angle_max=2 * math.pi), 0.8), 3)
    0.8
    >>> round(look_around_angle(SimpleNamespace(angle_min=-2.0, angle_max=2.0), 0.8), 3)
    3.083
    >>> round(look_around_angle(SimpleNamespace(angle_min=-1.0, angle_max=1.0), 3.0), 3)
    6.283
    """
    span = float(lidar.angle_max) - float(lidar.angle_min)
    blind = max(0.0, 2.0 * math.pi - span)
    return min(2.0 * math.pi, blind + max(0.0, float(turn)))


class Explorer:
    """Map an unknown world by frontier exploration (see the module documentation).

    Parameters
    ----------
    robot_io : the robot or simulator (``step(Twist, dt) -> Observation``).
    robot : the :class:`~cleanbot.robot.model.RobotModel`.
    selector : a :class:`~cleanbot.exploration.selection.FrontierSelector` (default: ours).
    params : :class:`ExplorerParams`.
    pose_source : a :class:`SlamPose` (default: a new one starting at ``initial``).
    initial : the pose the map frame starts at (``Pose2D()`` by default; the world's start
        pose in the simulator, to compare the map with the ground truth).
    on_progress : called as ``on_progress(explorer, sim_time, explored_area_m2)`` at every
        map update (progress bars).
    """

    def __init__(self, robot_io, robot, *, selector: FrontierSelector | None = None,
                 params: ExplorerParams | None = None, pose_source: SlamPose | None = None,
                 initial: Pose2D | None = None, on_progress: Callable | None = None) -> None:
        self.io = robot_io
        self.robot = robot
        self.selector = selector or PathCostSelector()
        self.params = params or ExplorerParams()
        self.slam = pose_source or SlamPose(robot, initial=initial)
        self.on_progress = on_progress
        self.nav: Navigator | None = None
        self.canvas: OccupancyGrid | None = None
        self.goals: list[GoalRecord] = []
        self._path: list[tuple[float, float]] = []
        self._true: list[tuple[float, float]] = []
        self._black_pts = np.zeros((0, 2))
        self._black_tree = None
        self._attempts: list[tuple[float, float, int]] = []
        self._target = None
        self._target_mask: np.ndarray | None = None
        self._last_map_t = -1e9
        self._last_select_t = -1e9
        self._progress = (0.0, None)  # (time, pose) of the last progress toward the goal
        self._deadline = 0.0
        self._wall_deadline = math.inf
        self._unreachable = 0
        self._obs = None
        self._pose = None
        self._home = None  # where the run started (and ends)
        self._state_cache = None
        self._interrupt_ok = True
        self._manual_collisions = 0

    # ------------------------------------------------------------------ map handling
    def _embed(self, grid: OccupancyGrid) -> OccupancyGrid:
        """Copy the SLAM map onto the canvas, growing the canvas when the map outgrows it."""
        res = grid.resolution
        cv = self.canvas
        x0, x1, y0, y1 = grid.extent()
        fits = cv is not None and abs(cv.resolution - res) < 1e-12 and _contains(
            cv.extent(), grid.extent())
        if not fits:
            m = self.params.canvas_margin
            if cv is not None:
                cx0, cx1, cy0, cy1 = cv.extent()
                x0, x1, y0, y1 = min(x0, cx0), max(x1, cx1), min(y0, cy0), max(y1, cy1)
            ox = math.floor((x0 - m) / res) * res
            oy = math.floor((y0 - m) / res) * res
            w = int(math.ceil((x1 + m - ox) / res))
            h = int(math.ceil((y1 + m - oy) / res))
            cv = OccupancyGrid(np.full((h, w), UNKNOWN, np.int8), res, Pose2D(ox, oy, 0.0))
        else:
            cv = OccupancyGrid(np.full(cv.shape, UNKNOWN, np.int8), res, cv.origin)
        c0 = int(round((grid.origin.x - cv.origin.x) / res))
        r0 = int(round((grid.origin.y - cv.origin.y) / res))
        cv.data[r0:r0 + grid.height, c0:c0 + grid.width] = grid.data
        self.canvas = cv
        return cv

    def _cliff_mask(self) -> np.ndarray | None:
        if self.nav is None:
            return None
        zones = [z for z in self.nav.global_costmap.layer("keepout").zones
                 if z.name.startswith("cliff")]
        if not zones:
            return None
        from cleanbot.maps.layers.keepout import rasterize_zones

        return rasterize_zones(zones, self.nav.global_costmap.costmap)

    def current_map(self) -> OccupancyGrid:
        """The SLAM map on the canvas, with the cliff cells found so far occupied."""
        cv = self._embed(self.slam.map())
        mask = self._cliff_mask()
        if mask is not None and mask.shape == cv.shape:
            cv.data[mask] = 100
        return cv

    def _refresh(self, now: float) -> OccupancyGrid:
        grid = self.current_map()
        self._last_map_t = now
        self.nav.set_map(grid)
        self._state_cache = None
        if self.on_progress is not None:
            self.on_progress(self, now, explored_area(grid))
        return grid

    # ------------------------------------------------------------------ blacklist
    def _blacklist(self, cells_xy: np.ndarray) -> None:
        from scipy.spatial import cKDTree

        self._black_pts = np.vstack([self._black_pts, np.asarray(cells_xy, float).reshape(-1, 2)])
        self._black_tree = cKDTree(self._black_pts)

    def _is_blacklisted(self, frontier) -> bool:
        if self._black_tree is None:
            return False
        d, _ = self._black_tree.query(frontier.xy,
                                      distance_upper_bound=self.params.blacklist_radius)
        return bool(np.mean(np.isfinite(d)) >= 0.5)

    def _failed(self, cand, why: str) -> None:
        """Count a failure near this goal; blacklist the frontier after ``max_attempts``."""
        gx, gy = cand.goal.x, cand.goal.y
        for k, (x, y, n) in enumerate(self._attempts):
            if math.hypot(x - gx, y - gy) < 0.5:
                self._attempts[k] = (x, y, n + 1)
                n += 1
                break
        else:
            self._attempts.append((gx, gy, 1))
            n = 1
        # a small frontier still there after a visit (and the look round it earned) is not
        # worth another trip across the home: it is most likely a pocket no reachable
        # place sees into (behind a leg, a gap narrower than the robot)
        small_left = why == "still there" and cand.gain < self.params.look_around_min_gain
        if n >= self.params.max_attempts or small_left or why in ("no path", "fell",
                                                                   "no progress"):
            self._blacklist(np.vstack([cand.frontier.xy, [[gx, gy]]]))

    # ------------------------------------------------------------------ the cycle hook
    def _cycle(self, nav, obs, pose) -> None:
        self._obs, self._pose = obs, pose
        self._path.append((pose.x, pose.y))
        truth = getattr(obs, "pose", None)
        if truth is not None:
            self._true.append((truth.x, truth.y))
        if not self._interrupt_ok:
            return
        now = obs.time
        if now >= self._deadline:
            raise _Interrupt("time limit")
        if time.perf_counter() >= self._wall_deadline:
            raise _Interrupt("wall time limit")
        if getattr(obs, "done", False):
            return  # the navigator reports the fall
        if now - self._last_map_t >= self.params.map_period:
            grid = self._refresh(now)
            if self._target is not None and self._target_gone(grid):
                raise _Interrupt("seen")
        sel = self.selector
        if self._target is not None and sel.reselect_period is not None:
            if now - self._last_select_t >= sel.reselect_period:
                self._last_select_t = now
                best = self._select(pose).best
                if best is None or math.hypot(best.goal.x - self._target.goal.x,
                                              best.goal.y - self._target.goal.y) > 1e-6:
                    raise _Interrupt("retargeted")
            timeout = getattr(sel, "progress_timeout", None)
            if timeout is not None:
                t0, p0 = self._progress
                dist = math.hypot(pose.x - self._target.goal.x, pose.y - self._target.goal.y)
                if p0 is None or dist < p0 - 0.05:
                    self._progress = (now, dist)
                elif now - t0 > timeout:
                    raise _Interrupt("no progress")

    def _target_gone(self, grid: OccupancyGrid) -> bool:
        """Whether fewer than ``min_length`` worth of the target frontier's cells (or their
        neighbours) are still frontier cells."""
        f = self._target.frontier
        r, c = grid.world_to_cell(f.xy[:, 0], f.xy[:, 1])
        ok = grid.in_bounds(r, c)
        fm = frontier_mask(classify(grid, self.params.frontier))
        pad = np.pad(fm, 1)
        rr, cc = r[ok] + 1, c[ok] + 1
        near = np.zeros(len(rr), bool)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                near |= pad[rr + dr, cc + dc]
        return int(near.sum()) * grid.resolution < self.params.frontier.min_length

    # ------------------------------------------------------------------ selection
    def _context(self, pose: Pose2D) -> SelectionContext:
        from cleanbot.planning.astar import cell_weights

        return SelectionContext(
            grid=self.canvas, costmap=self.nav.global_costmap.costmap, pose=pose,
            weights=cell_weights(self.nav.params.astar),
            lidar_range=float(self.robot.lidar.range_max),
            frontier_params=self.params.frontier, blacklisted=self._is_blacklisted,
            home=self._home if self.params.return_home else None,
        )

    def _select(self, pose: Pose2D):
        found = detect_frontiers(self.canvas, (pose.x, pose.y), self.params.frontier)
        return self.selector.select(found.frontiers, self._context(pose))

    # ------------------------------------------------------------------ run
    def _settle(self) -> None:
        """Before the navigator starts: wait for the first scan, then turn once on the spot
        (the thesis's initial spin): a map needs a few scans from different poses before
        it calls a cell free."""
        dt = self.params.navigator.control_dt
        step = self._manual_step
        for _ in range(100):
            step(Twist(), dt)
            if self.slam.has_map:
                break
        else:
            raise ConfigError("no lidar scan arrived: cannot map")
        w = min(self.params.initial_spin_speed, float(self.robot.max_angular_speed))
        if self.params.initial_spin and w > 0:
            turned, last = 0.0, self._pose.theta
            while turned < 2.0 * math.pi:
                step(Twist(0.0, w), dt)
                turned += abs(wrap_angle(self._pose.theta - last))
                last = self._pose.theta
                if self._obs.time > 60.0 + 2.0 * math.pi / w:
                    break
            for _ in range(20):
                step(Twist(), dt)
                if abs(self._obs.twist.w) < 1e-3:
                    break

    def _manual_step(self, twist: Twist, dt: float) -> None:
        obs = self.io.step(twist, dt)
        pose = self.slam.update(obs)
        self._obs, self._pose = obs, pose
        self._path.append((pose.x, pose.y))
        truth = getattr(obs, "pose", None)
        if truth is not None:
            self._true.append((truth.x, truth.y))
        if getattr(obs, "collided", False):
            self._manual_collisions += 1

    def _spin(self, nav: Navigator, angle: float = 2.0 * math.pi) -> None:
        """A turn on the spot by ``angle`` (rad), in steps of at most 120° (the navigator's
        final-yaw control)."""
        pose = nav.pose
        steps = max(1, math.ceil(angle / (2.0 * math.pi / 3.0) - 1e-9))
        for k in range(1, steps + 1):
            goal = Pose2D(pose.x, pose.y, wrap_angle(pose.theta + k * angle / steps))
            res = nav.navigate_to(goal, check_yaw=True)
            if not res.succeeded:
                return

    def run(self) -> ExplorationResult:
        """Explore until no reachable frontier is left (or a limit ends the run)."""
        p = self.params
        wall0 = time.perf_counter()
        if p.wall_time_limit is not None:
            self._wall_deadline = wall0 + p.wall_time_limit
        self._settle()
        start = self._home = self._pose
        self._deadline = self._obs.time + p.time_limit
        grid = self.current_map()
        navp = p.navigator
        if navp.astar.allow_unknown != self.selector.allow_unknown:
            from dataclasses import replace

            navp = replace(navp, astar=replace(navp.astar,
                                               allow_unknown=self.selector.allow_unknown))
        dwa = None
        if p.cliff_safe_speed:
            from cleanbot.control.dwa import DWAParams

            v = cliff_safe_speed(self.robot, navp.control_dt)
            dwa = DWAParams.from_robot(self.robot, max_v=min(v, self.robot.max_linear_speed),
                                       control_dt=navp.control_dt)
        self.nav = nav = Navigator(self.io, grid, self.robot, params=navp, dwa=dwa,
                                   pose_source=self.slam, on_cycle=self._cycle)
        self._refresh(self._obs.time)
        reason = None
        fell = False
        cleared = False  # the sensed obstacles were forgotten since the last goal
        while reason is None:
            now = self._obs.time
            if now >= self._deadline:
                reason = "time limit"
                break
            if time.perf_counter() >= self._wall_deadline:
                reason = "wall time limit"
                break
            pose = nav.pose or self._pose
            if self._last_map_t < now:  # not already refreshed at this instant (arrival, seen)
                self._refresh(now)
            sel = self._select(pose)
            if sel.best is None and sel.unreachable and not cleared:
                # every frontier left looks unreachable: a person standing in the doorway
                # may have closed the robot's room off in the sensed obstacles. Forget
                # them, turn round once to sense anew, and look again before giving up
                cleared = True
                nav.global_costmap.clear()
                nav.local_costmap.clear()
                try:
                    self._spin(nav)
                except _Interrupt as e:
                    if e.why in ("time limit", "wall time limit"):
                        reason = e.why
                        break
                except PlanningError:
                    pass  # cannot turn here: look again from where it stands
                self._refresh(self._obs.time)
                continue
            self._unreachable = len(sel.unreachable)
            cand = sel.best
            if cand is None:
                reason = "complete"
                break
            cleared = False
            self._target = cand
            self._last_select_t = now
            self._progress = (now, None)
            outcome = "reached"
            try:
                res = nav.navigate_to(cand.goal)
                if res.reason == "fell" or getattr(self._obs, "done", False):
                    fell = True
                    reason = "fell"
                    outcome = "failed:fell"
                elif not res.succeeded:
                    outcome = f"failed:{res.reason}"
                    self._failed(cand, res.reason)
            except _Interrupt as e:
                outcome = e.why
                if e.why in ("time limit", "wall time limit"):
                    reason = e.why
                elif e.why == "no progress":
                    self._failed(cand, "no progress")
            except PlanningError as e:  # the goal cell is blocked or off the map
                outcome = f"failed:{type(e).__name__}"
                self._failed(cand, "no path")
            self.goals.append(GoalRecord(cand.goal.x, cand.goal.y, cand.path_cost, cand.gain,
                                         outcome, self._obs.time))
            self._target = None
            if outcome == "reached" and reason is None:
                self._arrived(nav, cand)
        returned = False
        if reason == "complete" and p.return_home:
            returned = self._go_home(nav, start)
        self.slam.finish()
        final = crop_to_known(self.current_map())
        true = np.asarray(self._true, float).reshape(-1, 2)
        path = np.asarray(self._path, float).reshape(-1, 2)
        ref = true if len(true) > 1 else path
        dist = float(np.sum(np.hypot(*np.diff(ref, axis=0).T))) if len(ref) > 1 else 0.0
        zones = []
        if self.nav is not None:
            zones = [z.points.copy() for z in nav.global_costmap.layer("keepout").zones
                     if z.name.startswith("cliff")]
        return ExplorationResult(
            map=final, reason=reason, sim_time=self._obs.time,
            wall_time=time.perf_counter() - wall0,
            distance=dist, path=path, true_path=true, goals=list(self.goals),
            blacklisted=len(self._black_pts), unreachable=self._unreachable,
            collisions=nav.total_collisions + self._manual_collisions,
            fell=fell or bool(getattr(self._obs, "done", False)),
            cliff_events=nav.cliff_events, cliff_zones=zones, returned_home=returned,
            start=start, explored_area=explored_area(final),
            hits=self.slam.hits_on(final) if hasattr(self.slam, "hits_on") else None,
        )

    def _arrived(self, nav: Navigator, cand) -> None:
        """At the goal: look around when it can show something; a frontier still there
        after the visit cannot be seen from its goal and is blacklisted."""
        grid = self._refresh(self._obs.time)
        if self.selector.look_around and look_around_gain(
            grid, nav.pose, self.robot.lidar, params=self.params.frontier
        ) >= self.params.look_around_min_gain:
            try:
                self._spin(nav, look_around_angle(self.robot.lidar, self.params.look_around_turn))
            except _Interrupt:
                return
            grid = self._refresh(self._obs.time)
        self._target = cand
        gone = self._target_gone(grid)
        self._target = None
        if not gone:
            self._failed(cand, "still there")

    def _go_home(self, nav: Navigator, start: Pose2D) -> bool:
        self._interrupt_ok = True
        try:
            self._deadline = max(self._deadline, self._obs.time + 300.0)
            self._last_map_t = -1e9
            res = nav.navigate_to(Pose2D(start.x, start.y, start.theta))
            return bool(res.succeeded)
        except _Interrupt:
            return False
        except PlanningError:
            return False


def _contains(outer, inner) -> bool:
    return (outer[0] <= inner[0] + 1e-9 and outer[1] >= inner[1] - 1e-9
            and outer[2] <= inner[2] + 1e-9 and outer[3] >= inner[3] - 1e-9)


def cliff_safe_speed(robot, control_dt: float, share: float = 0.9) -> float:
    """The highest forward speed (m/s) at which the robot stops before its first support
    point (wheel contact or caster) reaches a drop-off its cliff sensors saw: the floor
    points they watch lead the support points by ``margin``; the drop-off is read up to
    one control period
    late, then the robot brakes at its acceleration limit, so
    ``v * control_dt + v² / (2 a) <= share * margin``.

    >>> from types import SimpleNamespace as NS
    >>> from cleanbot.core.geometry import Pose2D
    >>> r = NS(cliff_sensors=[NS(sensing_point=(0.15, 0.0))], caster_positions=[Pose2D(0.1)],
    ...        max_linear_accel=1.0, max_linear_speed=0.3)
    >>> round(cliff_safe_speed(r, 0.1, share=1.0), 4)
    0.2317
    """
    ahead = [s.sensing_point[0] for s in robot.cliff_sensors if s.sensing_point[0] > 0]
    if not ahead:
        return float(robot.max_linear_speed)
    support = max([0.0] + [c.x for c in robot.caster_positions])
    margin = share * (max(ahead) - support)
    if margin <= 0:
        raise ConfigError("the cliff sensors do not lead the wheels: no safe speed exists")
    a = float(robot.max_linear_accel)
    t = float(control_dt)
    return float(-a * t + math.sqrt((a * t) ** 2 + 2.0 * a * margin))


def crop_to_known(grid: OccupancyGrid, margin: int = 5) -> OccupancyGrid:
    """The smallest part of ``grid`` holding all known cells, plus ``margin`` cells.

    >>> d = np.full((5, 6), -1, np.int8); d[2, 3] = 0
    >>> g = crop_to_known(OccupancyGrid(d, 0.5), margin=1)
    >>> g.shape, g.origin.x, g.origin.y
    ((3, 3), 1.0, 0.5)
    """
    rows = np.flatnonzero((grid.data >= 0).any(axis=1))
    cols = np.flatnonzero((grid.data >= 0).any(axis=0))
    if len(rows) == 0:
        return grid
    r0, r1 = max(0, rows[0] - margin), min(grid.height, rows[-1] + margin + 1)
    c0, c1 = max(0, cols[0] - margin), min(grid.width, cols[-1] + margin + 1)
    ox = grid.origin.x + c0 * grid.resolution
    oy = grid.origin.y + r0 * grid.resolution
    return OccupancyGrid(grid.data[r0:r1, c0:c1].copy(), grid.resolution, Pose2D(ox, oy, 0.0))


def explored_area(grid: OccupancyGrid) -> float:
    """Known free area of a map (m²)."""
    return float(np.count_nonzero(grid.free_mask())) * grid.resolution**2
