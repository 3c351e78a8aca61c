"""The navigator: global planner + local controller + recoveries against a robot.

``Navigator.navigate_to(goal)`` plans with A* on the global costmap, follows the plan with
the DWA controller on a rolling local costmap fed by the lidar, re-plans periodically and
when the plan is blocked, and runs recoveries (clear costmaps, spin, wait, back up) when
the robot makes no progress or no safe arc exists — the job of move_base / Nav2's
``NavigateToPose``. It stops with a :class:`NavResult` whose ``reason`` says why it failed
(``blocked``, ``no path``, ``stuck``, ``timeout``, ``fell``).

The robot is anything with the simulator's ``step(Twist, dt) -> Observation`` interface.
The pose comes from a :class:`~cleanbot.mission.pose_sources.PoseSource` — the simulator's
ground truth by default; AMCL on the map (:class:`~cleanbot.mission.pose_sources.AmclPose`)
or SLAM plug in instead.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from cleanbot.control.dwa import DWAController, DWAParams, last_within
from cleanbot.control.progress import GoalChecker, ProgressChecker
from cleanbot.control.recoveries import BackUp, Spin, Wait
from cleanbot.core.errors import (
    ConfigError,
    GoalOccupied,
    GoalOutsideMap,
    PlanningError,
    StartOccupied,
)
from cleanbot.core.geometry import Pose2D, transform_points, wrap_angle
from cleanbot.core.types import Path, Twist
from cleanbot.maps.costmap import ScanObservation, global_costmap, local_costmap
from cleanbot.maps.costs import INSCRIBED_INFLATED_OBSTACLE, LETHAL_OBSTACLE
from cleanbot.maps.layers.inflation import InflationLayerParams
from cleanbot.mission.pose_sources import GroundTruthPose, PoseSource, interpolate_pose
from cleanbot.planning.astar import AStarParams, AStarWorkspace, plan

__all__ = [
    "NavigatorParams",
    "NavResult",
    "Navigator",
    "PoseSource",
    "GroundTruthPose",
    "visible_band",
]


@dataclass(frozen=True, kw_only=True)
class NavigatorParams:
    control_dt: float = 0.1  # 10 Hz control loop
    replan_period: float = 1.0  # s
    xy_tolerance: float = 0.12
    yaw_tolerance: float = 0.2
    progress_radius: float = 0.1
    progress_window: float = 6.0
    infeasible_patience: float = 1.0  # s without a safe arc before recovering
    max_recoveries: int = 10
    recovery_wait: float = 4.0  # s a wait recovery lasts (a person may walk away)
    timeout_base: float = 40.0  # s, plus timeout_per_m × planned length
    timeout_per_m: float = 8.0
    blocked_lookahead: float = 1.2  # m of plan checked against the local costmap
    cliff_mark_depth: float = 0.3  # m of floor forbidden beyond a drop-off a sensor saw ...
    cliff_mark_width: float = 0.3  # ... and its width across the sensor's direction
    local_size: float = 3.0
    local_recentre: float = 0.25  # m the robot may leave the local window's centre
    astar: AStarParams = field(default_factory=AStarParams)
    # the inflation of both costmaps (None: Nav2's defaults)
    inflation: InflationLayerParams | None = None
    # m: lidar hits this near an occupied map cell's centre are the map's own walls seen
    # again and are dropped by the obstacle layers (None: every hit is marked)
    ignore_static_hits: float | None = None
    # m beyond the body radius: a route point counts as blocked when the body there would
    # overlap a lethal local-costmap cell (exact test); None: the inscribed-cost test
    footprint_margin: float | None = None
    blocked_wait: float = 0.0  # s to wait for a blockage of a followed path to go away
    # m: a followed path that begins further than this from the robot is joined on an
    # A* plan first
    join_distance: float = 0.3
    # a forward motion stopped by something the lidar does not see marks a small keepout
    # patch ahead of the body and backs off (permanent: for static surroundings)
    mark_bumps: bool = False

    def __post_init__(self) -> None:
        if self.control_dt <= 0 or self.replan_period <= 0:
            raise ConfigError("navigator periods must be positive")
        if self.max_recoveries < 0:
            raise ConfigError("max_recoveries must be >= 0")
        if self.blocked_wait < 0 or (self.ignore_static_hits is not None
                                     and not self.ignore_static_hits >= 0):
            raise ConfigError("blocked_wait and ignore_static_hits must be >= 0")


@dataclass
class NavResult:
    goal: Pose2D
    succeeded: bool
    reason: str | None  # None on success
    duration: float  # simulated seconds
    distance: float  # metres driven
    planned: Path | None  # the first plan
    driven: np.ndarray  # (N, 2) poses the robot drove through (from the pose source)
    recoveries: list[str] = field(default_factory=list)
    collisions: int = 0
    replans: int = 0
    control_ms: list[float] = field(default_factory=list)
    final_pose: Pose2D = field(default_factory=Pose2D)
    # following a path: the last point of it the robot reached (detours round a blockage
    # that rejoined it included), None before the first
    reached: np.ndarray | None = None


class Navigator:
    """Drive a robot to goals on a known map.

    Parameters
    ----------
    robot_io : the robot or simulator: ``step(Twist, dt) -> Observation``.
    grid : the map (:class:`~cleanbot.maps.grid.OccupancyGrid`) in the pose source's frame.
    robot : the :class:`~cleanbot.robot.model.RobotModel` (footprint, limits, lidar pose).
    pose_source : where poses come from (default: the observation's ground truth).
    keepout : keepout zones for both costmaps (no-go polygons, virtual walls).
    on_cycle : called after every control cycle with ``(navigator, observation, pose)``
        (progress displays, coverage tracking).
    """

    def __init__(
        self,
        robot_io,
        grid,
        robot,
        *,
        params: NavigatorParams | None = None,
        dwa: DWAParams | None = None,
        pose_source: PoseSource | None = None,
        keepout: Iterable = (),
        on_cycle: Callable | None = None,
    ) -> None:
        self.io = robot_io
        self.robot = robot
        self.params = params or NavigatorParams()
        self.pose_source = pose_source or GroundTruthPose()
        keepout = tuple(keepout)
        self._grid = grid
        self._static_costmap = None  # built on demand to tell "no path" from "blocked"
        self._floor_costmap = None  # the same without the bump marks (reachable_points)
        self.global_costmap = global_costmap(grid, robot=robot, keepout=keepout,
                                             inflation=self.params.inflation)
        self.local_costmap = local_costmap(
            robot=robot, static_map=grid, keepout=keepout,
            width=self.params.local_size, height=self.params.local_size,
            resolution=grid.resolution, inflation=self.params.inflation,
            recentre=self.params.local_recentre,
        )
        self._filter_static_hits(grid)
        self.controller = DWAController(dwa or DWAParams.from_robot(robot))
        # local costs low enough that the controller's exact body check can be skipped
        self._sure_clear = self.local_costmap.layer("inflation").sure_clear_below(
            self.controller.params.clearance_radius)
        self.goal_checker = GoalChecker(
            xy_tolerance=self.params.xy_tolerance, yaw_tolerance=self.params.yaw_tolerance
        )
        self.on_cycle = on_cycle
        self._workspace = AStarWorkspace(self.global_costmap.costmap.shape)
        self._lidar_pose = robot.lidar.pose
        self._last_obs = None
        self.pose: Pose2D | None = None
        self.twist = Twist()
        self.total_collisions = 0
        self.cliff_events = 0
        self._cliff_pending = False
        self._bump_pending = False
        self.bump_events = 0
        self._cliff_on: dict[str, bool] = {}

    # ------------------------------------------------------------------ map updates
    def _filter_static_hits(self, grid) -> None:
        tol = self.params.ignore_static_hits
        if tol is None:
            return
        for costmap in (self.global_costmap, self.local_costmap):
            for layer in costmap.layers:
                if hasattr(layer, "ignore_hits_near"):
                    layer.ignore_hits_near(grid, tol)

    def set_map(self, grid) -> None:
        """Replace the map both costmaps are built on (a SLAM map that grew or changed).

        The global costmap follows the new geometry (sensed obstacles in the overlap are
        kept), or on the same geometry rewrites the cells near those that changed; the
        rolling local costmap keeps its window and re-reads the map."""
        self._grid = grid
        self._static_costmap = self._floor_costmap = None
        for costmap in (self.global_costmap, self.local_costmap):
            costmap.layer("static").set_map(grid)
        self._filter_static_hits(grid)
        gm = self.global_costmap.costmap
        same = (gm.shape == grid.shape and abs(gm.resolution - grid.resolution) < 1e-12
                and abs(gm.origin.x - grid.origin.x) < 1e-9
                and abs(gm.origin.y - grid.origin.y) < 1e-9)
        if not same:  # (the same geometry: the static layer rewrites what changed)
            self.global_costmap.resize(grid.height, grid.width, grid.resolution,
                                       grid.origin.x, grid.origin.y)
            self._workspace = AStarWorkspace(grid.shape)
        self.local_costmap.mark_dirty()
        self._refresh_costmaps()

    def _refresh_costmaps(self) -> None:
        self.global_costmap.update(self.pose)
        if self.pose is not None:
            self.local_costmap.update(self.pose)

    @property
    def grid(self):
        """The map both costmaps are built on."""
        return self._grid

    @property
    def keepout_zones(self) -> list:
        """The keepout zones in force: those given, and the drop-offs and bumps marked
        since (:class:`~cleanbot.maps.layers.keepout.KeepoutZone`)."""
        return list(self.global_costmap.layer("keepout").zones)

    def add_keepout(self, points, name: str = "") -> None:
        """Forbid a polygon (3+ points) or a virtual wall (2 points) in both costmaps from
        now on — e.g. a stair drop-off the cliff sensors found."""
        pts = np.asarray(points, float).reshape(-1, 2)
        for costmap in (self.global_costmap, self.local_costmap):
            layer = costmap.layer("keepout")
            if len(pts) == 2:
                layer.add_wall(pts[0], pts[1], name=name)
            else:
                layer.add_polygon(pts, name=name)
            costmap.mark_dirty()
        self._static_costmap = self._floor_costmap = None
        self._refresh_costmaps()

    def _mark_cliff(self, cliff, pose: Pose2D) -> None:
        """A cliff sensor newly sees a drop-off: forbid a band beyond the floor point it
        watches (``cliff_mark_depth`` deep along the sensor's outward direction,
        ``cliff_mark_width`` wide), so that no plan leads there or skirts the mark to meet
        the same edge a little further along; then ask the drive loop to back off. The
        band ends at the walls of the map seen from that point: a staircase is walled
        in, and a band reaching through the wall would forbid the floor of the next
        room."""
        p = self.params
        new = [s for s in self.robot.cliff_sensors
               if cliff.triggered.get(s.name) and not self._cliff_on.get(s.name)]
        self._cliff_on = dict(cliff.triggered)
        if not new:
            return
        half = 0.5 * p.cliff_mark_width
        for spec in new:
            sx, sy = spec.sensing_point
            out = math.atan2(sy, sx)  # outward through the watched floor point
            if abs(out) < math.pi / 4:
                out = 0.0  # a front sensor: the edge lies across the direction of travel
            base = pose @ Pose2D(sx, sy, out) @ Pose2D(-0.02, 0.0, 0.0)
            band = visible_band(self._grid, base, p.cliff_mark_depth, half)
            self.add_keepout(band, name=f"cliff:{spec.name}")
        self.cliff_events += 1
        self._cliff_pending = True

    def _mark_bump(self, pose: Pose2D) -> None:
        """Driving forward was stopped by something the lidar does not see (below or
        between its beams): forbid a small patch just ahead of the body, so that no arc
        or plan leads there again, and ask the drive loop to back off."""
        r = float(self.robot.body_radius)
        ahead = [pose @ Pose2D(dx, dy, 0.0) for dx, dy in
                 ((r - 0.01, -0.06), (r + 0.06, -0.06), (r + 0.06, 0.06), (r - 0.01, 0.06))]
        self.add_keepout([(q.x, q.y) for q in ahead], name="bump")
        self.bump_events += 1
        self._bump_pending = True

    # ------------------------------------------------------------------ helpers
    def _observe(self, obs) -> Pose2D:
        prev = self.pose
        pose = self.pose_source.update(obs)
        scans = []
        for scan in obs.scans:
            p = interpolate_pose(prev, pose, self._last_time, obs.time, scan.stamp)
            scans.append(ScanObservation(scan, p @ self._lidar_pose))
        self._pending_scans.extend(scans)
        if scans or self.local_costmap.dirty:
            # between scans there is nothing new to fold in: the footprint is cleared and
            # the window follows the robot with the next scan, a few centimetres on
            self.local_costmap.update(pose, *scans)
        self._last_time = obs.time
        self.pose = pose
        self._last_obs = obs
        return pose

    def _start(self):
        if self._last_obs is None:
            obs = self.io.step(Twist(), self.params.control_dt)
            self._last_time = obs.time - self.params.control_dt
            self._pending_scans: list[ScanObservation] = []
            self._observe(obs)
        return self.pose

    def validate_goal(self, goal: Pose2D) -> None:
        """Raise ``GoalOutsideMap`` / ``GoalOccupied`` for a goal that can never be reached
        (outside the map, or in a wall or keepout zone of the map; what the lidar senses
        there now — a person — only delays the goal)."""
        cm = self._static().costmap
        r, c = cm.world_to_cell(goal.x, goal.y)
        if not cm.in_bounds(r, c):
            raise GoalOutsideMap(f"goal ({goal.x:.2f}, {goal.y:.2f}) is outside the map")
        if int(cm.data[r, c]) >= LETHAL_OBSTACLE:
            raise GoalOccupied(f"goal ({goal.x:.2f}, {goal.y:.2f}) is inside an obstacle")

    def make_plan(self, start: Pose2D, goal: Pose2D) -> Path:
        """A* on the global costmap (after folding in the scans seen since the last plan).

        A robot whose centre stands in the inscribed zone (pushed there by a person walking
        past, or by localization noise) plans from the nearest cell outside it, so that
        the plan leads it out instead of failing with "start occupied"."""
        if self._pending_scans:
            self.global_costmap.update(start, *self._pending_scans)
            self._pending_scans = []
        cm = self.global_costmap.costmap
        params = self.params.astar
        try:
            return plan(cm, start, goal, params, workspace=self._workspace)
        except StartOccupied:
            escape = self._escape_cell(start)
            if escape is None:
                raise
            path = plan(cm, escape, goal, params, workspace=self._workspace)
            xy = np.vstack([[start.x, start.y], path.xy])
            return Path(xy, np.concatenate([[start.theta], path.yaw]))

    def _detour(self, rest: np.ndarray, pose: Pose2D) -> tuple[Path, int] | None:
        """An A* detour from ``pose`` to the first point of ``rest`` (the route ahead)
        beyond whatever sensed obstacle blocks it; returns it and the index in ``rest``
        where it rejoins, or ``None`` when no free point of ``rest`` can be reached."""
        if self._pending_scans:
            self.global_costmap.update(pose, *self._pending_scans)
            self._pending_scans = []
        lethal = self.params.astar.lethal_cost
        costs = np.asarray(self.global_costmap.costmap.cost_at(rest[:, 0], rest[:, 1]))
        local = np.asarray(self.local_costmap.costmap.cost_at(rest[:, 0], rest[:, 1], outside=0))
        if self.params.footprint_margin is not None:
            bad = ~(self._body_clear(self.global_costmap.costmap, rest)
                    & self._body_clear(self.local_costmap.costmap, rest))
        else:
            bad = ((costs >= lethal) & (costs != 255)) | ((local >= lethal) & (local != 255))
        first_bad = int(np.argmax(bad)) if bad.any() else 0
        along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(rest, axis=0).T))])
        tried = 0
        for j in np.flatnonzero(~bad[first_bad:]) + first_bad:
            # rejoin a little past the blockage, so the detour does not end against it
            if along[j] - along[first_bad] < 0.3 and j != len(rest) - 1:
                continue
            goal = Pose2D(rest[j, 0], rest[j, 1])
            try:
                return self.make_plan(pose, goal), int(j)
            except GoalOccupied:
                # a route point close to a wall may lie in a cell whose centre is too
                # close: plan to the nearest cell that is not, then straight on
                near = self._escape_cell(goal, radius=0.1)
                if near is not None:
                    try:
                        path = self.make_plan(pose, near)
                        xy = np.vstack([path.xy, [[goal.x, goal.y]]])
                        return Path(xy, None), int(j)
                    except PlanningError:
                        pass
                tried += 1
                if tried >= 8:
                    break
            except PlanningError:
                tried += 1
                if tried >= 8:
                    break
        return None

    def _connector(self, route: np.ndarray, pose: Pose2D, tries: int = 8
                   ) -> tuple[Path, int] | None:
        """An A* plan from ``pose`` to the first point of ``route`` it can reach (of the
        first ``tries`` whose body is clear), and that point's index; ``None`` if none."""
        if self._pending_scans:
            self.global_costmap.update(pose, *self._pending_scans)
            self._pending_scans = []
        head = route[: max(1, int(np.searchsorted(
            np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(route, axis=0).T))]),
            1.0, side="right")))]
        if self.params.footprint_margin is not None:
            ok = (self._body_clear(self.global_costmap.costmap, head)
                  & self._body_clear(self.local_costmap.costmap, head))
        else:
            ok = np.ones(len(head), bool)
        for j in np.flatnonzero(ok)[::3][:tries]:
            goal = Pose2D(head[j, 0], head[j, 1])
            try:
                return self.make_plan(pose, goal), int(j)
            except GoalOccupied:
                # a route point near a wall may lie in a cell whose centre is too close
                near = self._escape_cell(goal, radius=0.1)
                if near is not None:
                    try:
                        path = self.make_plan(pose, near)
                        return Path(np.vstack([path.xy, [[goal.x, goal.y]]]), None), int(j)
                    except PlanningError:
                        pass
            except PlanningError:
                continue
        return None

    def static_costmap(self):
        """The costmap of the map and the keepout zones alone — the drop-offs and bumps
        marked so far included — without what the lidar senses now."""
        return self._static().costmap

    def _static(self, bumps: bool = True):
        """The costmap of the map and keepout zones alone (built on demand); without the
        bump marks for ``bumps=False``."""
        cached = self._static_costmap if bumps else self._floor_costmap
        if cached is None:
            zones = [z for z in self.global_costmap.layer("keepout").zones
                     if bumps or z.name != "bump"]
            cached = global_costmap(
                self._grid, robot=self.robot, keepout=zones, with_obstacle_layer=False,
                inflation=self.params.inflation,
            )
            if bumps:
                self._static_costmap = cached
            else:
                self._floor_costmap = cached
        return cached

    def _statically_reachable(self, start: Pose2D, goal: Pose2D) -> bool:
        """Whether a plan exists on the map alone (no sensed obstacles)."""
        static = self._static().costmap
        start = self._escape_cell(start, costmap=static) or start
        try:
            plan(static, start, goal, self.params.astar, workspace=self._workspace)
        except PlanningError:
            return False
        return True

    def reachable_points(self, xy: np.ndarray, slack: float = 0.1) -> np.ndarray:
        """Which points of the route ``xy`` (N, 2) lie (within ``slack`` m) in the part of
        the free space, on the map and the keepout zones alone — the drop-offs marked so
        far included — that holds most of the route: floor that a drop-off found since
        cuts off from the rest is not. Bump marks do not count (the drive loop goes round
        them), nor does the robot's own spot (a mark may close it in for a moment)."""
        from scipy import ndimage

        xy = np.asarray(xy, float).reshape(-1, 2)
        if len(xy) == 0:
            return np.ones(0, bool)
        static = self._static(bumps=False).costmap
        free = static.data < self.params.astar.lethal_cost
        labels, _ = ndimage.label(free)  # 4-connected, as A* cannot cut a blocked corner
        rr, cc = static.world_to_cell(xy[:, 0], xy[:, 1])
        inside = static.in_bounds(rr, cc)
        k = int(math.ceil(slack / static.resolution))
        near = ndimage.grey_dilation(labels, size=(2 * k + 1, 2 * k + 1)) if k > 0 else labels
        lab = np.zeros(len(xy), np.int64)
        lab[inside] = near[rr[inside], cc[inside]]
        if not lab.any():
            return np.ones(len(xy), bool)  # nothing to tell the parts apart by
        main = int(np.bincount(lab[lab > 0]).argmax())
        mine = ndimage.binary_dilation(labels == main, iterations=k) if k > 0 else labels == main
        out = np.zeros(len(xy), bool)
        out[inside] = mine[rr[inside], cc[inside]]
        return out

    def _escape_cell(self, pose: Pose2D, radius: float = 0.4, costmap=None) -> Pose2D | None:
        cm = costmap if costmap is not None else self.global_costmap.costmap
        r0, c0 = cm.world_to_cell(pose.x, pose.y)
        k = int(math.ceil(radius / cm.resolution))
        rs = slice(max(0, r0 - k), min(cm.height, r0 + k + 1))
        cs = slice(max(0, c0 - k), min(cm.width, c0 + k + 1))
        ok = cm.data[rs, cs] < self.params.astar.lethal_cost
        if not ok.any():
            return None
        rr, cc = np.nonzero(ok)
        rr, cc = rr + rs.start, cc + cs.start
        i = int(np.argmin((rr - r0) ** 2 + (cc - c0) ** 2))
        x, y = cm.cell_to_world(rr[i], cc[i])
        return Pose2D(x, y, pose.theta)

    def _path_blocked(self, path: Path, pose: Pose2D, search: int | None = None) -> bool:
        """Whether the plan ahead of the robot (from its closest vertex, looked for among
        the first ``search`` vertices) crosses an inscribed or lethal local-costmap cell."""
        xy = np.ascontiguousarray(path.xy, dtype=np.float64)
        ahead = _ahead_of(xy, float(pose.x), float(pose.y), -1 if search is None else search,
                          float(self.params.blocked_lookahead), 0.25)
        if len(ahead) == 0:
            return False
        if self.params.footprint_margin is not None:
            return not bool(np.all(self._body_clear(self.local_costmap.costmap, ahead)))
        costs = self.local_costmap.costmap.cost_at(ahead[:, 0], ahead[:, 1], outside=0)
        return bool(np.any((np.asarray(costs) >= INSCRIBED_INFLATED_OBSTACLE)
                           & (np.asarray(costs) != 255)))

    def _body_clear(self, cm, xy: np.ndarray) -> np.ndarray:
        """Whether the body (radius + ``footprint_margin``) at each point stays off the
        lethal cells of costmap ``cm`` (exact: :func:`~cleanbot.control.dwa.footprint_clear`)."""
        from cleanbot.control.dwa import footprint_clear

        radius = float(self.robot.body_radius) + float(self.params.footprint_margin or 0.0)
        return footprint_clear(cm.data, cm.resolution, (cm.origin.x, cm.origin.y),
                               xy[:, 0], xy[:, 1], radius)

    def _recovery_sequence(self):
        r = self.robot
        return [
            ("clear_local", None),
            ("spin", Spin(angle=math.pi / 2, speed=min(1.0, r.max_angular_speed))),
            ("clear_global", None),
            ("wait", Wait(self.params.recovery_wait)),
            ("backup", BackUp(distance=0.15, speed=min(0.06, r.max_linear_speed))),
            ("spin", Spin(angle=-math.pi, speed=min(1.0, r.max_angular_speed))),
            ("wait", Wait(self.params.recovery_wait)),
        ]

    def _step(self, twist: Twist):
        obs = self.io.step(twist, self.params.control_dt)
        self.twist = twist
        if obs.collided:
            self.total_collisions += 1
        pose = self._observe(obs)
        if obs.collided and twist.v > 1e-3 and self.params.mark_bumps:
            self._mark_bump(pose)
        if obs.cliff.any or self._cliff_on:
            self._mark_cliff(obs.cliff, pose)
        if self.on_cycle is not None:
            self.on_cycle(self, obs, pose)
        return obs, pose

    # ------------------------------------------------------------------ public API
    def navigate_to(self, goal: Pose2D, *, check_yaw: bool = False) -> NavResult:
        """Drive to ``goal``; returns when it is reached or the navigation fails."""
        return self._drive(goal, check_yaw=check_yaw)

    def follow_path(self, xy: np.ndarray, *, spacing: float = 0.05) -> NavResult:
        """Drive along a given path (e.g. coverage lanes) as one continuous motion.

        The path is followed as the global plan; where something sensed blocks it, the
        robot plans an A* detour to the first free point of the path beyond the blockage
        and carries on from there. The result's goal is the path's last point.
        """
        route = densify(np.asarray(xy, float).reshape(-1, 2), spacing)
        if len(route) < 2:
            raise ConfigError("a path to follow needs at least two distinct points")
        d = route[-1] - route[-2]
        goal = Pose2D(route[-1, 0], route[-1, 1], math.atan2(d[1], d[0]))
        return self._drive(goal, route=route)

    def _drive(self, goal: Pose2D, *, check_yaw: bool = False,
               route: np.ndarray | None = None) -> NavResult:
        from cleanbot.core.jit import serial_kernels

        with serial_kernels():  # one control cycle's worth of work per kernel call
            return self._drive_loop(goal, check_yaw, route)

    def _drive_loop(self, goal: Pose2D, check_yaw: bool, route: np.ndarray | None
                    ) -> NavResult:
        p = self.params
        pose = self._start()
        self.validate_goal(goal)
        t0 = self._last_obs.time
        follower = _RouteFollower(route) if route is not None else None
        deadline = None
        planned_route = None
        if follower is not None:
            planned_route = Path(route, None)
            deadline = t0 + p.timeout_base + p.timeout_per_m * _length(route)
        if follower is not None and math.hypot(route[0, 0] - pose.x,
                                               route[0, 1] - pose.y) > p.join_distance:
            # the route begins away from the robot (a route resumed further on): drive to
            # it on an A* plan first instead of pursuing a point across the room
            found = self._connector(route, pose)
            if found is not None:
                follower.set_detour(*found)
        driven = [(pose.x, pose.y)]
        result = NavResult(goal, False, None, 0.0, 0.0, None, np.empty((0, 2)))
        result.planned = planned_route
        collisions0 = self.total_collisions
        progress = ProgressChecker(p.progress_radius, p.progress_window)
        progress.reset(pose, t0)
        recoveries = self._recovery_sequence()
        n_recoveries = 0
        path: Path | None = None
        last_plan_t = -1e9
        infeasible_since: float | None = None
        last_failure = "stuck"
        active = None  # running recovery behaviour
        twist = Twist()
        blocked_since: float | None = None
        while True:
            now = self._last_obs.time
            if self._last_obs.done:
                return self._finish(result, False, "fell", t0, driven, collisions0)
            # safety first: back away from a drop-off (then plan anew around it), or off
            # something unseen that stopped the body (it is now marked)
            backoffs = [("cliff", 0.15, 0.1)] if self._cliff_pending else []
            backoffs += [("bump", 0.08, 0.06)] if self._bump_pending else []
            self._cliff_pending = self._bump_pending = False
            for name, distance, speed in backoffs:
                active = BackUp(distance=distance,
                                speed=min(speed, self.robot.max_linear_speed))
                active.start(pose, now)
                result.recoveries.append(name)
                path = None
                if follower is not None:
                    follower.detour = None
            if follower is not None:
                follower.advance(pose)
                result.reached = follower.route[follower.k]
            at_end = follower is None or follower.at_end()
            if at_end and self.goal_checker.position_reached(pose, goal):
                if not check_yaw or self.goal_checker.reached(pose, goal):
                    # come to rest before reporting success
                    while abs(self.twist.v) > 1e-3 or abs(self.twist.w) > 1e-3:
                        _, pose = self._step(Twist())
                        driven.append((pose.x, pose.y))
                        if abs(self._last_obs.twist.v) < 1e-3:
                            break
                    return self._finish(result, True, None, t0, driven, collisions0)
                err = wrap_angle(goal.theta - pose.theta)
                twist = Twist(0.0, math.copysign(min(self.robot.max_angular_speed,
                                                     max(0.25, 1.5 * abs(err))), err))
                _, pose = self._step(twist)
                driven.append((pose.x, pose.y))
                continue
            if deadline is not None and now > deadline:
                return self._finish(result, False, "timeout", t0, driven, collisions0)

            if active is not None:
                twist = active.tick(pose, now, self.local_costmap.costmap)
                if twist is None:
                    active = None
                    progress.reset(pose, now)
                    last_plan_t = -1e9
                    infeasible_since = None
                    continue
            else:
                if follower is not None:
                    path = follower.plan()
                    blocked = self._path_blocked(path, pose, search=10)
                    if blocked and p.blocked_wait > 0:
                        # something sensed stands in the way: a person or a pet usually
                        # walks on, so stop and wait a little before driving round it
                        if blocked_since is None:
                            blocked_since = now
                        if now - blocked_since < p.blocked_wait:
                            progress.reset(pose, now)
                            _, pose = self._step(Twist())
                            driven.append((pose.x, pose.y))
                            continue
                    elif not blocked:
                        blocked_since = None
                    if blocked:
                        follower.detour = None
                        found = self._detour(follower.route[follower.k:], pose)
                        if found is not None:
                            follower.set_detour(*found)
                            path = follower.plan()
                        else:
                            path = None
                            last_failure = "blocked"
                need_plan = follower is None and (
                    path is None or now - last_plan_t >= p.replan_period
                    or self._path_blocked(path, pose))
                if need_plan:
                    try:
                        path = self.make_plan(pose, goal)
                        result.replans += 1
                        if result.planned is None:
                            result.planned = path
                            length = path.length()
                            deadline = t0 + p.timeout_base + p.timeout_per_m * length
                    except GoalOutsideMap:
                        raise
                    except GoalOccupied:
                        path = None
                        if not self._statically_reachable(pose, goal):
                            # a keepout added since (a drop-off found there) covers it
                            return self._finish(result, False, "no path", t0, driven,
                                                collisions0)
                        last_failure = "blocked"  # something seen (a person) stands there
                    except PlanningError:
                        path = None
                        if not self._statically_reachable(pose, goal):
                            # walls alone separate robot and goal: no recovery can help
                            return self._finish(result, False, "no path", t0, driven,
                                                collisions0)
                        last_failure = "blocked"  # by something sensed: recover and retry
                    last_plan_t = now
                stuck = progress.is_stuck(pose, now)
                twist = None
                if path is not None and not stuck:
                    tic = time.perf_counter()
                    cm = self.local_costmap.costmap
                    res = self.controller.compute(
                        pose, self._last_obs.twist, path.xy[:200], cm.data, cm.resolution,
                        (cm.origin.x, cm.origin.y), search=40, sure_clear=self._sure_clear,
                    )
                    result.control_ms.append(1000.0 * (time.perf_counter() - tic))
                    if res.feasible:
                        infeasible_since = None
                        twist = res.twist
                    else:
                        infeasible_since = now if infeasible_since is None else infeasible_since
                        last_failure = "blocked"
                        if now - infeasible_since < p.infeasible_patience:
                            twist = Twist()
                if twist is None:
                    # no plan, stuck, or no safe arc for too long: next recovery
                    if stuck:
                        last_failure = "stuck" if last_failure != "blocked" else last_failure
                    if n_recoveries >= p.max_recoveries:
                        return self._finish(result, False, last_failure, t0, driven, collisions0)
                    name, behaviour = recoveries[n_recoveries % len(recoveries)]
                    n_recoveries += 1
                    result.recoveries.append(name)
                    if name == "clear_local":
                        self.local_costmap.clear()
                    elif name == "clear_global":
                        self.global_costmap.clear()
                    else:
                        active = behaviour
                        active.start(pose, now)
                    if deadline is None:
                        deadline = t0 + p.timeout_base
                    path = None if last_failure == "no path" else path
                    infeasible_since = None
                    progress.reset(pose, now)
                    twist = Twist()
            _, pose = self._step(twist)
            driven.append((pose.x, pose.y))

    def follow_waypoints(self, goals: Sequence[Pose2D], *, stop_on_failure: bool = False
                         ) -> list[NavResult]:
        """Visit ``goals`` in order; a failed waypoint is reported and skipped."""
        out = []
        for g in goals:
            r = self.navigate_to(g)
            out.append(r)
            if stop_on_failure and not r.succeeded:
                break
        return out

    def _finish(self, result: NavResult, ok: bool, reason, t0, driven, collisions0) -> NavResult:
        xy = np.asarray(driven, float)
        result.succeeded = ok
        result.reason = reason
        result.duration = self._last_obs.time - t0
        result.distance = float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else 0.0
        result.driven = xy
        result.collisions = self.total_collisions - collisions0
        result.final_pose = self.pose
        return result


