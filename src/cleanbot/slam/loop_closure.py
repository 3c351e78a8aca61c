"""Loop closure: submaps of old nodes, a wide branch-and-bound search, strict verification.

Consecutive nodes are grouped into *submaps*. When a submap is complete its likelihood
grid (and the max pyramid of the search) is built once, in the frame of the submap's
middle node as it stood then (the *anchor*); the submap is treated as rigid afterwards
(Hess et al. 2016). A new node is matched against the finished submaps near its current
estimate that are far enough back along the trajectory (so not the recent ones), within a
wide window; a hit is a constraint between the anchor node and the new node.

A wrong loop closure is worse than none, so a match becomes a constraint only when

1. its lattice score and its refined score both reach ``min_score``;
2. its translational standard deviation (from the Gauss–Newton Hessian) is small, which
   rejects matches that slide along a featureless corridor;
3. the surfaces it lays on top of each other were seen from the same side: a wall seen
   from one room and the same wall seen from the next are two faces a wall's thickness
   apart, and a scan of one room matches the other room's face of it well (at most
   ``max_opposite`` of the scan's points next to a submap point may face the other way);
4. it agrees with the current estimate (the map correction it implies is below
   ``accept_distance`` / ``accept_angle``), or else a match of *another* node from the
   recent ones, against any submap, implies the same correction within
   ``consistency_distance`` / ``consistency_angle`` (two independent scans seeing the same
   displacement of the recent trajectory against the old map).

The mapper re-checks accepted closures after optimisation (χ² of the edge residuals) and
drops those the rest of the graph contradicts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import compose_arrays, relative_arrays, transform_points, wrap_angle
from cleanbot.slam.scan_matching import LikelihoodGrid, ScanMatcher, ScanMatcherParams

__all__ = ["LoopClosureParams", "Submap", "LoopConstraint", "LoopCloser"]


@dataclass(frozen=True, kw_only=True)
class LoopClosureParams:
    """Parameters of the loop-closure search and its verification.

    Attributes
    ----------
    submap_nodes
        Nodes per submap (at most).
    submap_distance
        A submap is also closed once its nodes span this much travel (m).
    search_radius
        Submaps whose nearest node (current estimate) is within this distance are tried.
    min_chain_distance
        Only submaps at least this far back along the trajectory (m of travel) are tried.
    max_candidates
        At most this many submaps are tried per node (nearest first).
    linear_window, angular_window
        Largest half-widths of the search (m, rad).
    min_linear_window, min_angular_window, window_per_meter, angle_per_meter
        The window grows from the minimum with the travel since the last accepted closure
        (the drift accumulated by the front end since the map was last tied together).
    search_every
        Search for closures at every ``search_every``-th node.
    min_score
        Required mean likelihood of the scan points (lattice and refined).
    max_std
        Largest allowed translational standard deviation of the match (m).
    accept_distance, accept_angle
        A match whose implied correction is below both is accepted at once.
    consistency_distance, consistency_angle
        Agreement required between two matches of different nodes.
    confirm_nodes
        Matches of the last ``confirm_nodes`` nodes can confirm each other.
    side_radius, max_opposite
        A scan point whose nearest submap point lies within ``side_radius`` (m) faces the
        other way when their normals (towards the sensors that saw them) are nearly
        opposite (more than about 155° apart: the two faces of a wall); a match with more
        than ``max_opposite`` of such pairs is rejected (1 turns the check off).
    resolution, sigma
        Likelihood grid of a submap (m).
    max_depth
        Branch-and-bound depth (2^depth cells per side at the top level).
    """

    submap_nodes: int = 12
    submap_distance: float = 6.0
    search_radius: float = 5.0
    min_chain_distance: float = 10.0
    max_candidates: int = 2
    linear_window: float = 2.0
    angular_window: float = math.radians(25.0)
    min_linear_window: float = 0.3
    min_angular_window: float = math.radians(4.0)
    window_per_meter: float = 0.04
    angle_per_meter: float = math.radians(0.4)
    search_every: int = 2
    min_score: float = 0.55
    max_std: float = 0.05
    accept_distance: float = 0.10
    accept_angle: float = math.radians(2.0)
    consistency_distance: float = 0.15
    consistency_angle: float = math.radians(2.0)
    confirm_nodes: int = 4
    side_radius: float = 0.05
    max_opposite: float = 0.2
    resolution: float = 0.05
    sigma: float = 0.05
    max_depth: int = 6

    def __post_init__(self) -> None:
        if self.submap_nodes < 1:
            raise ConfigError(f"submap_nodes must be >= 1, got {self.submap_nodes}")
        for name in ("submap_distance", "search_radius", "linear_window", "angular_window",
                     "max_std", "accept_distance", "accept_angle", "consistency_distance",
                     "consistency_angle", "side_radius", "resolution", "sigma"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be positive, got {getattr(self, name)}")
        if self.min_chain_distance < 0:
            raise ConfigError("min_chain_distance must be non-negative")
        if self.min_linear_window < 0 or self.min_angular_window < 0:
            raise ConfigError("minimum windows must be non-negative")
        if self.window_per_meter < 0 or self.angle_per_meter < 0 or self.search_every < 1:
            raise ConfigError("window growth must be non-negative and search_every >= 1")
        if self.max_candidates < 0 or self.confirm_nodes < 1:
            raise ConfigError("max_candidates must be >= 0 and confirm_nodes >= 1")
        if not 0.0 <= self.max_opposite <= 1.0:
            raise ConfigError(f"max_opposite must lie in [0, 1], got {self.max_opposite}")
        if not 0.0 < self.min_score < 1.0:
            raise ConfigError(f"min_score must lie in (0, 1), got {self.min_score}")


@dataclass(eq=False)
class Submap:
    """A rigid group of consecutive nodes with its likelihood grid (built when finished)."""

    id: int
    node_ids: list[int]
    start_travel: float
    anchor: int = -1
    anchor_pose: np.ndarray | None = None
    grid: LikelihoodGrid | None = None
    side: tuple | None = None  # (KD-tree of the points, their facing normals), world

    @property
    def finished(self) -> bool:
        return self.grid is not None


@dataclass(frozen=True, eq=False)
class LoopConstraint:
    """A verified (or pending) loop closure: node ``j`` seen from anchor node ``i``."""

    i: int
    j: int
    z: np.ndarray
    covariance: np.ndarray
    score: float
    submap: int
    correction: np.ndarray = field(repr=False)


class LoopCloser:
    """Keeps the submaps and finds verified loop closures for new nodes."""

    def __init__(
        self, params: LoopClosureParams | None = None, matcher: ScanMatcher | None = None
    ) -> None:
        self.params = params or LoopClosureParams()
        p = self.params
        self.matcher = matcher or ScanMatcher(
            ScanMatcherParams(
                linear_window=p.linear_window, angular_window=p.angular_window,
                max_depth=p.max_depth, min_score=p.min_score,
            )
        )
        self.submaps: list[Submap] = []
        self.node_submap: list[int] = []
        self._pending: list[LoopConstraint] = []
        self.attempts = 0
        self.matches = 0
        self.rejected_inconsistent = 0
        self.rejected_side = 0
        self._last_closure_travel: float | None = None

    # -- submaps -------------------------------------------------------------------------
    def add_node(self, node_id: int, travel: float) -> None:
        """Register a new node (in order) and assign it to the open submap."""
        p = self.params
        if not self.submaps or self.submaps[-1].finished or (
            len(self.submaps[-1].node_ids) >= p.submap_nodes
            or travel - self.submaps[-1].start_travel >= p.submap_distance
        ):
            self._close_open()
            self.submaps.append(Submap(len(self.submaps), [], travel))
        self.submaps[-1].node_ids.append(node_id)
        self.node_submap.append(self.submaps[-1].id)

    def _close_open(self) -> None:
        if self.submaps and not self.submaps[-1].finished:
            self.submaps[-1].anchor = -2  # marked for building

    def finish_submaps(self, poses: np.ndarray, points: list[np.ndarray], upto: int,
                       links: list[np.ndarray] | None = None,
                       oriented: list[tuple[np.ndarray, np.ndarray]] | None = None) -> None:
        """Build the grids of closed submaps whose nodes are all older than node ``upto``.

        ``points`` are the nodes' body-frame reference points; ``links`` (optional) their
        surface links (:func:`~cleanbot.slam.scan_matching.scan_surface`); ``oriented``
        (optional) the nodes' body-frame points and facing normals
        (:func:`~cleanbot.slam.scan_matching.facing_normals`) for the side check.
        """
        p = self.params
        for sm in self.submaps:
            if sm.finished or sm.anchor != -2 or max(sm.node_ids) >= upto:
                continue
            ids = sm.node_ids
            sm.anchor = ids[len(ids) // 2]
            sm.anchor_pose = poses[sm.anchor].copy()
            world = [transform_points(poses[k], points[k]) for k in ids]
            pts = np.concatenate(world) if world else np.zeros((0, 2))
            lk = None
            if links is not None:
                lk = np.concatenate([links[k] for k in ids]) if ids else np.zeros(0, bool)
            sm.grid = LikelihoodGrid.from_points(
                pts, p.resolution, p.sigma, margin=p.linear_window + 0.5, links=lk
            )
            if oriented is not None and p.max_opposite < 1.0:
                sm.side = _side_index([oriented[k] for k in ids], poses[ids])

    # -- search --------------------------------------------------------------------------
    def candidates(self, node_id: int, poses: np.ndarray, travel: np.ndarray) -> list[Submap]:
        """Finished submaps near node ``node_id`` and far enough back along the path."""
        p = self.params
        done = [sm for sm in self.submaps if sm.finished]
        if not done:
            return []
        sizes = np.array([len(sm.node_ids) for sm in done])
        ids = np.concatenate([sm.node_ids for sm in done])
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        last_travel = np.maximum.reduceat(travel[ids], starts)
        d2 = ((poses[ids, :2] - poses[node_id, :2]) ** 2).sum(1)
        nearest = np.sqrt(np.minimum.reduceat(d2, starts))
        ok = (travel[node_id] - last_travel >= p.min_chain_distance) & (nearest <= p.search_radius)
        order = [int(k) for k in np.flatnonzero(ok)[np.argsort(nearest[ok], kind="stable")]]
        return [done[k] for k in order[: p.max_candidates]]

    def search(
        self,
        node_id: int,
        poses: np.ndarray,
        travel: np.ndarray,
        points: np.ndarray,
        search_points: np.ndarray | None = None,
        oriented: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> list[LoopConstraint]:
        """Try the candidate submaps for node ``node_id``; return the accepted closures.

        ``points`` are the node's scan points in its body frame (``search_points`` a
        thinned copy for the search; ``oriented`` its points and facing normals for the
        side check, see :meth:`finish_submaps`).
        """
        p = self.params
        self._pending = [c for c in self._pending if node_id - c.j < p.confirm_nodes]
        accepted: list[LoopConstraint] = []
        if len(points) < 10 or node_id % p.search_every:
            return accepted
        drift = travel[node_id] - (
            self._last_closure_travel if self._last_closure_travel is not None else 0.0
        )
        lw = min(p.linear_window, p.min_linear_window + p.window_per_meter * drift)
        aw = min(p.angular_window, p.min_angular_window + p.angle_per_meter * drift)
        spts = search_points if search_points is not None else points
        for sm in self.candidates(node_id, poses, travel):
            self.attempts += 1
            a = sm.anchor
            # node_id's current estimate, expressed in the submap's (build-time) frame
            rel_now = relative_arrays(poses[a], poses[node_id])
            seed = compose_arrays(sm.anchor_pose, rel_now)
            res = self.matcher.match(sm.grid, points, seed, linear_window=lw, angular_window=aw,
                                     search_points=spts)
            if not res.success or res.score < p.min_score:
                continue
            std = math.sqrt(max(np.linalg.eigvalsh(res.covariance[:2, :2]).max(), 0.0))
            if std > p.max_std:
                continue
            if (sm.side is not None and oriented is not None
                    and _opposite_share(sm.side, oriented, res.pose, p.side_radius)
                    > p.max_opposite):
                self.rejected_side += 1
                continue
            self.matches += 1
            z = relative_arrays(sm.anchor_pose, res.pose)
            predicted = compose_arrays(poses[a], z)
            corr = _correction(predicted, poses[node_id])
            c = LoopConstraint(a, node_id, z, res.covariance, res.score, sm.id, corr)
            if _small(corr, poses[node_id], p.accept_distance, p.accept_angle):
                accepted.append(c)
                continue
            confirm = [
                q for q in self._pending
                if q.j != node_id
                and _agree(q.correction, corr, poses[node_id], p.consistency_distance,
                           p.consistency_angle)
            ]
            if confirm:
                accepted.append(c)
                accepted.extend(q for q in confirm if q not in accepted)
                self._pending = [q for q in self._pending if q not in confirm]
            else:
                self.rejected_inconsistent += 1
                self._pending.append(c)
        if accepted:
            self._last_closure_travel = float(travel[node_id])
        return accepted

    def clear_pending(self) -> None:
        """Forget unconfirmed matches (after the graph changed)."""
        self._pending.clear()


def _oriented_world(oriented: tuple[np.ndarray, np.ndarray], pose
                    ) -> tuple[np.ndarray, np.ndarray]:
    """A node's points that have a facing normal, and those normals, in the world."""
    p_body, n_body = oriented
    ok = np.any(n_body != 0.0, axis=1)
    return (transform_points(pose, p_body[ok]),
            transform_points((0.0, 0.0, pose[2]), n_body[ok]))


