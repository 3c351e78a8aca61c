"""Adaptive Monte Carlo localization on a known map (AMCL).

Thrun, Burgard, Fox, *Probabilistic Robotics* (2005) ch. 8 (MCL, augmented MCL with
``alpha_slow`` / ``alpha_fast``, table 8.3), Fox, "Adapting the sample size in particle
filters through KLD-sampling" (IJRR 2003), with the parameter names of Nav2's ``amcl``.

One update (:meth:`Amcl.update`) with a scan and the odometry pose at its time, in
tracking mode (after :meth:`Amcl.set_initial_pose`, or once global localization has
settled):

1. **Gate.** The first scan is always used. After that the filter updates only once
   the odometry moved ``update_min_d`` metres or turned ``update_min_a`` radians since
   the last update; in between the last map→odom correction is applied to the odometry.
2. **Motion.** Every particle moves by a noisy copy of the odometry motion
   (:func:`~cleanbot.localization.motion_models.sample_motion_model_odometry`).
3. **Sensor.** Weights are multiplied by the likelihood-field model of ``laser_max_beams``
   beams evenly spaced over the usable readings, with ``laser_free_probes`` free-space
   probes per beam (a beam that would pass through an obstacle, or a particle on one,
   scores as a random reading; a no-return beam through free space as a perfect hit;
   see :mod:`~cleanbot.localization.sensor_models`).
4. **Recovery bookkeeping.** ``w_avg`` is the ``B``-th root of the scan's marginal
   likelihood ``Σ w_i p(z | x_i)`` over the ``B`` beams used (a per-beam likelihood, so
   scans with different numbers of usable beams compare, and one that the particles
   explaining the scan dominate: injected particles do not drag it down, which would
   feed ever more injection); the short-term average ``w_fast`` and the long-term average
   ``w_slow`` follow it with rates ``recovery_alpha_fast`` and ``recovery_alpha_slow``.
   The injection fraction is ``max(0, 1 - w_fast / w_slow)``, but none while the
   estimate's own fit is at least ``recovery_max_fit`` (the averages dip whenever a
   person hides the walls or a new view comes in, and particles scattered over the floor
   then are pure cost: a filter whose estimate explains the scan is not lost, and a
   kidnapping is caught by the watch below); when the fit is below ``fit_localized`` it is
   at least ``recovery_min_fraction`` (a filter that was never localized — global
   localization that settled on a wrong place — has no drop of the fit to detect).
5. **Resampling** — only when the effective sample size ``1 / Σ w²`` drops below
   ``resample_threshold · N`` or particles are to be injected. The new particle count is
   chosen by KLD sampling (Fox 2003) between ``min_particles`` and ``max_particles``:
   candidates drawn from the weights are binned (``kld_bin_xy`` × ``kld_bin_xy`` ×
   ``kld_bin_yaw``), and the count is the first ``n`` with ``n >= kld_limit(k(n))`` for
   ``k(n)`` occupied bins among the first ``n`` candidates. The particles themselves are
   then drawn by low-variance (systematic) resampling. ``fraction · max_particles``
   injected particles are added (the total capped at ``max_particles``): random poses on
   free cells (at least ``min_clearance`` from obstacles), each the best of
   ``recovery_candidates`` random poses scored on ``recovery_beams`` beams of the
   current scan and then aligned with the scan by ``recovery_refine_iterations``
   Gauss–Newton steps, so that recovery needs far fewer particles than blind injection.
6. **Estimate** (from the weighted cloud, before step 5). The main cluster is the set
   of particles within ``cluster_radius`` / ``cluster_yaw`` of the heaviest KLD bin's
   mean; its weighted mean is refined by a Gauss–Newton alignment of all valid beams
   with the distance field (accepted when it moves the mean by less than
   ``refine_max_correction``).

**Global mode** (:meth:`Amcl.global_localization`, and re-localization). A particle
cloud spread over a large floor is too thin to hold every look-alike place, and it
collapses onto one of them by chance. Instead the filter keeps a few competing
hypotheses (:class:`~cleanbot.localization.hypotheses.HypothesisSet`):

* **Proposals.** On the first scan, then every ``global_search_every`` updates, a
  correlative search of the scan over all free space
  (:class:`~cleanbot.localization.place_recognition.PlaceRecognizer`) proposes the
  ``global_top_k`` best distinct poses. A proposal not already held joins the set with
  the tempered score it earns on the window's earlier scans (followed back along the
  odometry, at most ``global_history`` updates), so that a late hypothesis is judged on
  the same evidence as the old ones.
* **Tracking the hypotheses.** Each update moves every hypothesis by the odometry,
  aligns it with the scan (Gauss–Newton, rejected beyond ``refine_max_correction``) and
  adds ``hypothesis_temper · (log p(z | x_i) − max_j log p(z | x_j))`` to its score
  (free-space-aware likelihood). Hypotheses ``prune_margin`` behind the best are dropped;
  near-duplicates (``merge_xy``, ``merge_yaw``) are merged.
* **Hand-over.** When the best hypothesis leads every other by at least
  ``localize_margin``, has been scored on ``global_min_age`` scans, the set has been
  followed for ``global_min_age`` updates, its fit is at least ``fit_localized``, and a
  fresh search on this scan finds no rival, the particle cloud is drawn about it
  (``handover_xy_std``, ``handover_yaw_std``) and tracking resumes. Until then the
  estimate is the best hypothesis and the particles show the set (in proportion to the
  posterior).

**Re-localization** (tracking mode). The filter goes back to global mode, keeping the
pose it had as one hypothesis with a head start of ``relocalize_bonus``, when

* the fit stayed below ``fit_lost`` for ``relocalize_after`` updates in a row (scored
  from the first of them), or
* the cloud would report ``"localized"`` more than ``jump_xy`` / ``jump_yaw`` away from
  where the last ``"localized"`` correction puts the robot now (recovery particles took
  over somewhere else: scored from this scan on, the earlier ones may predate a
  kidnapping).

So a kidnapped robot is found by the place proposals, and a recovery that lands on a
look-alike place is checked before it is reported. While the check runs, the estimate
stays with the hypothesis that continues the pose the filter had, until that one is
pruned or another dominates: in a long corridor a look-alike place may lead for a few
scans, and driving on it meanwhile loses the robot for real.

**Status rule** (:class:`LocalizationEstimate`). In global mode the status is ``"lost"``
when the best hypothesis fits worse than ``fit_lost`` and ``"uncertain"`` otherwise —
never ``"localized"`` while rivals are within ``localize_margin``. In tracking mode, with
``fit`` the mean hit likelihood ``exp(-d² / 2 sigma_hit²)`` of all valid beams at the
estimate and ``spread_xy`` / ``spread_yaw`` the standard deviations of the whole weighted
particle cloud about the estimate (largest eigenvalue of the x-y block; yaw) — weighted by
the scan, before resampling, so that freshly injected particles do not count — the
status is

* ``"lost"`` when ``fit < fit_lost``, or when ``spread_xy > lost_xy_std`` and
  ``fit < fit_localized`` (a cloud spread over several places whose main cluster still
  fits well is ``"uncertain"``, not lost),
* ``"localized"`` when ``fit >= fit_localized``, ``spread_xy <= localized_xy_std`` and
  ``spread_yaw <= localized_yaw_std``,
* ``"uncertain"`` otherwise (and before the first scan with valid beams).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, fields

import numpy as np
from numba import njit, types
from numba.typed import Dict

from cleanbot.core.errors import CleanbotError, ConfigError
from cleanbot.core.geometry import Pose2D, compose_arrays, wrap_angle
from cleanbot.core.types import LaserScan
from cleanbot.localization.hypotheses import HypothesisSet
from cleanbot.localization.motion_models import sample_motion_model_odometry
from cleanbot.localization.place_recognition import (
    PlaceRecognizer,
    PlaceSearchParams,
    distinct_poses,
)
from cleanbot.localization.sensor_models import (
    Beams,
    LikelihoodField,
    make_beams,
    scan_endpoints,
    select_beams,
)
from cleanbot.maps.distance import distance_to_mask
from cleanbot.maps.grid import OccupancyGrid

__all__ = [
    "AmclParams",
    "Amcl",
    "LocalizationEstimate",
    "LocalizationError",
    "InitialPoseOutsideMap",
    "InitialPoseOccupied",
    "kld_limit",
    "low_variance_resample",
    "STATUSES",
]

STATUSES = ("localized", "uncertain", "lost")


class LocalizationError(CleanbotError):
    """Localization cannot start or continue (bad initial pose, unusable map)."""


class InitialPoseOutsideMap(LocalizationError):
    """The initial pose lies outside the map."""


class InitialPoseOccupied(LocalizationError):
    """The initial pose lies in an occupied or unknown cell."""


@dataclass(frozen=True, kw_only=True)
class AmclParams:
    """Parameters of :class:`Amcl` (Nav2 ``amcl`` names where Nav2 has one).

    Defaults are tuned for the packaged robot (360-beam 3.5 m lidar, 1 % wheel slip).
    """

    # motion model (rotation from rotation, rotation from translation, translation from
    # translation, translation from rotation)
    alpha1: float = 0.05
    alpha2: float = 0.1
    alpha3: float = 0.02
    alpha4: float = 0.02
    # particle count (KLD sampling)
    min_particles: int = 200
    max_particles: int = 4000
    kld_err: float = 0.05
    kld_z: float = 0.99
    kld_bin_xy: float = 0.5
    kld_bin_yaw: float = math.radians(10.0)
    # sensor model
    laser_max_beams: int = 60
    laser_free_probes: int = 8
    sigma_hit: float = 0.08
    z_hit: float = 0.9
    z_rand: float = 0.1
    laser_likelihood_max_dist: float = 2.0
    occupied_threshold: int = 65
    # update gating and resampling
    update_min_d: float = 0.08
    update_min_a: float = 0.15
    resample_threshold: float = 0.5
    # recovery (on by default)
    recovery_alpha_slow: float = 0.001
    recovery_alpha_fast: float = 0.1
    recovery_min_fraction: float = 0.05
    recovery_max_fit: float = 0.8
    recovery_candidates: int = 16
    recovery_beams: int = 24
    recovery_refine_iterations: int = 4
    min_clearance: float = 0.1
    # estimate
    cluster_radius: float = 0.5
    cluster_yaw: float = 0.5
    refine_iterations: int = 8
    refine_max_correction: float = 0.3
    # global localization: place proposals and competing hypotheses
    global_top_k: int = 48
    global_xy_step: float = 0.2
    global_yaw_step: float = math.radians(5.0)
    global_search_every: int = 8
    global_history: int = 150
    global_max_hypotheses: int = 64
    hypothesis_temper: float = 0.1
    localize_margin: float = 6.0
    prune_margin: float = 20.0
    merge_xy: float = 0.25
    merge_yaw: float = 0.25
    global_min_age: int = 3
    handover_xy_std: float = 0.04
    handover_yaw_std: float = 0.03
    # re-localization from tracking (kidnapping)
    relocalize_after: int = 3
    relocalize_bonus: float = 3.0
    jump_xy: float = 0.5
    jump_yaw: float = 0.5
    # status
    fit_localized: float = 0.6
    fit_lost: float = 0.4
    localized_xy_std: float = 0.15
    localized_yaw_std: float = 0.15
    lost_xy_std: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"AmclParams.{f.name} must be a finite number, got {v!r}")
            if v < 0:
                raise ConfigError(f"AmclParams.{f.name} must be >= 0, got {v}")
        for name in ("min_particles", "max_particles", "laser_max_beams", "recovery_candidates",
                     "recovery_beams", "refine_iterations", "laser_free_probes",
                     "recovery_refine_iterations", "occupied_threshold", "global_top_k",
                     "global_search_every", "global_history", "global_max_hypotheses",
                     "global_min_age", "relocalize_after"):
            if int(getattr(self, name)) != getattr(self, name):
                raise ConfigError(f"AmclParams.{name} must be an integer")
        if not 1 <= self.min_particles <= self.max_particles:
            raise ConfigError(
                f"need 1 <= min_particles <= max_particles, got {self.min_particles}, "
                f"{self.max_particles}"
            )
        for name in ("kld_err", "kld_bin_xy", "kld_bin_yaw", "sigma_hit",
                     "laser_likelihood_max_dist", "recovery_candidates", "laser_max_beams",
                     "global_top_k", "global_xy_step", "global_yaw_step", "global_search_every",
                     "global_max_hypotheses", "hypothesis_temper", "relocalize_after"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"AmclParams.{name} must be positive")
        for name in ("resample_threshold", "recovery_alpha_slow", "recovery_alpha_fast",
                     "recovery_min_fraction", "recovery_max_fit", "fit_localized", "fit_lost"):
            if getattr(self, name) > 1:
                raise ConfigError(f"AmclParams.{name} must lie in [0, 1]")
        if self.z_hit + self.z_rand <= 0:
            raise ConfigError("AmclParams: z_hit + z_rand must be positive")
        if self.fit_lost > self.fit_localized:
            raise ConfigError("AmclParams: fit_lost must not exceed fit_localized")
        if self.occupied_threshold > 100:
            raise ConfigError("AmclParams.occupied_threshold must lie in 0..100")

    @property
    def alphas(self) -> tuple[float, float, float, float]:
        return (self.alpha1, self.alpha2, self.alpha3, self.alpha4)


@dataclass(frozen=True, kw_only=True, eq=False)
class LocalizationEstimate:
    """The filter's answer after a scan.

    Attributes
    ----------
    pose : estimated pose of ``base_footprint`` in ``map``.
    covariance : 3x3 covariance of (x, y, yaw) of the particle cloud about ``pose``.
    map_to_odom : the correction ``map → odom`` (``pose = map_to_odom ⊕ odom``).
    status : ``"localized"``, ``"uncertain"`` or ``"lost"`` (rule in the module docstring).
    n_particles : current particle count.
    stamp : time of the scan (s).
    fit : mean hit likelihood of the scan at ``pose`` in [0, 1] (``nan``: no valid beam).
    updated : whether this scan ran a filter update (``False``: gated by the motion).
    """

    pose: Pose2D
    covariance: np.ndarray
    map_to_odom: Pose2D
    status: str
    n_particles: int
    stamp: float
    fit: float = float("nan")
    updated: bool = True


def kld_limit(k, kld_err: float, kld_z: float):
    """Particles needed for ``k`` occupied bins (Fox 2003, eq. 7, Wilson–Hilferty).

    ``n = (k - 1) / (2 ε) · (1 - 2 / (9 (k - 1)) + sqrt(2 / (9 (k - 1))) z)³``; 0 for
    ``k <= 1``. Vectorised over ``k``. ``kld_z`` is used directly as the normal quantile,
    as Nav2 does with ``pf_z``.

    >>> kld_limit(np.array([1, 2, 10]), 0.05, 0.99).tolist()
    [0, 20, 131]
    """
    k = np.asarray(k, dtype=float)
    km1 = np.maximum(k - 1.0, 1.0)
    b = 2.0 / (9.0 * km1)
    x = 1.0 - b + np.sqrt(b) * kld_z
    n = np.ceil(km1 / (2.0 * kld_err) * x * x * x)
    n = np.where(k <= 1.0, 0.0, n)
    return n.astype(np.int64)


@njit(cache=True)
def _bin_key(x, y, th, bin_xy, bin_yaw):
    """The KLD bin of a pose: ``kld_bin_xy`` squares, ``kld_bin_yaw`` sectors from -π."""
    bx = np.int64(math.floor(x / bin_xy))
    by = np.int64(math.floor(y / bin_xy))
    bt = np.int64(math.floor((th + math.pi) / bin_yaw))
    return (bx * 1_000_003 + by) * 1_009 + bt


@njit(cache=True)
def _kld_stop(parts, order, bin_xy, bin_yaw, kld_err, kld_z, min_particles, max_particles):
    """The first ``n`` with ``n >= max(kld_limit(k(n)), min_particles)``, ``k(n)`` the bins
    (:func:`_bin_key`) occupied by the particles ``parts[order[:n]]``; else
    ``max_particles``."""
    seen = Dict.empty(key_type=types.int64, value_type=types.boolean)
    k = 0
    for i in range(order.shape[0]):
        j = order[i]
        key = _bin_key(parts[j, 0], parts[j, 1], parts[j, 2], bin_xy, bin_yaw)
        if key not in seen:
            seen[key] = True
            k += 1
        need = 0
        if k > 1:  # kld_limit, term for term
            km1 = max(k - 1.0, 1.0)
            b = 2.0 / (9.0 * km1)
            x = 1.0 - b + math.sqrt(b) * kld_z
            need = int(math.ceil(km1 / (2.0 * kld_err) * x * x * x))
        if i + 1 >= max(need, min_particles):
            return i + 1
    return max_particles


@njit(cache=True)
def _systematic(weights, n, r):
    """Indices of ``n`` systematic draws from ``weights`` at offset ``r`` in [0, 1): draw
    ``i`` is the first index whose normalised cumulative weight exceeds ``(r + i) / n``."""
    m = weights.shape[0]
    c = np.cumsum(weights)
    c /= c[-1]
    out = np.empty(n, np.int64)
    j = 0
    for i in range(n):
        u = (r + i) / n
        while j < m and c[j] <= u:
            j += 1
        out[i] = min(j, m - 1)
    return out


@njit(cache=True)
def _bin_keys(parts, bin_xy, bin_yaw):
    """:func:`_bin_key` of every pose of ``parts`` (N, 3)."""
    out = np.empty(parts.shape[0], np.int64)
    for i in range(parts.shape[0]):
        out[i] = _bin_key(parts[i, 0], parts[i, 1], parts[i, 2], bin_xy, bin_yaw)
    return out


@njit(cache=True)
def _cluster_mean(parts, w, keys, key, radius, max_yaw):
    """Weighted mean ``(x, y, yaw)`` of the particles whose bin is ``key``, then twice of
    those within ``radius`` m and ``max_yaw`` rad of the mean."""
    cx = cy = ct = 0.0
    for it in range(3):
        sw = sx = sy = ss = sc = 0.0
        for i in range(parts.shape[0]):
            if it == 0:
                take = keys[i] == key
            else:
                dt = parts[i, 2] - ct
                dt = math.atan2(math.sin(dt), math.cos(dt))
                take = (math.hypot(parts[i, 0] - cx, parts[i, 1] - cy) <= radius
                        and abs(dt) <= max_yaw)
            if take:
                sw += w[i]
                sx += w[i] * parts[i, 0]
                sy += w[i] * parts[i, 1]
                ss += w[i] * math.sin(parts[i, 2])
                sc += w[i] * math.cos(parts[i, 2])
        if it > 0 and sw <= 0.0:
            break
        cx, cy, ct = sx / sw, sy / sw, math.atan2(ss, sc)
    return cx, cy, ct


def cluster_mean(parts: np.ndarray, w: np.ndarray, bin_xy: float, bin_yaw: float,
                 radius: float, max_yaw: float) -> tuple[float, float, float]:
    """Weighted mean ``(x, y, yaw)`` of the main cluster of particles ``parts`` (N, 3)
    with weights ``w``: those in the heaviest KLD bin (the one with the lowest key among
    equally heavy ones), then twice those within ``radius`` m and ``max_yaw`` rad of the
    mean so far."""
    parts = np.ascontiguousarray(parts, dtype=float)
    w = np.ascontiguousarray(w, dtype=float)
    keys = _bin_keys(parts, bin_xy, bin_yaw)
    uniq, inv = np.unique(keys, return_inverse=True)
    key = int(uniq[int(np.argmax(np.bincount(inv, weights=w, minlength=uniq.size)))])
    return _cluster_mean(parts, w, keys, key, radius, max_yaw)


def low_variance_resample(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of ``n`` draws by low-variance (systematic) resampling (Thrun table 4.4).

    >>> low_variance_resample(np.array([0.5, 0.0, 0.5]), 4, np.random.default_rng(0)).tolist()
    [0, 0, 2, 2]
    """
    return _systematic(np.ascontiguousarray(weights, dtype=float), int(n), rng.random())


