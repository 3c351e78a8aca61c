"""The online graph SLAM mapper: scan-matching front end, pose-graph back end.

Each scan that passes the motion filter becomes a node. Its pose is predicted from the
odometry since the previous node and corrected by matching the scan against a likelihood
field of the recent nodes (:mod:`cleanbot.slam.scan_matching`); the match is a constraint
to the previous node. Loop closures against older submaps
(:mod:`cleanbot.slam.loop_closure`) add constraints to old nodes; the pose graph
(:class:`cleanbot.slam.pose_graph.PoseGraph`) is then optimised, closures that the rest of
the graph contradicts are removed, and the map is rebuilt from the optimised poses when
asked for.

Frames (REP 105): node poses are ``base_footprint`` in ``map``; odometry is
``base_footprint`` in ``odom``; :attr:`MapperResult.correction` is ``map → odom``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import Pose2D, compose_arrays, relative_arrays, transform_points
from cleanbot.core.types import LaserScan
from cleanbot.maps.grid import OccupancyGrid
from cleanbot.slam.loop_closure import LoopCloser, LoopClosureParams
from cleanbot.slam.occupancy import LogOddsMap, OccupancyParams, build_map
from cleanbot.slam.pose_graph import PoseGraph
from cleanbot.slam.scan_matching import (
    LikelihoodGrid,
    MotionFilter,
    MotionFilterParams,
    ScanMatcher,
    ScanMatcherParams,
    crop_surface,
    facing_normals,
    scan_surface,
    scan_to_points,
)

__all__ = ["MapperParams", "MapperResult", "Mapper"]


@dataclass(frozen=True, kw_only=True)
class MapperParams:
    """Parameters of :class:`Mapper` (one options object per component).

    Attributes
    ----------
    resolution
        Resolution of the map (m).
    match_resolution
        Resolution of the front end's likelihood grid (m; ``None``: ``resolution``).
    max_range
        Usable range: longer readings are no-hit readings (m).
    match_max_range
        Only points up to this range are used for scan matching (m).
    voxel
        Scan points are thinned to one per ``voxel`` cell for matching (m; 0 keeps all).
    search_voxel
        A further thinning for the branch-and-bound search only (m; 0 keeps all).
    sigma
        Standard deviation of the likelihood field (m).
    local_map_nodes, local_map_distance
        The front end matches against the last ``local_map_nodes`` nodes within
        ``local_map_distance`` of travel (a long local map anchors the heading over more
        of the recent trajectory, which keeps the drift over ten nodes down).
    moving_nodes, moving_margin
        Points of a new scan that lie where one of the last ``moving_nodes`` nodes' beams
        (and the beams beside them) passed more than ``moving_margin`` m beyond are left
        out of matching and of the node: something moved there (a person, a pet), and
        matching it against the walls would pull the pose (0 nodes: keep every point).
    linear_window, angular_window
        Front-end search window around the odometry prediction (m, rad); it grows by
        ``window_growth`` times the odometry motion (m per m, rad per rad).
    min_match_score
        Below this score the front end falls back on odometry.
    odom_sigma_translation, odom_sigma_rotation
        Odometry error per metre / per radian of motion (the prior of the match, and the
        edge when the match fails).
    odom_sigma_heading
        Heading error of the odometry per metre driven (rad/m).
    odom_floor_translation, odom_floor_rotation
        Odometry error of any step, however short (m, rad).
    match_sigma_floor_translation, match_sigma_floor_rotation
        Lower bounds of a match's standard deviations in the graph (m, rad).
    optimize_every
        Accepted loop closures are optimised at once when they move the current node by
        more than ``optimize_shift``; otherwise after at most this many nodes.
    optimize_shift
        See ``optimize_every`` (m).
    optimize_iterations
        Iterations of each optimisation.
    outlier_chi2
        Loop edges above this χ² after optimisation are removed.
    sensor_offset
        Pose of the laser in the robot (``base_footprint``) frame.
    loop_closure
        Search for loop closures against older submaps.
    refine_from_seed
        The front end also refines from the odometry prediction and keeps whichever
        refinement reaches the lower objective (scan plus odometry prior): along a
        corridor the lattice winner may lie anywhere on the axis the scan leaves open.
    surface_field
        The likelihood fields of the local map and of the loop-closure submaps are spread
        from the surfaces between neighbouring hits (:func:`~cleanbot.slam.scan_matching.
        scan_surface`) rather than from the hits alone. With ``sigma`` below the beam
        spacing the field of bare hits is a row of bumps along each wall, and a scan
        matched against it locks its beams onto the old ones: during a turn on the spot,
        onto the angles of the earlier scans, a heading error of a fraction of the beam
        spacing that every later node inherits.
    """

    resolution: float = 0.05
    match_resolution: float | None = None
    max_range: float = 30.0
    match_max_range: float = 30.0
    voxel: float = 0.0
    search_voxel: float = 0.15
    sigma: float = 0.05
    local_map_nodes: int = 24
    moving_nodes: int = 0
    moving_margin: float = 0.2
    local_map_distance: float = 24.0
    linear_window: float = 0.25
    angular_window: float = math.radians(8.0)
    window_growth: float = 0.3
    max_linear_window: float = 0.6
    max_angular_window: float = math.radians(35.0)
    min_match_score: float = 0.25
    odom_sigma_translation: float = 0.1
    odom_sigma_rotation: float = 0.1
    odom_sigma_heading: float = 0.02
    odom_floor_translation: float = 0.02
    odom_floor_rotation: float = math.radians(1.0)
    match_sigma_floor_translation: float = 0.01
    match_sigma_floor_rotation: float = math.radians(0.1)
    optimize_every: int = 20
    optimize_shift: float = 0.1
    optimize_iterations: int = 15
    outlier_chi2: float = 16.27
    motion: MotionFilterParams = field(default_factory=MotionFilterParams)
    loop: LoopClosureParams = field(default_factory=LoopClosureParams)
    occupancy: OccupancyParams | None = None
    sensor_offset: Pose2D = field(default_factory=Pose2D)
    loop_closure: bool = True
    refine_from_seed: bool = True
    surface_field: bool = False

    def __post_init__(self) -> None:
        for name in ("resolution", "max_range", "match_max_range", "sigma",
                     "local_map_distance", "max_linear_window", "max_angular_window",
                     "odom_sigma_translation", "odom_sigma_rotation",
                     "odom_floor_translation", "odom_floor_rotation",
                     "match_sigma_floor_translation", "match_sigma_floor_rotation",
                     "optimize_shift", "outlier_chi2"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be a positive number, got {v}")
        if self.match_resolution is not None and not (
            self.match_resolution > 0 and math.isfinite(self.match_resolution)
        ):
            raise ConfigError(f"match_resolution must be positive, got {self.match_resolution}")
        if self.odom_sigma_heading < 0:
            raise ConfigError(f"odom_sigma_heading must be >= 0, got {self.odom_sigma_heading}")
        if self.voxel < 0 or self.search_voxel < 0 or self.window_growth < 0:
            raise ConfigError("voxel and window_growth must be non-negative")
        if self.linear_window < 0 or self.angular_window < 0:
            raise ConfigError("search windows must be non-negative")
        if self.moving_nodes < 0 or not self.moving_margin > 0:
            raise ConfigError("moving_nodes must be >= 0 and moving_margin positive")
        if self.local_map_nodes < 1 or self.optimize_every < 1 or self.optimize_iterations < 1:
            raise ConfigError("local_map_nodes, optimize_every, optimize_iterations must be >= 1")
        if not 0.0 <= self.min_match_score < 1.0:
            raise ConfigError(f"min_match_score must lie in [0, 1), got {self.min_match_score}")

    @classmethod
    def for_lidar(cls, spec, **overrides) -> MapperParams:
        """The preset for a short-range 360° lidar such as the robot's (``LidarSpec``).

        Dense scans with centimetre noise and wheel odometry that is good in distance but
        poor in heading: a sharp likelihood field on a finer matching grid (and in the loop
        closer), spread from the surfaces between neighbouring hits (a field sharper than
        the beam spacing, spread from bare hits, would lock the heading onto the beam
        angles of earlier scans), a tight odometry prior on translation (it keeps the
        matcher from following a person walking ahead along a featureless corridor), the
        prior taking part in the choice between the lattice winner and the seed, hits
        marked behind the surface by three times the range noise, and a hit worth as much
        as a pass-through (a cell is occupied once at least as many beams end in it as
        cross it: a person walking by, or a surface on a cell border, does not thicken the
        walls), and four loop-closure candidates per search instead of two (with a 3.5 m
        range the submaps nearest by straight-line distance often lie behind a wall and
        fail to match, and with only two tries the submaps that saw the same room are
        never tried: a heading error the front end picked up early, e.g. from a pet
        moving next to the robot, then turns the whole map), and the points of a person
        or a pet walking where the last six nodes saw floor left out of matching (at long
        range a small heading error of the prediction would throw walls out too, so the
        long-range defaults keep every point). ``overrides`` replace any field.

        >>> from cleanbot.robot.description import load_robot_model
        >>> p = MapperParams.for_lidar(load_robot_model().lidar)
        >>> p.max_range, p.occupancy_params().hit_depth
        (3.5, 0.03)
        """
        noise = float(getattr(spec, "noise_std", 0.01))
        rmax = float(spec.range_max)
        values = dict(
            max_range=rmax,
            match_max_range=rmax,
            sigma=0.02,
            match_resolution=0.025,
            refine_from_seed=True,
            surface_field=True,
            odom_sigma_translation=0.03,
            odom_floor_translation=0.005,
            sensor_offset=spec.pose,
            loop=LoopClosureParams(sigma=0.02, resolution=0.025, accept_distance=0.05,
                                   max_candidates=4),
            moving_nodes=6,
        )
        values.update(overrides)
        values.setdefault("occupancy", OccupancyParams(
            resolution=values.get("resolution", 0.05), max_range=rmax, clear_range=rmax,
            hit_depth=round(3.0 * noise, 6), hit_log_odds=0.5, miss_log_odds=-0.5))
        return cls(**values)

    def occupancy_params(self) -> OccupancyParams:
        """The mapping parameters (``occupancy``, or defaults at this resolution/range)."""
        if self.occupancy is not None:
            return self.occupancy
        return OccupancyParams(resolution=self.resolution, max_range=self.max_range,
                               clear_range=min(6.0, self.max_range))


@dataclass(frozen=True, slots=True)
class MapperResult:
    """Outcome of :meth:`Mapper.update`.

    ``pose`` is the robot in ``map``; ``correction`` the ``map → odom`` transform;
    ``node`` the index of the node added (or -1); ``score`` the front-end match score.
    """

    pose: Pose2D
    correction: Pose2D
    node_added: bool
    node: int = -1
    score: float = 0.0
    loop_closures: int = 0


class Mapper:
    """Online graph SLAM; see the module documentation.

    >>> m = Mapper(MapperParams())
    >>> m.trajectory().shape
    (0, 4)
    """

    def __init__(self, params: MapperParams | None = None) -> None:
        self.params = params or MapperParams()
        p = self.params
        self.matcher = ScanMatcher(ScanMatcherParams(
            linear_window=p.linear_window, angular_window=p.angular_window, max_depth=4,
            refine_from_seed=p.refine_from_seed,
        ))
        self.loop_closer = LoopCloser(p.loop)
        self.motion_filter = MotionFilter(p.motion)
        self.graph = PoseGraph()
        self._poses = np.zeros((0, 3))
        self._odom: list[np.ndarray] = []
        self._stamps: list[float] = []
        self._scans: list[LaserScan] = []
        self._points: list[np.ndarray] = []  # body-frame matching points per node
        self._surfaces: list[tuple[np.ndarray, np.ndarray]] = []  # body points, links
        self._search_points: list[np.ndarray] = []  # thinned copies for the search
        self._oriented: list[tuple[np.ndarray, np.ndarray]] = []  # points, facing normals
        self._world: dict[int, np.ndarray] = {}  # node -> matching points in the world
        self._world_surf: dict[int, np.ndarray] = {}  # node -> surface points in the world
        self._travel: list[float] = []
        self._reach: list[float] = []  # how far each node's scan could see (m)
        self._loop_edges: dict[int, tuple[int, int]] = {}  # edge id -> (i, j)
        self._unoptimized = 0
        self._since_opt = 0
        self._updates: list[tuple[float, int, np.ndarray]] = []  # stamp, node, offset
        self._map: LogOddsMap | None = None
        self._map_nodes = 0
        self._map_dirty = False
        self.n_loop_closures = 0
        self.n_removed_closures = 0
        self.n_optimizations = 0
        self._offset = p.sensor_offset.as_array()

    # -- public API ------------------------------------------------------------------------
    @property
    def num_nodes(self) -> int:
        return len(self._poses)

    def update(
        self, scan: LaserScan, odom: Pose2D, stamp: float, *, odom_uncertain: bool = False
    ) -> MapperResult:
        """Process one scan with the odometry pose at its time; see :class:`MapperResult`."""
        o = odom.as_array() if isinstance(odom, Pose2D) else np.asarray(odom, float)
        n = self.num_nodes
        if n and not self.motion_filter.accept(o, stamp):
            last = n - 1
            off = relative_arrays(self._odom[last], o)
            self._updates.append((stamp, last, off))
            pose = compose_arrays(self._poses[last], off)
            return MapperResult(Pose2D.from_array(pose), self._correction(), False)
        if not n:
            self.motion_filter.accept(o, stamp)
        pts = self._body_points(scan)
        score = 1.0
        if n == 0:
            pose = o.copy()
            info = None
        else:
            pts = self._static_points(pts, o)
            pose, info, score = self._match(pts, o, odom_uncertain)
        node = self._add_node(pose, o, stamp, scan, pts, info, self._body_surface(scan))
        self._updates.append((stamp, node, np.zeros(3)))
        closures = 0
        if self.params.loop_closure:
            closures = self._close_loops(node)
        return MapperResult(Pose2D.from_array(self._poses[node]), self._correction(), True,
                            node, float(score), closures)

    def map(self, resolution: float | None = None) -> OccupancyGrid:
        """The occupancy grid from all nodes at their current (optimised) poses."""
        occ = self.params.occupancy_params()
        if resolution is not None and abs(resolution - occ.resolution) > 1e-12:
            from dataclasses import replace

            occ = replace(occ, resolution=float(resolution))
            return build_map(self._poses, self._scans, occ, sensor_offset=self.params.sensor_offset
                             ).to_occupancy_grid()
        return self._current_map().to_occupancy_grid()

    def log_odds_map(self) -> LogOddsMap:
        """The (up to date) log-odds map at the parameters' resolution."""
        return self._current_map()

    def trajectory(self) -> np.ndarray:
        """(N, 4) ``[t, x, y, θ]`` of the nodes at their current estimates."""
        if not self.num_nodes:
            return np.zeros((0, 4))
        return np.column_stack([np.asarray(self._stamps), self._poses])

    def scans(self) -> list[LaserScan]:
        """The scans of the nodes, in node order (rows of :meth:`trajectory`)."""
        return list(self._scans)

    def update_poses(self) -> np.ndarray:
        """(M, 4) ``[t, x, y, θ]`` of every :meth:`update` call, from the current estimates.

        Scans that did not become nodes are placed by odometry from their last node.
        """
        if not self._updates:
            return np.zeros((0, 4))
        t = np.array([u[0] for u in self._updates])
        k = np.array([u[1] for u in self._updates])
        off = np.array([u[2] for u in self._updates])
        return np.column_stack([t, compose_arrays(self._poses[k], off)])

    def finish(self) -> None:
        """Optimise any pending loop closures (call at the end of a run)."""
        if self._unoptimized:
            self._optimize()

    # -- front end ---------------------------------------------------------------------------
    def _body_points(self, scan: LaserScan) -> np.ndarray:
        p = self.params
        pts = scan_to_points(scan, min(p.match_max_range, p.max_range), voxel=p.voxel)
        return _offset_points(self._offset, pts)

    def _body_surface(self, scan: LaserScan) -> tuple[np.ndarray, np.ndarray] | None:
        """The scan's surfaces (body-frame points and links) when ``surface_field``."""
        p = self.params
        if not p.surface_field:
            return None
        pts, links = scan_surface(scan, min(p.match_max_range, p.max_range))
        return _offset_points(self._offset, pts), links

    def _local_grid(self, center: np.ndarray, scan_pts: np.ndarray, margin: float):
        """Likelihood field of the recent nodes, cropped to where the scan can land."""
        p = self.params
        n = self.num_nodes
        travel = np.asarray(self._travel)
        first = max(0, n - p.local_map_nodes)
        ids = [k for k in range(first, n) if travel[n - 1] - travel[k] <= p.local_map_distance]
        links = None
        if p.surface_field:
            world = [self._world_surface(k) for k in ids]
            links = (np.concatenate([self._surfaces[k][1] for k in ids]) if ids
                     else np.zeros(0, bool))
        else:
            world = [self._world_points(k) for k in ids]
        pts = np.concatenate(world) if world else np.zeros((0, 2))
        # the scan at the prediction, grown by the window and the rotation it allows
        here = transform_points(center, scan_pts)
        box = (min(here[:, 0].min(), center[0]) - margin, max(here[:, 0].max(), center[0]) + margin,
               min(here[:, 1].min(), center[1]) - margin, max(here[:, 1].max(), center[1]) + margin)
        if len(pts):
            m = ((pts[:, 0] >= box[0]) & (pts[:, 0] <= box[1])
                 & (pts[:, 1] >= box[2]) & (pts[:, 1] <= box[3]))
            if links is None:
                pts = pts[m]
            else:
                pts, links = crop_surface(pts, links, m)
        if len(pts):
            box = (pts[:, 0].min(), pts[:, 0].max(), pts[:, 1].min(), pts[:, 1].max())
        # margin: the pyramid's top block, so that its bounds stay exact at the border
        res = p.match_resolution or p.resolution
        return LikelihoodGrid.from_points(pts, res, p.sigma, margin=16 * res, bounds=box,
                                          links=links)

    def _world_points(self, k: int) -> np.ndarray:
        """Node ``k``'s matching points in the world at its current pose (cached)."""
        w = self._world.get(k)
        if w is None:
            w = self._world[k] = transform_points(self._poses[k], self._points[k])
        return w

    def _world_surface(self, k: int) -> np.ndarray:
        """Node ``k``'s surface points in the world at its current pose (cached)."""
        w = self._world_surf.get(k)
        if w is None:
            w = self._world_surf[k] = transform_points(self._poses[k], self._surfaces[k][0])
        return w

    def _predict(self, odom: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The odometry motion since the last node and the pose it predicts."""
        last = self.num_nodes - 1
        delta = relative_arrays(self._odom[last], odom)
        return delta, compose_arrays(self._poses[last], delta)

    def _match(self, pts: np.ndarray, odom: np.ndarray, uncertain: bool):
        p = self.params
        delta, pred = self._predict(odom)
        dist = math.hypot(delta[0], delta[1])
        rot = abs(float(delta[2]))
        lw = min(p.linear_window + p.window_growth * dist, p.max_linear_window)
        aw = min(p.angular_window + p.window_growth * (rot + 0.5 * dist), p.max_angular_window)
        if uncertain:
            lw, aw = p.max_linear_window, p.max_angular_window
        odom_info = self._odom_information(dist, rot, uncertain)
        if len(pts) < 10:
            return pred, odom_info, 0.0
        pts = self._covered(pts, pred)
        rmax = float(np.sqrt((pts**2).sum(1)).max())
        grid = self._local_grid(pred, pts, lw + rmax * math.sin(min(aw, 1.5)) + 0.2)
        res = self.matcher.match(grid, pts, pred, linear_window=lw, angular_window=aw,
                                 prior_information=odom_info,
                                 search_points=_thin(pts, p.search_voxel))
        if not res.success or res.score < p.min_match_score:
            return pred, odom_info, res.score
        return res.pose, self._match_information(res.covariance), res.score

    def _static_points(self, pts: np.ndarray, odom: np.ndarray) -> np.ndarray:
        """``pts`` (body frame) without those that lie, at the odometry prediction, where
        a recent node saw through (see ``moving_nodes``); all of them when fewer than
        half would be left."""
        p = self.params
        n = self.num_nodes
        if p.moving_nodes <= 0 or n == 0 or len(pts) == 0:
            return pts
        world = transform_points(self._predict(odom)[1], pts)
        moving = np.zeros(len(pts), bool)
        for k in range(max(0, n - p.moving_nodes), n):
            sensor = compose_arrays(self._poses[k], self._offset)
            moving |= _seen_through(world, sensor, self._scans[k], p.moving_margin)
        if np.count_nonzero(~moving) < 0.5 * len(pts):
            return pts
        return pts[~moving]

    def _covered(self, pts: np.ndarray, pred: np.ndarray) -> np.ndarray:
        """The points the recent nodes could have seen (within their usable range).

        Points beyond the local map's reach would pull the match backwards along a
        corridor (sliding back puts them onto known wall); they are left out.
        """
        p = self.params
        n = self.num_nodes
        ids = range(max(0, n - p.local_map_nodes), n)
        world = transform_points(pred, pts)
        sensors = compose_arrays(self._poses[list(ids)], self._offset)
        reach = np.array([self._reach[k] for k in ids]) - 2.0 * p.resolution
        d2 = ((world[:, None, :] - sensors[None, :, :2]) ** 2).sum(-1)
        ok = (d2 <= (reach**2)[None, :]).any(1)
        return pts[ok] if np.count_nonzero(ok) >= 20 else pts

    def _odom_information(self, dist: float, rot: float, uncertain: bool) -> np.ndarray:
        p = self.params
        st = p.odom_sigma_translation * dist + p.odom_floor_translation
        sr = p.odom_sigma_rotation * rot + p.odom_sigma_heading * dist + p.odom_floor_rotation
        if uncertain:
            st, sr = 1.0, math.radians(45.0)
        return np.diag([1.0 / st**2, 1.0 / st**2, 1.0 / sr**2])

    def _match_information(self, cov: np.ndarray) -> np.ndarray:
        p = self.params
        floor = np.diag([p.match_sigma_floor_translation**2] * 2
                        + [p.match_sigma_floor_rotation**2])
        c = cov + floor
        info = np.linalg.inv(c)
        return 0.5 * (info + info.T)

    # -- graph --------------------------------------------------------------------------------
    def _add_node(self, pose, odom, stamp, scan, pts, info, surface=None) -> int:
        node = self.graph.add_node(pose)
        if node == 0:
            self.graph.fix(0)
            travel = 0.0
        else:
            prev = self._poses[node - 1]
            z = relative_arrays(prev, pose)
            self.graph.add_edge(node - 1, node, z, info)
            travel = self._travel[-1] + math.hypot(z[0], z[1]) + 0.2 * abs(z[2])
        self._poses = np.vstack([self._poses, np.asarray(pose, float)[None, :]])
        self._odom.append(np.asarray(odom, float).copy())
        self._stamps.append(float(stamp))
        self._scans.append(scan)
        self._points.append(pts)
        if self.params.surface_field:
            self._surfaces.append(surface)
        self._search_points.append(_thin(pts, self.params.search_voxel))
        self._oriented.append((pts, facing_normals(pts, self._offset[:2])))
        self._travel.append(travel)
        self._reach.append(min(p_match_range(self.params), float(scan.range_max)))
        self.loop_closer.add_node(node, travel)
        return node

    def _close_loops(self, node: int) -> int:
        lc = self.loop_closer
        if self.params.surface_field:
            lc.finish_submaps(self._poses, [sf[0] for sf in self._surfaces],
                              upto=max(0, node - self.params.local_map_nodes),
                              links=[sf[1] for sf in self._surfaces], oriented=self._oriented)
        else:
            lc.finish_submaps(self._poses, self._points,
                              upto=max(0, node - self.params.local_map_nodes),
                              oriented=self._oriented)
        found = lc.search(node, self._poses, np.asarray(self._travel), self._points[node],
                          self._search_points[node], oriented=self._oriented[node])
        shift = 0.0
        for c in found:
            info = self._match_information(c.covariance)
            eid = self.graph.add_edge(c.i, c.j, c.z, info)
            self._loop_edges[eid] = (c.i, c.j)
            moved = compose_arrays(c.correction, self._poses[node])
            shift = max(shift, math.hypot(moved[0] - self._poses[node][0],
                                          moved[1] - self._poses[node][1]))
        self.n_loop_closures += len(found)
        self._unoptimized += len(found)
        self._since_opt += 1
        if self._unoptimized and (shift > self.params.optimize_shift
                                  or self._since_opt >= self.params.optimize_every):
            self._optimize()
        return len(found)

    def _optimize(self) -> None:
        p = self.params
        self.graph.poses = self._poses
        self.graph.optimize(p.optimize_iterations, robust="huber")
        # drop the loop closures the rest of the graph contradicts, then re-optimise
        bad = [e for e in self.graph.outlier_edges(p.outlier_chi2) if e in self._loop_edges]
        if bad:
            for e in bad:
                self.graph.remove_edge(e)
                del self._loop_edges[e]
            self.n_removed_closures += len(bad)
            self.graph.optimize(p.optimize_iterations, robust="huber")
        self._poses = self.graph.poses
        self._world.clear()
        self._world_surf.clear()
        self._unoptimized = 0
        self._since_opt = 0
        self.n_optimizations += 1
        self._map_dirty = True
        self.loop_closer.clear_pending()

    def _correction(self) -> Pose2D:
        n = self.num_nodes
        if not n:
            return Pose2D()
        mo = compose_arrays(self._poses[n - 1], relative_arrays(self._odom[n - 1], np.zeros(3)))
        return Pose2D.from_array(mo)

    # -- map ----------------------------------------------------------------------------------
    def _current_map(self) -> LogOddsMap:
        occ = self.params.occupancy_params()
        n = self.num_nodes
        if self._map is None or self._map_dirty:
            self._map = build_map(self._poses, self._scans, occ,
                                  sensor_offset=self.params.sensor_offset)
            self._map_nodes = n
            self._map_dirty = False
        elif self._map_nodes < n:
            sensor = compose_arrays(self._poses[self._map_nodes:n], self._offset)
            for k, sp in zip(range(self._map_nodes, n), sensor, strict=True):
                self._map.insert_scan(sp, self._scans[k])
            self._map_nodes = n
        return self._map


def p_match_range(p: MapperParams) -> float:
    return min(p.match_max_range, p.max_range)


def _thin(pts: np.ndarray, voxel: float) -> np.ndarray:
    """One point per ``voxel`` cell (the first in scan order); all points for ``voxel=0``."""
    if voxel <= 0 or len(pts) == 0:
        return pts
    key = np.floor(pts / voxel).astype(np.int64)
    _, idx = np.unique(key[:, 0] * 1_000_003 + key[:, 1], return_index=True)
    return pts[np.sort(idx)]


def _seen_through(world: np.ndarray, sensor: np.ndarray, scan: LaserScan,
                  margin: float) -> np.ndarray:
    """Which ``world`` points lie where ``scan``, taken from ``sensor`` (x, y, θ), saw
    free space at least ``margin`` m beyond them: the beam towards the point and the two
    beside it all reached farther (a no-hit beam reaches ``range_max``; a point outside
    the field of view or a ``nan`` reading is not seen through).

    >>> from cleanbot.core.types import LaserScan
    >>> s = LaserScan(np.full(8, 3.0), 0.0, np.pi / 4, 0.1, 3.5, 0.0)
    >>> _seen_through(np.array([[1.0, 0.0], [2.9, 0.0], [0.0, 1.0]]), np.zeros(3), s, 0.2)
    array([ True, False,  True])
    """
    r = np.asarray(scan.ranges, float)
    n = len(r)
    if n == 0 or len(world) == 0:
        return np.zeros(len(world), bool)
    free = np.where(np.isinf(r), scan.range_max, r)
    free = np.where(np.isnan(free), 0.0, free)
    dx = world[:, 0] - sensor[0]
    dy = world[:, 1] - sensor[1]
    dist = np.hypot(dx, dy)
    bearing = np.arctan2(dy, dx) - sensor[2] - scan.angle_min
    inc = float(scan.angle_increment)
    full = abs(n * inc) >= 2.0 * np.pi - 1.5 * abs(inc)
    if full:
        bearing = np.mod(bearing, 2.0 * np.pi)
    else:
        bearing = (bearing + np.pi) % (2.0 * np.pi) - np.pi
        bearing = np.where(bearing < -0.5 * abs(inc), bearing + 2.0 * np.pi, bearing)
    i = np.rint(bearing / inc).astype(np.int64)
    out = np.ones(len(world), bool)
    for d in (-1, 0, 1):
        j = i + d
        if full:
            j = np.mod(j, n)
            ok = np.ones(len(j), bool)
        else:
            ok = (j >= 0) & (j < n)
            j = np.clip(j, 0, n - 1)
        out &= ok & (free[j] > dist + margin)
    return out


def _offset_points(offset: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Sensor-frame points in the body frame (``offset``: the sensor's pose in it)."""
    return transform_points(offset, pts) if np.any(offset != 0.0) else pts