def densify(xy: np.ndarray, spacing: float) -> np.ndarray:
    """Points along the polyline ``xy`` at most ``spacing`` apart (vertices kept,
    repeated points dropped).

    >>> densify(np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]]), 0.4).round(3).tolist()
    [[0.0, 0.0], [0.333, 0.0], [0.667, 0.0], [1.0, 0.0]]
    """
    if len(xy) == 0:
        return xy
    keep = np.concatenate([[True], np.hypot(*np.diff(xy, axis=0).T) > 1e-9])
    xy = xy[keep]
    out = [xy[:1]]
    for a, b in zip(xy[:-1], xy[1:], strict=True):
        n = max(1, int(math.ceil(math.hypot(*(b - a)) / spacing)))
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a + t * (b - a))
    return np.vstack(out)


def _length(xy: np.ndarray) -> float:
    return float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else 0.0


def _advance(route: np.ndarray, k: int, pose: Pose2D, window: float = 0.6) -> int:
    """Progress index along ``route``: the closest point within ``window`` metres of
    path ahead of ``k`` (never going back, never jumping to a neighbouring lane)."""
    return int(_advance_index(np.ascontiguousarray(route, dtype=np.float64), int(k),
                              float(pose.x), float(pose.y), float(window)))


@njit(cache=True)
def _ahead_of(xy, x, y, search, look, skip):
    """The vertices of the polyline ``xy`` more than ``skip`` and at most ``look`` m of
    travel beyond its vertex nearest to ``(x, y)`` (the first of the nearest, looked for
    among the first ``search`` vertices; all when ``search < 0``)."""
    n = xy.shape[0]
    m = n if search < 0 else min(search, n)
    i = 0
    best = np.inf
    for j in range(m):
        d = math.hypot(xy[j, 0] - x, xy[j, 1] - y)
        if d < best:
            best = d
            i = j
    out = np.empty((max(n - i - 1, 0), 2))
    k = 0
    along = 0.0
    for j in range(i, n - 1):
        along += math.hypot(xy[j + 1, 0] - xy[j, 0], xy[j + 1, 1] - xy[j, 1])
        if along > look:
            break
        if along > skip:
            out[k, 0] = xy[j + 1, 0]
            out[k, 1] = xy[j + 1, 1]
            k += 1
    return out[:k]