def _subset(beams: Beams, n: int) -> Beams:
    m = len(beams)
    if n <= 0 or m <= n:
        return beams
    idx = (np.arange(n) * m) // n
    return Beams(beams.ends[idx], beams.hit[idx], beams.probes[idx])


@dataclass(eq=False)
class _Step:
    """One filter update remembered for scoring late hypotheses on the scans before them."""

    serial: int
    odom: Pose2D
    beams: Beams
    points: np.ndarray
    ref: float = float("nan")  # the best hypothesis log-likelihood of this scan


class Amcl:
    """Adaptive Monte Carlo localization of one robot on one map.

    Parameters
    ----------
    grid : the known map (``map`` frame).
    params : filter parameters.
    rng : the filter's random generator (motion noise, resampling, injection).
    lidar_pose : pose of the lidar frame in ``base_footprint`` (the origin when omitted).
    z_max : the lidar's maximum range (m), for the random-reading density.

    Start it with :meth:`set_initial_pose` or :meth:`global_localization`, then call
    :meth:`update` with every scan and the odometry pose at the scan's time.
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        params: AmclParams | None = None,
        *,
        rng: np.random.Generator,
        lidar_pose: Pose2D | None = None,
        z_max: float = 3.5,
    ) -> None:
        self.params = params = params if params is not None else AmclParams()
        self.rng = rng
        self.grid = grid
        self.lidar_pose = lidar_pose if lidar_pose is not None else Pose2D()
        self.field = LikelihoodField(
            grid, sigma_hit=params.sigma_hit, z_hit=params.z_hit, z_rand=params.z_rand,
            z_max=z_max, max_dist=params.laser_likelihood_max_dist,
            occupied_threshold=params.occupied_threshold,
        )
        free = grid.free_mask()
        if params.min_clearance > 0:
            clear = distance_to_mask(~free, grid.resolution) >= params.min_clearance
            if (free & clear).any():
                free = free & clear
        self._free_cells = np.flatnonzero(free)
        if self._free_cells.size == 0:
            raise LocalizationError("the map has no free cell to localize in")
        self.particles = np.zeros((0, 3))
        self.weights = np.zeros(0)
        self._last_odom: Pose2D | None = None
        self._map_to_odom = Pose2D()
        self._estimate: LocalizationEstimate | None = None
        self._force_update = True
        self.w_slow = 0.0
        self.w_fast = 0.0
        self.n_updates = 0
        self.n_resamples = 0
        #: ``"tracking"`` (the particle filter) or ``"global"`` (competing hypotheses)
        self.mode = "tracking"
        self.hypotheses = HypothesisSet()
        self.n_searches = 0
        self.n_relocalizations = 0
        self._recognizer: PlaceRecognizer | None = None
        self._history: deque[_Step] = deque(maxlen=max(int(params.global_history), 1))
        self._window_from = 0  # first update serial the hypotheses may be scored on
        self._last_search = -(10**9)
        self._incumbent: np.ndarray | None = None
        self._held_m2o: Pose2D | None = None
        self._global_updates = 0
        self._bad_streak = 0
        self._bad_from = 0
        self._anchor: Pose2D | None = None  # map→odom when last localized (tracking)
        self._last_m2o: Pose2D | None = None  # map→odom at the last tracking update

    # ------------------------------------------------------------------ set-up
    def check_pose(self, pose: Pose2D) -> None:
        """Raise a :class:`LocalizationError` unless ``pose`` lies on a free map cell."""
        if not (math.isfinite(pose.x) and math.isfinite(pose.y) and math.isfinite(pose.theta)):
            raise LocalizationError(f"initial pose must be finite, got {pose}")
        r, c = self.grid.world_to_cell(pose.x, pose.y)
        if not self.grid.in_bounds(r, c):
            raise InitialPoseOutsideMap(
                f"initial pose ({pose.x:.3f}, {pose.y:.3f}) lies outside the map"
            )
        v = int(self.grid.data[r, c])
        if v >= self.params.occupied_threshold:
            raise InitialPoseOccupied(
                f"initial pose ({pose.x:.3f}, {pose.y:.3f}) lies in an occupied map cell"
            )
        if v < 0:
            raise InitialPoseOccupied(
                f"initial pose ({pose.x:.3f}, {pose.y:.3f}) lies in an unknown map cell"
            )

    def set_initial_pose(self, pose: Pose2D, covariance: np.ndarray | None = None) -> None:
        """Start from a pose estimate (rviz's "2D Pose Estimate"): ``max(min_particles,
        max_particles / 4)`` particles drawn from a Gaussian about ``pose``.

        ``covariance`` is the 3x3 covariance of (x, y, yaw); default diag(0.25², 0.25²,
        0.2²) (Nav2's ``initial_cov`` defaults are 0.5² m², 0.5² m², (π/12)²)."""
        self.check_pose(pose)
        cov = np.diag([0.25**2, 0.25**2, 0.2**2]) if covariance is None else covariance
        cov = np.asarray(cov, dtype=float)
        if cov.shape != (3, 3) or not np.all(np.isfinite(cov)):
            raise LocalizationError(f"initial covariance must be a finite 3x3 matrix, got {cov}")
        cov = 0.5 * (cov + cov.T)
        evals, evecs = np.linalg.eigh(cov)
        if evals.min() < -1e-12:
            raise LocalizationError("initial covariance must be positive semi-definite")
        p = self.params
        n = max(p.min_particles, p.max_particles // 4)
        z = self.rng.standard_normal((n, 3))
        d = z @ (evecs * np.sqrt(np.maximum(evals, 0.0))).T
        parts = pose.as_array()[None, :] + d
        parts[:, 2] = wrap_angle(parts[:, 2])
        self.mode = "tracking"
        self.hypotheses.clear()
        self._anchor = None
        self._reset(parts)

    def global_localization(self) -> None:
        """Forget the pose and localize from scratch (the module docstring's global mode).

        The particles are spread uniformly over the free cells (``max_particles``) until
        the first scan; from then on place proposals of every scan compete as hypotheses
        until one of them dominates."""
        self._reset(self._random_free_poses(self.params.max_particles))
        self._enter_global(None)

    @property
    def recognizer(self) -> PlaceRecognizer:
        """The place-proposal search on this map (built on first use)."""
        if self._recognizer is None:
            p = self.params
            self._recognizer = PlaceRecognizer(
                self.field, self.grid.free_mask(),
                PlaceSearchParams(xy_step=p.global_xy_step, yaw_step=p.global_yaw_step,
                                  top_k=p.global_top_k, min_clearance=p.min_clearance),
            )
        return self._recognizer

    def _enter_global(self, incumbent: Pose2D | None, window_from: int | None = None) -> None:
        self.mode = "global"
        self._anchor = self._last_m2o = None
        self.hypotheses.clear()
        self._incumbent = None if incumbent is None else incumbent.as_array()
        self._held_m2o = None  # map→odom of the hypothesis reported (see _global_estimate)
        self._window_from = self.n_updates + 1 if window_from is None else int(window_from)
        self._last_search = -(10**9)
        self._global_updates = 0
        self._bad_streak = 0
        self._force_update = True

    def _reset(self, parts: np.ndarray) -> None:
        self._last_m2o = None  # a new cloud: no jump to watch for against the old one
        self.particles = np.ascontiguousarray(parts, dtype=float)
        self.weights = np.full(len(parts), 1.0 / len(parts))
        self._force_update = True
        self.w_slow = self.w_fast = 0.0
        self._estimate = None
        if self._last_odom is not None:
            # keep pose = map_to_odom ⊕ odom consistent until the next update
            self._map_to_odom = self._cluster_mean() @ self._last_odom.inverse()

    def _random_free_poses(self, n: int) -> np.ndarray:
        g = self.grid
        cells = self._free_cells[self.rng.integers(self._free_cells.size, size=n)]
        r, c = np.unravel_index(cells, g.shape)
        u = self.rng.random((n, 3))
        mx = (c + u[:, 0]) * g.resolution
        my = (r + u[:, 1]) * g.resolution
        o = g.origin
        co, so = math.cos(o.theta), math.sin(o.theta)
        out = np.empty((n, 3))
        out[:, 0] = o.x + co * mx - so * my
        out[:, 1] = o.y + so * mx + co * my
        out[:, 2] = (u[:, 2] * 2.0 - 1.0) * math.pi
        return out

    # ------------------------------------------------------------------ state
    @property
    def n_particles(self) -> int:
        return int(self.particles.shape[0])

    @property
    def estimate(self) -> LocalizationEstimate | None:
        """The last estimate (``None`` before the first update)."""
        return self._estimate

    @property
    def map_to_odom(self) -> Pose2D:
        return self._map_to_odom

    # ------------------------------------------------------------------ update
    def update(self, scan: LaserScan, odom: Pose2D, stamp: float) -> LocalizationEstimate:
        """Process one scan taken at odometry pose ``odom`` (``odom`` frame) at ``stamp``."""
        if self.n_particles == 0:
            raise LocalizationError(
                "localization has not started: call set_initial_pose() or global_localization()"
            )
        p = self.params
        if not self._force_update and self._last_odom is not None and self._estimate is not None:
            rel = odom.relative_to(self._last_odom)
            moved = math.hypot(rel.x, rel.y) >= p.update_min_d or abs(rel.theta) >= p.update_min_a
            if not moved:
                e = self._estimate
                est = LocalizationEstimate(
                    pose=self._map_to_odom @ odom, covariance=e.covariance,
                    map_to_odom=self._map_to_odom, status=e.status,
                    n_particles=self.n_particles, stamp=float(stamp), fit=e.fit,
                    updated=False,
                )
                self._estimate = est
                return est
        # motion
        if self._last_odom is not None:
            if self.mode == "global":
                self.hypotheses.move(self._last_odom.inverse() @ odom)
            else:
                sample_motion_model_odometry(
                    self.particles, self._last_odom, odom, p.alphas, self.rng,
                    out=self.particles,
                )
        self._last_odom = odom
        self._force_update = False
        self.n_updates += 1
        points = scan_endpoints(scan, self.lidar_pose)
        beams = make_beams(scan, self.lidar_pose, p.laser_max_beams, p.laser_free_probes)
        self._history.append(_Step(self.n_updates, odom, beams, select_beams(points, 60)))
        if self.mode == "global":
            est = self._global_update(points, beams, odom, float(stamp))
            self._estimate = est
            return est
        if len(beams) > 0 and points.shape[0] > 0:
            ll = self.field.log_likelihoods(self.particles, beams)
            nb = len(beams)
            logw = np.log(np.maximum(self.weights, 1e-300)) + ll
            m = float(logw.max())
            w = np.exp(logw - m)
            total = float(w.sum())
            # per-beam root of the scan's marginal likelihood Σ w_i p(z | x_i) (recovery
            # bookkeeping): dominated by the particles that explain the scan, so a cloud
            # diluted by injected particles does not read as a worse fit
            w_avg = math.exp((m + math.log(total)) / nb)
            self.weights = w / total
            self.w_slow = w_avg if self.w_slow == 0.0 else (
                self.w_slow + p.recovery_alpha_slow * (w_avg - self.w_slow))
            self.w_fast = w_avg if self.w_fast == 0.0 else (
                self.w_fast + p.recovery_alpha_fast * (w_avg - self.w_fast))
            inject = max(0.0, 1.0 - self.w_fast / self.w_slow) if self.w_slow > 0 else 0.0
            # estimate, spread and fit from the weighted cloud, before resampling (freshly
            # injected particles carry no evidence yet)
            pose = self._refined_estimate(points)
            cov = self._covariance(pose)
            fit = self.field.fit(pose, points)
            if fit >= p.recovery_max_fit:
                inject = 0.0
            if fit < p.fit_localized:
                inject = max(inject, p.recovery_min_fraction)
            ess = 1.0 / float(np.sum(np.square(self.weights)))
            if ess < p.resample_threshold * self.n_particles or inject > 0.0:
                self._resample(inject, points, beams)
        else:
            pose = self._refined_estimate(points)
            cov = self._covariance(pose)
            fit = float("nan")
        status = self._status(fit, cov)
        trigger = self._watch(pose, fit, status, odom)
        if trigger is not None:
            # suspected kidnapping: the place proposals compete with the pose we had
            self.n_relocalizations += 1
            self._enter_global(trigger[0], trigger[1])
            self._held_m2o = trigger[0] @ odom.inverse()
            self._force_update = False
            est = self._global_update(points, beams, odom, float(stamp))
            self._estimate = est
            return est
        self._map_to_odom = pose @ odom.inverse()
        self._last_m2o = self._map_to_odom
        if status == "localized":
            self._anchor = self._map_to_odom
        est = LocalizationEstimate(
            pose=pose, covariance=cov, map_to_odom=self._map_to_odom, status=status,
            n_particles=self.n_particles, stamp=float(stamp), fit=fit, updated=True,
        )
        self._estimate = est
        return est

    # ------------------------------------------------------------------ kidnap watch
    def _watch(self, pose: Pose2D, fit: float, status: str,
               odom: Pose2D) -> tuple[Pose2D, int] | None:
        """``(incumbent, first update to score on)`` when tracking should be re-checked."""
        p = self.params
        # the cloud jumped away from where it was last localized, or from where it was
        # at the last update whatever the status (recovery particles took over — while
        # uncertain too, e.g. with a person hiding the walls, when a look-alike place can
        # win): not trusted unchecked, and the scans before this one may come from before
        # a kidnapping
        for ref in (self._anchor if status == "localized" else None, self._last_m2o):
            if ref is None:
                continue
            predicted = ref @ odom
            if (predicted.distance_to(pose) > p.jump_xy
                    or abs(wrap_angle(predicted.theta - pose.theta)) > p.jump_yaw):
                return predicted, self.n_updates
        if math.isfinite(fit) and fit < p.fit_lost:
            if self._bad_streak == 0:
                self._bad_from = self.n_updates
            self._bad_streak += 1
        elif math.isfinite(fit):
            self._bad_streak = 0
        if p.relocalize_after > 0 and self._bad_streak >= p.relocalize_after:
            return pose, self._bad_from
        return None

    # ------------------------------------------------------------------ global mode
    def _global_update(self, points: np.ndarray, beams: Beams, odom: Pose2D,
                       stamp: float) -> LocalizationEstimate:
        """One update of the competing hypotheses; hands over to tracking once one dominates."""
        p = self.params
        hy = self.hypotheses
        step = self._history[-1]
        pts = step.points
        self._global_updates += 1
        if len(beams) == 0 or pts.shape[0] < 3:
            return self._global_estimate(points, odom, stamp)
        if len(hy):
            hy.poses = self._align(hy.poses, pts)
            ll = self.field.log_likelihoods(hy.poses, beams)
        else:
            ll = np.zeros(0)
        since = self.n_updates - self._last_search
        if not len(hy) or since >= p.global_search_every:
            self._search(points, beams, odom, ll)
        else:
            step.ref = float(ll.max())
            hy.accumulate(ll, p.hypothesis_temper, step.ref)
        hy.prune(p.prune_margin, p.merge_xy, p.merge_yaw, p.global_max_hypotheses)
        if self._dominant(points) is not None and self._last_search != self.n_updates:
            # confirm with a fresh search that no look-alike place was missed
            self._search(points, beams, odom, self.field.log_likelihoods(hy.poses, beams),
                         accumulate=False)
            hy.prune(p.prune_margin, p.merge_xy, p.merge_yaw, p.global_max_hypotheses)
        lead = self._dominant(points)
        if lead is not None:
            return self._handover(Pose2D(*hy.poses[lead]), points, odom, stamp)
        return self._global_estimate(points, odom, stamp)

    def _align(self, poses: np.ndarray, pts: np.ndarray) -> np.ndarray:
        """Scan-align poses, keeping those the alignment would move too far."""
        p = self.params
        if pts.shape[0] < 3 or poses.shape[0] == 0:
            return poses
        ref = self.field.refine_many(poses, pts, iterations=3)
        dxy = np.hypot(ref[:, 0] - poses[:, 0], ref[:, 1] - poses[:, 1])
        dth = np.abs(wrap_angle(ref[:, 2] - poses[:, 2]))
        ok = (dxy <= p.refine_max_correction) & (dth <= p.refine_max_correction)
        out = poses.copy()
        out[ok] = ref[ok]
        return out

    def _search(self, points: np.ndarray, beams: Beams, odom: Pose2D, ll: np.ndarray,
                *, accumulate: bool = True) -> None:
        """Score the existing hypotheses on this scan (``ll``, unless ``accumulate`` is
        false: already done) and add the place proposals that are new, scored on the
        window's earlier scans as well."""
        p = self.params
        hy = self.hypotheses
        self.n_searches += 1
        self._last_search = self.n_updates
        props = self.recognizer.propose(points, beams)
        new = props.poses
        ll_new = props.log_likelihoods
        if self._incumbent is not None:
            inc = self._align(self._incumbent[None, :], self._history[-1].points)
            new = np.concatenate([inc, new])
            ll_new = np.concatenate([self.field.log_likelihoods(inc, beams), ll_new])
        if len(hy) and new.shape[0]:
            both = np.concatenate([hy.poses, new])
            order = np.arange(both.shape[0])
            keep = distinct_poses(both, order, p.merge_xy, p.merge_yaw, both.shape[0])
            keep = keep[keep >= len(hy)] - len(hy)
            is_inc = np.zeros(new.shape[0], bool)
            if self._incumbent is not None:
                is_inc[0] = True
            new, ll_new, is_inc = new[keep], ll_new[keep], is_inc[keep]
        else:
            is_inc = np.zeros(new.shape[0], bool)
            if self._incumbent is not None and new.shape[0]:
                is_inc[0] = True
        best_now = max(float(ll.max()) if ll.size else -math.inf,
                       float(ll_new.max()) if ll_new.size else -math.inf)
        if new.shape[0]:
            # skip proposals already too far behind on this scan alone
            ok = p.hypothesis_temper * (ll_new - best_now) >= -p.prune_margin
            new, ll_new, is_inc = new[ok], ll_new[ok], is_inc[ok]
        step = self._history[-1]
        if accumulate or not math.isfinite(step.ref):
            step.ref = best_now
        if accumulate and len(hy):
            hy.accumulate(ll, p.hypothesis_temper, step.ref)
        if new.shape[0]:
            back, n_back = self._backscore(new, odom)
            score = back + p.hypothesis_temper * (ll_new - step.ref)
            score = np.where(is_inc, score + p.relocalize_bonus, score)
            hy.add(new, score, np.full(new.shape[0], n_back + 1))
        self._incumbent = None

    def _backscore(self, poses: np.ndarray, odom: Pose2D) -> tuple[np.ndarray, int]:
        """Tempered score of hypotheses (at the current scan) on the window's earlier scans,
        following each back along the odometry with scan alignment."""
        p = self.params
        total = np.zeros(poses.shape[0])
        cur = poses.copy()
        prev_odom = odom
        n = 0
        steps = list(self._history)[:-1]
        for st in reversed(steps):
            if st.serial < self._window_from:
                break
            cur = compose_arrays(cur, (prev_odom.inverse() @ st.odom).as_array())
            prev_odom = st.odom
            if len(st.beams) == 0:
                continue
            cur = self._align(cur, st.points)
            ll = self.field.log_likelihoods(cur, st.beams)
            if not math.isfinite(st.ref):
                st.ref = float(ll.max())
            total += p.hypothesis_temper * (ll - st.ref)
            n += 1
        return total, n

    def _dominant(self, points: np.ndarray) -> int | None:
        """Index of the hypothesis to hand over to tracking, if one dominates."""
        p = self.params
        hy = self.hypotheses
        if not len(hy):
            return None
        lead = hy.leader()
        if (hy.margin() < p.localize_margin or hy.ages[lead] < p.global_min_age
                or self._global_updates < p.global_min_age):
            return None
        fit = self.field.fit(Pose2D(*hy.poses[lead]), points)
        return lead if fit >= p.fit_localized else None

    def _handover(self, pose: Pose2D, points: np.ndarray, odom: Pose2D,
                  stamp: float) -> LocalizationEstimate:
        """Start tracking at the dominant hypothesis (``2 · min_particles`` particles: the
        pose is already aligned and checked against every rival)."""
        p = self.params
        n = min(2 * p.min_particles, p.max_particles)
        std = np.array([p.handover_xy_std, p.handover_xy_std, p.handover_yaw_std])
        parts = pose.as_array()[None, :] + self.rng.standard_normal((n, 3)) * std
        parts[:, 2] = wrap_angle(parts[:, 2])
        self.particles = parts
        self.weights = np.full(n, 1.0 / n)
        self.w_slow = self.w_fast = 0.0
        self.mode = "tracking"
        self.hypotheses.clear()
        self._bad_streak = 0
        cov = self._covariance(pose)
        fit = self.field.fit(pose, points)
        self._map_to_odom = pose @ odom.inverse()
        status = self._status(fit, cov)
        self._anchor = self._map_to_odom if status == "localized" else None
        self._last_m2o = self._map_to_odom
        return LocalizationEstimate(
            pose=pose, covariance=cov, map_to_odom=self._map_to_odom, status=status,
            n_particles=self.n_particles, stamp=stamp, fit=fit, updated=True,
        )

    def _global_estimate(self, points: np.ndarray, odom: Pose2D,
                         stamp: float) -> LocalizationEstimate:
        """The estimate while hypotheses compete, never ``"localized"``: the best one —
        but while re-localizing from tracking, the one that continues the pose the
        filter had, for as long as that hypothesis lives (within ``jump_xy`` /
        ``jump_yaw``), so that a look-alike place leading for a few scans does not move
        the robot's estimate before it dominates."""
        p = self.params
        hy = self.hypotheses
        if len(hy):
            w = hy.posterior()
            lead = hy.leader()
            if self._held_m2o is not None:
                want = (self._held_m2o @ odom).as_array()
                near = ((np.hypot(hy.poses[:, 0] - want[0], hy.poses[:, 1] - want[1])
                         <= p.jump_xy)
                        & (np.abs(wrap_angle(hy.poses[:, 2] - want[2])) <= p.jump_yaw))
                if near.any():
                    lead = int(np.flatnonzero(near)[np.argmax(hy.scores[near])])
                    self._held_m2o = Pose2D(*hy.poses[lead]) @ odom.inverse()
                else:
                    self._held_m2o = None  # that hypothesis was pruned: the best one now
            pose = Pose2D(*hy.poses[lead])
            d = hy.poses - hy.poses[lead][None, :]
            d[:, 2] = wrap_angle(d[:, 2])
            cov = (d * w[:, None]).T @ d + np.diag(
                [p.handover_xy_std**2, p.handover_xy_std**2, p.handover_yaw_std**2])
            # the cloud shows the hypotheses, in proportion to their posterior
            n = int(np.clip(50 * len(hy), p.min_particles, p.max_particles))
            idx = low_variance_resample(w, n, self.rng)
            std = np.array([p.handover_xy_std, p.handover_xy_std, p.handover_yaw_std])
            parts = hy.poses[idx] + self.rng.standard_normal((n, 3)) * std
            parts[:, 2] = wrap_angle(parts[:, 2])
            self.particles = parts
            self.weights = np.full(n, 1.0 / n)
            fit = self.field.fit(pose, points) if points.shape[0] else float("nan")
        else:
            pose = self._cluster_mean()
            cov = self._covariance(pose)
            fit = float("nan")
        status = "lost" if math.isfinite(fit) and fit < p.fit_lost else "uncertain"
        self._map_to_odom = pose @ odom.inverse()
        return LocalizationEstimate(
            pose=pose, covariance=cov, map_to_odom=self._map_to_odom, status=status,
            n_particles=self.n_particles, stamp=stamp, fit=fit, updated=True,
        )

    # ------------------------------------------------------------------ resampling
    def _kld_count(self) -> int:
        p = self.params
        cand = low_variance_resample(self.weights, p.max_particles, self.rng)
        cand = cand[self.rng.permutation(cand.size)]
        return _kld_stop(self.particles, cand, p.kld_bin_xy, p.kld_bin_yaw, p.kld_err,
                         p.kld_z, p.min_particles, p.max_particles)

    def _resample(self, inject: float, points: np.ndarray, beams: Beams) -> None:
        p = self.params
        n_kld = self._kld_count()
        n_inj = min(int(round(inject * p.max_particles)), p.max_particles)
        n = min(p.max_particles, n_kld + n_inj)
        n_keep = max(n - n_inj, min(p.min_particles, n))
        n_inj = n - n_keep
        idx = low_variance_resample(self.weights, n_keep, self.rng)
        parts = self.particles[idx]
        if n_inj > 0:
            parts = np.concatenate([parts, self._injection(n_inj, points, beams)])
        self.particles = np.ascontiguousarray(parts)
        self.weights = np.full(n, 1.0 / n)
        self.n_resamples += 1

    def _injection(self, n: int, points: np.ndarray, beams: Beams) -> np.ndarray:
        """``n`` random free-space poses, each the best of ``recovery_candidates`` on the
        scan, then aligned with it by a few Gauss–Newton steps."""
        p = self.params
        k = p.recovery_candidates
        cand = self._random_free_poses(n * k)
        if k == 1 or len(beams) == 0:
            return cand[:n]
        sub = _subset(beams, p.recovery_beams)
        ll = self.field.log_likelihoods(cand, sub).reshape(n, k)
        best = cand.reshape(n, k, 3)[np.arange(n), np.argmax(ll, axis=1)]
        if p.recovery_refine_iterations > 0 and points.shape[0] >= 3:
            pts = points[(np.arange(min(len(points), 60)) * len(points)) // min(len(points), 60)]
            best = self.field.refine_many(
                best, pts, iterations=p.recovery_refine_iterations, outlier=0.5, huber=0.05
            )
        return best

    # ------------------------------------------------------------------ estimate
    def _refined_estimate(self, points: np.ndarray) -> Pose2D:
        """Main-cluster mean, aligned with the scan when the alignment stays close."""
        p = self.params
        mean = self._cluster_mean()
        if p.refine_iterations > 0 and points.shape[0] >= 3:
            refined, used = self.field.refine(mean, points, iterations=p.refine_iterations)
            if used and (
                refined.distance_to(mean) <= p.refine_max_correction
                and abs(wrap_angle(refined.theta - mean.theta)) <= p.refine_max_correction
            ):
                return refined
        return mean

    def _cluster_mean(self) -> Pose2D:
        """Weighted mean of the main cluster (about the heaviest KLD bin)."""
        p = self.params
        return Pose2D(*cluster_mean(self.particles, self.weights, p.kld_bin_xy,
                                    p.kld_bin_yaw, p.cluster_radius, p.cluster_yaw))

    def _covariance(self, about: Pose2D) -> np.ndarray:
        d = self.particles - about.as_array()[None, :]
        d[:, 2] = wrap_angle(d[:, 2])
        return (d * self.weights[:, None]).T @ d

    def _status(self, fit: float, cov: np.ndarray) -> str:
        p = self.params
        spread_xy = math.sqrt(max(float(np.linalg.eigvalsh(cov[:2, :2]).max()), 0.0))
        spread_yaw = math.sqrt(max(float(cov[2, 2]), 0.0))
        fits = math.isfinite(fit) and fit >= p.fit_localized
        if (math.isfinite(fit) and fit < p.fit_lost) or (spread_xy > p.lost_xy_std and not fits):
            return "lost"
        if (
            fits
            and spread_xy <= p.localized_xy_std
            and spread_yaw <= p.localized_yaw_std
        ):
            return "localized"
        return "uncertain"