def _side_index(oriented: list[tuple[np.ndarray, np.ndarray]], poses: np.ndarray):
    """KD-tree of the nodes' points that have a normal, and those normals, in the world."""
    from scipy.spatial import cKDTree

    pairs = [_oriented_world(o, pose) for o, pose in zip(oriented, poses, strict=True)]
    if not pairs or sum(len(p) for p, _ in pairs) == 0:
        return None
    return (cKDTree(np.concatenate([p for p, _ in pairs])),
            np.concatenate([n for _, n in pairs]))


def _opposite_share(side, oriented: tuple[np.ndarray, np.ndarray], pose: np.ndarray,
                    radius: float) -> float:
    """Share of the scan points (at ``pose``) next to a submap point that face the other
    way (normals more than about 155° apart); 0 with fewer than 10 such pairs."""
    tree, normals = side
    q, nq = _oriented_world(oriented, pose)
    if len(q) < 10:
        return 0.0
    dist, idx = tree.query(q, distance_upper_bound=radius)
    near = np.isfinite(dist)
    if np.count_nonzero(near) < 10:
        return 0.0
    dots = (nq[near] * normals[idx[near]]).sum(1)
    return float(np.count_nonzero(dots < -0.9) / len(dots))


def _correction(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """The world-frame transform ``C`` with ``C ⊕ current = target``."""
    inv = relative_arrays(current, np.zeros(3))  # current⁻¹
    return compose_arrays(target, inv)


def _small(corr: np.ndarray, at: np.ndarray, dist: float, ang: float) -> bool:
    moved = compose_arrays(corr, at)
    return bool(
        math.hypot(moved[0] - at[0], moved[1] - at[1]) <= dist
        and abs(wrap_angle(moved[2] - at[2])) <= ang
    )


def _agree(c1: np.ndarray, c2: np.ndarray, at: np.ndarray, dist: float, ang: float) -> bool:
    a = compose_arrays(c1, at)
    b = compose_arrays(c2, at)
    return bool(
        math.hypot(a[0] - b[0], a[1] - b[1]) <= dist and abs(wrap_angle(a[2] - b[2])) <= ang
    )