@njit(cache=True)
def _advance_index(route, k, x, y, window):
    best = np.inf
    i = k
    for j in range(k, last_within(route, k, window) + 1):
        d = math.hypot(route[j, 0] - x, route[j, 1] - y)
        if d < best:
            best = d
            i = j
    return i if best < 0.5 else k


class _RouteFollower:
    """Progress along a given route, and the detour currently taken around a blockage."""

    def __init__(self, route: np.ndarray) -> None:
        self.route = route
        self.k = 0  # route index the robot has reached
        self.detour: np.ndarray | None = None
        self.rejoin = 0  # route index the detour leads to
        self.ip = 0  # progress index along the detour

    def set_detour(self, detour: Path, j: int) -> None:
        self.detour = detour.xy
        self.rejoin = self.k + j
        self.ip = 0

    def advance(self, pose: Pose2D) -> None:
        if self.detour is None:
            self.k = _advance(self.route, self.k, pose)
            return
        self.ip = _advance(self.detour, self.ip, pose)
        r = self.route[self.rejoin]
        if self.ip >= len(self.detour) - 3 or math.hypot(r[0] - pose.x, r[1] - pose.y) < 0.2:
            self.k, self.detour = self.rejoin, None  # back on the route

    def plan(self) -> Path:
        if self.detour is None:
            return Path(self.route[self.k:], None)
        return Path(np.vstack([self.detour[self.ip:], self.route[self.rejoin + 1:]]), None)

    def at_end(self) -> bool:
        return self.detour is None and self.k >= len(self.route) - 3


def visible_band(grid, base: Pose2D, depth: float, half: float, *, rays: int = 37
                 ) -> np.ndarray:
    """The part of the rectangle ahead of ``base`` (``depth`` along its heading, ``half``
    to either side) that ``base`` sees past the occupied cells of ``grid``, as ``(K, 2)``
    polygon corners: the rectangle itself where no wall cuts it (or without a map), else
    ``base`` and the ends of ``rays`` rays fanned over the half plane ahead, each stopped
    at the rectangle's edge or the first occupied cell.

    >>> from cleanbot.maps.grid import OccupancyGrid
    >>> d = np.zeros((20, 20), np.int8); d[:, 12] = 100          # a wall at x = 0.6 m
    >>> g = OccupancyGrid(d, 0.05)
    >>> band = visible_band(g, Pose2D(0.3, 0.5, 0.0), 0.6, 0.2)   # cut at the wall
    >>> bool(band[:, 0].max() < 0.61), round(float(band[:, 1].min()), 3)
    (True, 0.3)
    >>> visible_band(g, Pose2D(0.1, 0.5, 0.0), 0.3, 0.2).tolist()   # short of it: whole
    [[0.1, 0.3], [0.4, 0.3], [0.4, 0.7], [0.1, 0.7]]
    """
    rect = transform_points(base, [[0.0, -half], [depth, -half], [depth, half], [0.0, half]])
    if grid is None:
        return rect
    occ = grid.occupied_mask()
    phi = np.linspace(-0.5 * math.pi, 0.5 * math.pi, rays)
    cos_p, sin_p = np.cos(phi), np.sin(phi)
    with np.errstate(divide="ignore"):
        reach = np.minimum(np.where(cos_p > 1e-9, depth / np.maximum(cos_p, 1e-9), np.inf),
                           np.where(np.abs(sin_p) > 1e-9, half / np.abs(sin_p), np.inf))
    step = 0.25 * grid.resolution
    t = np.arange(0.5 * grid.resolution, float(reach.max()) + step, step)
    dx, dy = transform_points((0.0, 0.0, base.theta), np.column_stack([cos_p, sin_p])).T
    wx = base.x + dx[:, None] * t[None, :]
    wy = base.y + dy[:, None] * t[None, :]
    r, col = grid.world_to_cell(wx, wy)
    inside = grid.in_bounds(r, col)
    hit = np.zeros(wx.shape, bool)
    hit[inside] = occ[r[inside], col[inside]]
    hit &= t[None, :] <= reach[:, None]
    if not hit.any():
        return rect
    first = np.where(hit.any(1), t[np.argmax(hit, axis=1)] - 0.5 * step, np.inf)
    dist = np.minimum(reach, first)
    ends = np.column_stack([base.x + dx * dist, base.y + dy * dist])
    return np.vstack([[base.x, base.y], ends])
