"""Dynamic-window trajectory rollout controller (Fox, Burgard & Thrun 1997; Nav2 DWB).

Each control cycle samples body twists ``(v, w)`` reachable within one cycle under the
acceleration limits, rolls each out for ``sim_time`` seconds — as a constant-twist arc,
or, given the base's wheel limits (``wheel_separation``, ``wheel_accel``,
``max_wheel_speed``; :meth:`DWAParams.from_robot` sets them), as the path the base
really drives while its wheels ramp from their current speeds to the commanded ones and
then hold them (a sharp change of turn rate takes two cycles, and the robot runs on
straighter meanwhile, by up to 1.5 cm in 0.8 s: more than the clearance near a wall) —,
rejects arcs whose swept centre line meets a lethal or inscribed cell of the local
costmap (the costmap is inflated by the robot radius, so the centre line stands for the
round footprint), and scores the rest with critics in the spirit of DWB:

- *path*: distance of the arc's end from the global path (PathDist),
- *carrot*: distance of the arc's end from a look-ahead point on the path (GoalDist),
- *align*: heading of the arc's end against the path direction there (PathAlign),
- *obstacle*: the largest inflation cost along the arc (BaseObstacle),
- *speed*: a small reward for forward progress.

The rollout and scoring run in one compiled loop; a cycle with the default 13 × 27
samples takes well under a millisecond. The path critics only look at the first
``score_length`` metres of the path ahead, so that on a path that doubles back (the lanes
of a zig-zag, 0.3 m apart) an arc is not drawn towards the next lane.

Two options serve tight path following (coverage lanes, wall-following):

- ``footprint_margin``: arcs are also checked exactly against the round body — a point
  of an arc is refused when the disc of ``body_radius + footprint_margin`` around it
  overlaps the square of a lethal cell (:func:`footprint_clear`). The inflated costs
  measure from cell centres, so on their own they either let the body overlap a wall
  face by up to half a cell or keep it a cell away; the exact test does neither.
- ``tracking``: before sampling, a path tracker proposes one command — pure pursuit of a
  point ``lookahead`` ahead on the path, braking to stop on every vertex where the path
  turns by more than ``corner_angle`` and turning there on the spot, so that zig-zag
  lanes are driven as straight lines with square ends. When that command's arc is free
  (for the whole check length; a gentle arc back onto a path the robot has drifted off,
  for as far as it needs to stop) it is taken; otherwise the robot drives parallel to the
  path, or the sampled window decides.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import Pose2D
from cleanbot.core.jit import parallel_kernel
from cleanbot.core.types import Twist
from cleanbot.maps.distance import nearest_square
from cleanbot.robot.kinematics import limit_wheel_speeds_nb

__all__ = ["DWAParams", "DWAController", "ControlResult", "rollout_scores", "footprint_clear",
           "push_clear"]


ROBOT_FOOTPRINT_MARGIN = 0.01  # m beyond the body radius, for DWAParams.from_robot


@dataclass(frozen=True, kw_only=True)
class DWAParams:
    max_v: float = 0.3
    min_v: float = -0.06  # a little reverse lets the robot back out of tight spots
    max_w: float = 1.5
    acc_v: float = 1.0  # m/s²
    acc_w: float = 7.0  # rad/s²
    v_samples: int = 13
    w_samples: int = 27
    sim_time: float = 1.6
    sim_dt: float = 0.1
    control_dt: float = 0.1
    lookahead: float = 0.6  # m along the path for the carrot
    path_scale: float = 2.0
    carrot_scale: float = 1.6
    align_scale: float = 0.5
    obstacle_scale: float = 0.6
    speed_scale: float = 0.4
    rotate_to_heading: float = 1.0  # rad: turn in place first when the carrot is further off
    lethal_cost: int = 253  # >= this along the arc rejects it
    unknown_is_lethal: bool = False
    score_length: float = 1.0  # m of path ahead the path and align critics look at
    body_radius: float = 0.0  # m, for the exact footprint check
    footprint_margin: float | None = None  # m beyond body_radius; None: no exact check
    tracking: bool = False  # pure-pursuit tracker first (see the module docstring)
    corner_angle: float = 1.0  # rad: the tracker stops and turns at sharper path vertices
    stop_decel: float = 0.5  # m/s² the tracker brakes with for corners and the path end
    drift_curvature: float = 3.0  # 1/m: the sharpest pursuit arc checked only as far as
    # the robot needs to stop, not for the whole check length (steering back onto the path)
    corner_tolerance: float = 0.02  # m from a corner the tracker starts turning on the spot
    # m: a corner the tracker cannot drive right up to (a leg, a wall in the way) is
    # turned at from this near
    corner_reach: float = 0.08
    # the base's wheels (m between them, m/s² and m/s of rim speed): rollouts follow them
    # from the current twist to the commanded one; 0: the commanded twist is taken as
    # reached at once
    wheel_separation: float = 0.0
    wheel_accel: float = 0.0
    max_wheel_speed: float = 0.0

    def __post_init__(self) -> None:
        if self.max_v <= 0 or self.max_w <= 0 or self.acc_v <= 0 or self.acc_w <= 0:
            raise ConfigError("DWA speed and acceleration limits must be positive")
        if self.v_samples < 2 or self.w_samples < 3:
            raise ConfigError("DWA needs at least 2 linear and 3 angular samples")
        if not (0 < self.sim_dt <= self.sim_time):
            raise ConfigError("DWA sim_dt must be positive and not above sim_time")
        if not (self.score_length > 0 and self.lookahead > 0):
            raise ConfigError("DWA score_length and lookahead must be positive")
        if self.body_radius < 0 or (self.footprint_margin is not None
                                    and not math.isfinite(self.footprint_margin)):
            raise ConfigError("DWA body_radius must be >= 0 and footprint_margin finite")
        if min(self.wheel_separation, self.wheel_accel, self.max_wheel_speed) < 0:
            raise ConfigError("DWA wheel separation and limits must not be negative")
        if not (0 < self.corner_angle <= math.pi and self.stop_decel > 0
                and self.corner_tolerance >= 0 and self.drift_curvature >= 0):
            raise ConfigError("DWA corner_angle must be in (0, pi], stop_decel > 0, "
                              "corner_tolerance >= 0, drift_curvature >= 0")

    @property
    def clearance_radius(self) -> float:
        """Radius of the exact footprint check (0: off)."""
        if self.footprint_margin is None:
            return 0.0
        return max(0.0, self.body_radius + self.footprint_margin)

    @property
    def drive(self) -> tuple[float, float, float]:
        """``(wheel_separation, wheel_accel, max_wheel_speed)`` for the compiled rollouts
        (all 0 when the wheel ramp is not modelled)."""
        if min(self.wheel_separation, self.wheel_accel, self.max_wheel_speed) <= 0:
            return 0.0, 0.0, 0.0
        return self.wheel_separation, self.wheel_accel, self.max_wheel_speed

    @classmethod
    def from_robot(cls, robot, **overrides) -> DWAParams:
        """Limits from a :class:`~cleanbot.robot.model.RobotModel`, the rest defaults, and
        the exact body check on with ``ROBOT_FOOTPRINT_MARGIN``: the inscribed-cost test
        alone measures from cell centres and lets the body touch a wall face or a pet's
        rim by up to half a cell."""
        kw = dict(
            body_radius=robot.body_radius,
            footprint_margin=ROBOT_FOOTPRINT_MARGIN,
            max_v=robot.max_linear_speed,
            max_w=robot.max_angular_speed,
            acc_v=robot.max_linear_accel,
            acc_w=robot.max_angular_accel,
            wheel_separation=robot.wheel_separation,
            wheel_accel=robot.wheel_accel_limit,
            max_wheel_speed=robot.max_wheel_speed,
        )
        kw.update(overrides)
        return cls(**kw)


@dataclass(frozen=True)
class ControlResult:
    twist: Twist
    feasible: bool  # False when every sampled arc collides
    best_arc: np.ndarray  # (K, 2) points of the chosen arc (map frame)
    n_valid: int


@njit(cache=True)
def _cost_at(costs, res, ox, oy, x, y):
    c = int(math.floor((x - ox) / res))
    r = int(math.floor((y - oy) / res))
    if r < 0 or c < 0 or r >= costs.shape[0] or c >= costs.shape[1]:
        return 255
    return costs[r, c]


@njit(cache=True)
def _disc_hits_lethal(costs, res, ox, oy, x, y, radius):
    """Whether the disc of ``radius`` m at (x, y) overlaps the square of a lethal cell
    (cost 254; 255, unknown, does not count)."""
    if radius <= 0.0:
        return False
    fc = (x - ox) / res
    fr = (y - oy) / res
    k = int(math.ceil(radius / res)) + 1
    c0 = int(math.floor(fc))
    r0 = int(math.floor(fr))
    h, w = costs.shape
    rad = radius / res
    rad2 = rad * rad
    for r in range(max(0, r0 - k), min(h, r0 + k + 1)):
        dy = max(r - fr, 0.0, fr - (r + 1))
        if dy >= rad:
            continue
        for c in range(max(0, c0 - k), min(w, c0 + k + 1)):
            if costs[r, c] != 254:
                continue
            dx = max(c - fc, 0.0, fc - (c + 1))
            if dx * dx + dy * dy < rad2:
                return True
    return False


@njit(cache=True)
def _nearest_lethal(costs, res, ox, oy, x, y, max_d):
    """:func:`~cleanbot.maps.distance.nearest_square` of the lethal cells (254)."""
    return nearest_square(costs, np.int64(254), res, ox, oy, x, y, max_d)  # not a literal


@njit(cache=True)
def _lethal_distance(costs, res, ox, oy, x, y, max_d):
    """Distance (m) from (x, y) to the nearest lethal cell's square, ``max_d`` if none is
    nearer."""
    best2, _, _, _ = _nearest_lethal(costs, res, ox, oy, x, y, max_d)
    return math.sqrt(best2) * res


@njit(cache=True)
def _clear_points(costs, res, ox, oy, xs, ys, radius, out):
    for i in range(xs.shape[0]):
        out[i] = not _disc_hits_lethal(costs, res, ox, oy, xs[i], ys[i], radius)


def footprint_clear(costs: np.ndarray, resolution: float, origin_xy, xs, ys,
                    radius: float) -> np.ndarray:
    """For each point ``(xs[i], ys[i])``, whether a disc of ``radius`` m centred there stays
    off the squares of the lethal cells (cost 254) of ``costs`` (a costmap's data, origin
    at ``origin_xy``).

    >>> c = np.zeros((5, 5), np.uint8); c[2, 2] = 254  # the square 0.1 .. 0.15 m
    >>> footprint_clear(c, 0.05, (0.0, 0.0), [0.125, 0.125, 0.125], [0.35, 0.25, 0.2],
    ...                 0.1).tolist()
    [True, True, False]
    """
    xs = np.ascontiguousarray(np.atleast_1d(xs), float)
    ys = np.ascontiguousarray(np.atleast_1d(ys), float)
    out = np.ones(xs.shape, np.bool_)
    _clear_points(np.ascontiguousarray(costs), float(resolution), float(origin_xy[0]),
                  float(origin_xy[1]), xs, ys, float(radius), out)
    return out


@njit(cache=True, inline="always")
def _arc_step(x, y, th, v, w, dt):
    """Exact pose after ``dt`` of the constant twist (v, w) (straight when w ≈ 0)."""
    dth = w * dt
    if abs(dth) < 1e-9:
        return x + v * dt * math.cos(th), y + v * dt * math.sin(th), th + dth
    rr = v / w
    return (x + rr * (math.sin(th + dth) - math.sin(th)),
            y - rr * (math.cos(th + dth) - math.cos(th)), th + dth)


@njit(cache=True, inline="always")
def _wheel_step(x, y, th, vl, vr, tl, tr, dt, sep, acc, vmax):
    """``dt`` of a base whose wheels go from ``(vl, vr)`` towards ``(tl, tr)`` within its
    limits (as :func:`~cleanbot.robot.kinematics.limit_wheel_speeds`): the pose after it,
    on the mean wheel speeds of the step, and the wheel speeds at its end."""
    nl, nr = limit_wheel_speeds_nb(tl, tr, vl, vr, dt, vmax, acc)
    ml = 0.5 * (vl + nl)
    mr = 0.5 * (vr + nr)
    x, y, th = _arc_step(x, y, th, 0.5 * (ml + mr), (mr - ml) / sep, dt)
    return x, y, th, nl, nr


@njit(cache=True)
def _arc_free(costs, res, ox, oy, x, y, th, v, w, length, sim_dt, lethal, unknown_lethal,
              radius, sure_clear, v0=0.0, w0=0.0, sep=0.0, acc=0.0, vmax=0.0):
    """Whether the arc of the twist (v, w) from (x, y, th) is free for ``length`` m (or,
    when it turns on the spot, for its first step). With the base's wheel limits
    (``sep``, ``acc``, ``vmax`` > 0) the arc starts at the current twist ``(v0, w0)`` and
    ramps to (v, w) as the wheels can; a turn on the spot is then checked until the
    robot has stopped rolling."""
    ramp = sep > 0.0 and acc > 0.0 and vmax > 0.0
    vl = v0 - 0.5 * w0 * sep
    vr = v0 + 0.5 * w0 * sep
    tl = v - 0.5 * w * sep
    tr = v + 0.5 * w * sep
    if ramp and max(abs(tl), abs(tr)) > vmax:  # the base scales both alike
        k = vmax / max(abs(tl), abs(tr))
        tl *= k
        tr *= k
    if abs(v) < 1e-9 and not (ramp and abs(v0) > 1e-6):
        return not _disc_hits_lethal(costs, res, ox, oy, x, y, radius)
    steps = 0
    if abs(v) >= 1e-9:
        steps = int(math.ceil(length / (abs(0.5 * (tl + tr) if ramp else v) * sim_dt) - 1e-9))
    if ramp:  # and then the time the wheels take to get there
        steps += 1 + int(math.ceil(max(abs(tl - vl), abs(tr - vr)) / (acc * sim_dt)))
    steps = max(1, steps)
    moved = 0.0
    for _s in range(steps):
        if ramp:
            x, y, th, nl, nr = _wheel_step(x, y, th, vl, vr, tl, tr, sim_dt, sep, acc, vmax)
            moved += abs(0.25 * (vl + vr + nl + nr)) * sim_dt
            vl = nl
            vr = nr
        else:
            x, y, th = _arc_step(x, y, th, v, w, sim_dt)
        c = _cost_at(costs, res, ox, oy, x, y)
        if c == 255:
            if unknown_lethal:
                return False
        elif c >= lethal:
            return False
        if c >= sure_clear and _disc_hits_lethal(costs, res, ox, oy, x, y, radius):
            return False
        if ramp and abs(vl - tl) < 1e-9 and abs(vr - tr) < 1e-9 and (
                abs(v) < 1e-9 or moved >= length - 1e-9):
            break
    return True


@parallel_kernel
def rollout_scores(
    costs,
    res,
    ox,
    oy,
    x0,
    y0,
    th0,
    vs,
    ws,
    path,
    carrot_x,
    carrot_y,
    sim_time,
    sim_dt,
    lethal,
    unknown_lethal,
    w_path,
    w_carrot,
    w_align,
    w_obst,
    w_speed,
    max_v,
    radius=0.0,
    sure_clear=0,
    v0=0.0,
    w0=0.0,
    sep=0.0,
    acc=0.0,
    vmax=0.0,
):
    """Score each (v, w) pair; ``inf`` marks a colliding arc (a cost of ``lethal`` or more
    on the centre line, or — ``radius > 0`` — the body disc over a lethal cell; the disc
    is not looked at where the centre's cost is below ``sure_clear``). With the base's
    wheel limits (``sep``, ``acc``, ``vmax`` > 0) each arc starts at the current twist
    ``(v0, w0)`` and ramps to its own as the wheels can (see :func:`_arc_free`). Returns
    (scores, end poses)."""
    ramp = sep > 0.0 and acc > 0.0 and vmax > 0.0
    n = vs.shape[0]
    scores = np.empty(n)
    ends = np.empty((n, 3))
    steps = int(math.ceil(sim_time / sim_dt - 1e-9))
    npath = path.shape[0]
    for k in prange(n):
        v = vs[k]
        w = ws[k]
        x = x0
        y = y0
        th = th0
        vl = v0 - 0.5 * w0 * sep
        vr = v0 + 0.5 * w0 * sep
        tl = v - 0.5 * w * sep
        tr = v + 0.5 * w * sep
        worst = 0
        ok = True
        for _s in range(steps):
            if ramp:
                x, y, th, vl, vr = _wheel_step(x, y, th, vl, vr, tl, tr, sim_dt, sep, acc,
                                               vmax)
            else:
                x, y, th = _arc_step(x, y, th, v, w, sim_dt)
            c = _cost_at(costs, res, ox, oy, x, y)
            if c == 255:
                if unknown_lethal:
                    ok = False
                    break
                c = 0
                check = True
            else:
                check = c >= sure_clear
            if c >= lethal:
                ok = False
                break
            if check and radius > 0.0 and _disc_hits_lethal(costs, res, ox, oy, x, y, radius):
                ok = False
                break
            if c > worst:
                worst = c
        ends[k, 0] = x
        ends[k, 1] = y
        ends[k, 2] = th
        if not ok:
            scores[k] = np.inf
            continue
        # distance of the end point to the path polyline, and the path heading there
        best_d = 1e18
        best_h = th
        for i in range(max(npath - 1, 1)):
            ax = path[i, 0]
            ay = path[i, 1]
            if npath == 1:
                bx = ax
                by = ay
            else:
                bx = path[i + 1, 0]
                by = path[i + 1, 1]
            dx = bx - ax
            dy = by - ay
            L2 = dx * dx + dy * dy
            t = 0.0
            if L2 > 1e-12:
                t = ((x - ax) * dx + (y - ay) * dy) / L2
                t = min(1.0, max(0.0, t))
            px = ax + t * dx
            py = ay + t * dy
            d = math.hypot(x - px, y - py)
            if d < best_d:
                best_d = d
                if L2 > 1e-12:
                    best_h = math.atan2(dy, dx)
        dc = math.hypot(x - carrot_x, y - carrot_y)
        ang = th - best_h
        ang = (ang + math.pi) % (2.0 * math.pi) - math.pi
        scores[k] = (
            w_path * best_d
            + w_carrot * dc
            + w_align * abs(ang)
            + w_obst * (worst / 252.0)
            - w_speed * (v / max_v)
        )
    return scores, ends


def _carrot(path: np.ndarray, x: float, y: float, lookahead: float,
            search: int | None = None) -> tuple[float, float, int]:
    """The point ``lookahead`` metres along ``path`` beyond its closest vertex to (x, y),
    the closest vertex being looked for among the first ``search`` vertices only (a path
    that doubles back, like coverage lanes, must not make the robot jump to a later part)."""
    return _carrot_along(path, x, y, lookahead, -1 if search is None else int(search))


@njit(cache=True)
def _carrot_along(path, x, y, lookahead, search):
    n = path.shape[0]
    m = n if search < 0 else min(search, n)
    best = np.inf
    i = 0
    for k in range(m):
        d = math.hypot(path[k, 0] - x, path[k, 1] - y)
        if d < best:
            best = d
            i = k
    acc = 0.0
    for k in range(i, n - 1):
        dx = path[k + 1, 0] - path[k, 0]
        dy = path[k + 1, 1] - path[k, 1]
        s = math.hypot(dx, dy)
        if acc + s >= lookahead:  # on this segment: interpolate
            t = (lookahead - acc) / max(s, 1e-12)
            return path[k, 0] + t * dx, path[k, 1] + t * dy, i
        acc += s
    return path[n - 1, 0], path[n - 1, 1], i


class DWAController:
    """Follows a global path with (v, w) commands that respect the dynamic window.

    ``compute(pose, current, path, costs, resolution, origin_xy, search=None)`` returns a
    :class:`ControlResult`; the path is an (N, 2) array in the costmap's frame.
    """

    def __init__(self, params: DWAParams | None = None) -> None:
        self.params = params or DWAParams()
        self._head = 0.0  # direction of the path where the tracker last projected
        self._corner: tuple[float, float] | None = None  # (distance, heading after it)
        # the last window: (current v, w), the parameters, the (v, w) samples
        self._window: tuple[tuple[float, float], DWAParams, tuple[np.ndarray, np.ndarray]] \
            | None = None

    def window(self, current: Twist) -> tuple[np.ndarray, np.ndarray]:
        """The sampled ``(v, w)`` pairs reachable from ``current`` in one control period
        (the last window is kept: a robot at cruise speed asks for the same one again).
        The arrays are shared: do not write to them."""
        key = (float(current.v), float(current.w))
        last = self._window
        if last is None or last[0] != key or last[1] is not self.params:
            last = self._window = (key, self.params, self._sample_window(current))
        return last[2]

    def _sample_window(self, current: Twist) -> tuple[np.ndarray, np.ndarray]:
        p = self.params
        dv = p.acc_v * p.control_dt
        dw = p.acc_w * p.control_dt
        v_lo, v_hi = max(p.min_v, current.v - dv), min(p.max_v, current.v + dv)
        w_lo, w_hi = max(-p.max_w, current.w - dw), min(p.max_w, current.w + dw)
        v = np.linspace(v_lo, v_hi, p.v_samples)
        w = np.linspace(w_lo, w_hi, p.w_samples)
        # always offer "stop" and "straight" when inside the window
        extra_v = [0.0] if v_lo <= 0.0 <= v_hi else []
        extra_w = [0.0] if w_lo <= 0.0 <= w_hi else []
        v = np.unique(np.concatenate([v, extra_v]))
        w = np.unique(np.concatenate([w, extra_w]))
        vv, ww = np.meshgrid(v, w, indexing="ij")
        return vv.ravel(), ww.ravel()

    def compute(
        self,
        pose: Pose2D,
        current: Twist,
        path: np.ndarray,
        costs: np.ndarray,
        resolution: float,
        origin_xy: tuple[float, float],
        *,
        search: int | None = None,
        sure_clear: int = 0,
    ) -> ControlResult:
        """Best twist for following ``path`` (which should begin near the robot; its
        closest vertex is looked for among the first ``search`` vertices, all if None).

        ``sure_clear``: a cost below which a point is known to lie beyond the exact check's
        radius from every lethal cell (see :meth:`InflationLayer.sure_clear_below`), so
        that the body disc is only tested near obstacles; 0 tests it everywhere."""
        p = self.params
        path = np.ascontiguousarray(np.asarray(path, float).reshape(-1, 2))
        cx, cy, i0 = _carrot(path, pose.x, pose.y, p.lookahead, search)
        local = np.ascontiguousarray(path[i0 : i0 + _points_within(path[i0:], p.score_length)])
        radius = p.clearance_radius
        ox, oy = float(origin_xy[0]), float(origin_xy[1])
        res = float(resolution)
        if p.tracking:
            # the tracker's arc must keep the full clearance (turning on the spot is free
            # once the robot has stopped rolling)
            tw = self._track(pose, current, path, search)
            if tw is not None:
                v, w, length = tw
                if abs(v) < 1e-9:
                    # a turn on the spot: while the robot still rolls, that turn must not
                    # curve its braking path into something
                    w = self._braking_turn(pose, current, w, costs, res, ox, oy, radius,
                                           sure_clear)
                    arc = _arc_points(pose, v, w, p.sim_time, p.sim_dt)
                    return ControlResult(Twist(v, w), True, arc, 1)
                if self._free(pose, current, v, w, length, costs, res, ox, oy, radius,
                              sure_clear):
                    arc = _arc_points(pose, v, w, p.sim_time, p.sim_dt)
                    return ControlResult(Twist(v, w), True, arc, 1)
                # held for the whole check length, an arc back onto the path overshoots it
                # into the wall the path runs along; the pursuit bends it back long before.
                # So that the robot can steer back onto a path it has drifted off (by up to
                # a few centimetres), a gentle arc (curvature at most ``drift_curvature``)
                # free for as far as the robot needs to stop will do — but not where a
                # corner or the end lies within the check length (the path itself may end
                # nearer to a wall than the clearance, as a lane's end)
                brake = max(0.05, self._stop_distance(v))
                open_ahead = length >= max(v, 0.05) * p.sim_time - 1e-9
                if (open_ahead and brake < length and abs(w) <= p.drift_curvature * v
                        and self._free(pose, current, v, w, brake, costs, res, ox, oy,
                                       radius, sure_clear)):
                    arc = _arc_points(pose, v, w, p.sim_time, p.sim_dt)
                    return ControlResult(Twist(v, w), True, arc, 1)
                # the pursuit arc is refused (the robot is beside the path, next to a wall
                # or a leg): drive parallel to the path instead — turn to its direction
                # on the spot, then straight on to the corner or the end
                head = self._head
                if self._corner is not None and self._corner[0] < p.corner_reach and not \
                        self._free(pose, current, v, 0.0, length, costs, res, ox, oy, radius,
                                   sure_clear):
                    head = self._corner[1]  # a few cm short of a corner: turn here
                herr = (head - pose.theta + math.pi) % (2.0 * math.pi) - math.pi
                if abs(herr) > 0.03:
                    w = self._clip_w(current, math.copysign(
                        min(p.max_w, max(0.2, 2.0 * abs(herr))), herr))
                    if abs(current.v) <= p.acc_v * p.control_dt + 1e-9:
                        w = self._braking_turn(pose, current, w, costs, res, ox, oy, radius,
                                               sure_clear)
                        return ControlResult(Twist(0.0, w), True,
                                             np.array([[pose.x, pose.y]]), 1)
                elif self._free(pose, current, v, 0.0, length, costs, res, ox, oy, radius,
                                sure_clear):
                    arc = _arc_points(pose, v, 0.0, p.sim_time, p.sim_dt)
                    return ControlResult(Twist(v, 0.0), True, arc, 1)
        too_near = None
        full = radius  # the clearance kept from everything not already nearer than it
        if radius > 0:
            # already nearer than that (pushed, or a new mark next to the body): arcs may
            # not come nearer still (a millimetre of slack for driving along the wall, but
            # never to within half the margin: a millimetre a cycle would add up to
            # touching), but may move away. Where the body is within half the margin
            # (seems to touch, the pose estimate jumped), an arc that rolls must end
            # farther off than the robot is now: getting out comes first, for the
            # estimate is then wrong by more than that. That slack is for the
            # obstacles already that near only (a pet's marks next to the body must not let
            # it graze the sofa on the other side): the others are checked with the full
            # clearance on a copy of the costmap without the near ones
            d0 = _lethal_distance(np.ascontiguousarray(costs), res, ox, oy, pose.x, pose.y,
                                  radius)
            if d0 < radius:
                floor = p.body_radius + max(1e-3, 0.5 * (radius - p.body_radius))
                if d0 < floor + 1e-3:
                    too_near = d0
                radius = max(d0 - 1e-3, min(d0, floor), 0.0)
        vs, ws = self.window(current)
        heading_err = math.atan2(cy - pose.y, cx - pose.x) - pose.theta
        heading_err = (heading_err + math.pi) % (2.0 * math.pi) - math.pi
        if abs(heading_err) > p.rotate_to_heading and math.hypot(cx - pose.x, cy - pose.y) > 0.05:
            # a round robot turning on the spot sweeps nothing new: no collision check
            # needed, but for the braking path while it still rolls (with the wheel
            # ramp modelled; if that is not free, the sampled arcs decide)
            w_lo, w_hi = ws.min(), ws.max()
            w = float(np.clip(math.copysign(p.max_w, heading_err) * min(1.0, abs(heading_err)),
                              w_lo, w_hi))
            v = float(np.clip(0.0, vs.min(), vs.max()))
            if (abs(current.v) <= 1e-3 or radius <= 0.0 or p.drive[0] == 0.0
                    or self._free(pose, current, 0.0, w, 0.0, costs, res, ox, oy, radius,
                                  sure_clear)):
                return ControlResult(Twist(v, w), True, np.array([[pose.x, pose.y]]),
                                     len(vs))
        scores, ends = rollout_scores(
            costs, res, ox, oy, pose.x, pose.y, pose.theta, vs, ws, local, cx, cy,
            p.sim_time, p.sim_dt, p.lethal_cost, p.unknown_is_lethal,
            p.path_scale, p.carrot_scale, p.align_scale, p.obstacle_scale, p.speed_scale,
            p.max_v, radius, int(sure_clear), float(current.v), float(current.w), *p.drive,
        )
        valid = np.isfinite(scores)
        if radius < full and valid.any():
            others = _without_obstacles_near(costs, res, ox, oy, pose.x, pose.y, full,
                                             full + p.max_v * p.sim_time)
            far, _ = rollout_scores(
                others, res, ox, oy, pose.x, pose.y, pose.theta, vs, ws, local, cx, cy,
                p.sim_time, p.sim_dt, 254, p.unknown_is_lethal,
                p.path_scale, p.carrot_scale, p.align_scale, p.obstacle_scale,
                p.speed_scale, p.max_v, full, int(sure_clear), float(current.v),
                float(current.w), *p.drive,
            )
            valid &= np.isfinite(far)
        if too_near is not None:
            valid &= self._moving_away(vs, ends, valid, too_near, costs, res, ox, oy)
        n_valid = int(valid.sum())
        if n_valid == 0:
            return ControlResult(Twist(0.0, 0.0), False, np.empty((0, 2)), 0)
        k = int(np.argmin(np.where(valid, scores, np.inf)))
        arc = _arc_points(pose, vs[k], ws[k], p.sim_time, p.sim_dt)
        return ControlResult(Twist(float(vs[k]), float(ws[k])), True, arc, n_valid)

    def _moving_away(self, vs, ends, valid, d0, costs, res, ox, oy) -> np.ndarray:
        """Which arcs may be driven while the robot is ``d0`` m from the nearest lethal
        cell, about touching it: turning on the spot, or rolling to an end pose farther
        from it than ``d0``."""
        keep = valid & (np.abs(vs) <= 1e-3)
        costs = np.ascontiguousarray(costs)
        reach = self.params.body_radius + 0.5
        for k in np.flatnonzero(valid & ~keep):
            d = _lethal_distance(costs, res, ox, oy, float(ends[k, 0]), float(ends[k, 1]),
                                 reach)
            keep[k] = d > d0 + 1e-3
        return keep

    def _free(self, pose, current, v, w, length, costs, res, ox, oy, radius, sure_clear):
        """:func:`_arc_free` for the twist (v, w) from ``pose``, ramping from ``current``
        when the wheel limits are known."""
        p = self.params
        return _arc_free(costs, res, ox, oy, pose.x, pose.y, pose.theta, v, w, length,
                         p.sim_dt, p.lethal_cost, p.unknown_is_lethal, radius, sure_clear,
                         float(current.v), float(current.w), *p.drive)

    def _stop_distance(self, v: float) -> float:
        """How far (m) the robot rolls from speed ``v``: one control period, then braking
        at the acceleration limit."""
        p = self.params
        return v * v / (2.0 * p.acc_v) + v * p.control_dt

    def _braking_turn(self, pose, current, w, costs, res, ox, oy, radius, sure_clear):
        """``w`` if braking from ``current.v`` while turning at it stays free, else the
        first of the current turn rate and no turn that does (``w`` if none)."""
        p = self.params
        v = current.v
        if v <= 1e-3 or radius <= 0.0:
            return w
        brake = self._stop_distance(v)
        for cand in (w, self._clip_w(current, current.w), self._clip_w(current, 0.0)):
            if p.drive[0] > 0.0:  # the braking path as the wheels drive it
                free = self._free(pose, current, 0.0, cand, 0.0, costs, res, ox, oy, radius,
                                  sure_clear)
            else:  # about that of rolling on at half the speed
                free = _arc_free(costs, res, ox, oy, pose.x, pose.y, pose.theta, 0.5 * v,
                                 0.5 * cand, brake, p.sim_dt, p.lethal_cost,
                                 p.unknown_is_lethal, radius, sure_clear)
            if free:
                return cand
        return w

    def _track(self, pose: Pose2D, current: Twist, path: np.ndarray,
               search: int | None) -> tuple[float, float, float] | None:
        """The path tracker's command ``(v, w, free length to check)``, or ``None`` (no
        usable path)."""
        p = self.params
        if len(path) < 2:
            return None
        m = len(path) - 1 if search is None else max(1, min(len(path) - 1, int(search)))
        ok, head0, at_corner, d_stop, corner_head, carrot_x, carrot_y = _track_geometry(
            path, m, pose.x, pose.y, p.corner_angle, p.corner_tolerance, p.lookahead)
        if not ok:
            return None
        self._head = head0
        herr = (head0 - pose.theta + math.pi) % (2.0 * math.pi) - math.pi
        if abs(herr) > (0.1 if at_corner else p.rotate_to_heading):
            w = math.copysign(min(p.max_w, max(0.3, 2.0 * abs(herr))), herr)
            return 0.0, self._clip_w(current, w), 0.0
        # what to do when the corner cannot be driven right up to: turn there already
        self._corner = (d_stop, corner_head) if math.isfinite(corner_head) else None
        dx, dy = carrot_x - pose.x, carrot_y - pose.y
        ld = math.hypot(dx, dy)
        alpha = (math.atan2(dy, dx) - pose.theta + math.pi) % (2.0 * math.pi) - math.pi
        if abs(alpha) > p.rotate_to_heading:
            w = math.copysign(min(p.max_w, max(0.3, 2.0 * abs(alpha))), alpha)
            return 0.0, self._clip_w(current, w), 0.0
        kappa = 2.0 * math.sin(alpha) / max(ld, 1e-6)
        # brake to stop 5 mm short of the corner or the end — and, in the last centimetre,
        # no faster than covers what is left in one control period (the braking curve
        # alone would overshoot there by a few millimetres)
        left = max(d_stop - 0.005, 0.0)
        v = min(p.max_v, math.sqrt(2.0 * p.stop_decel * left), left / p.control_dt)
        v *= max(0.0, math.cos(alpha))
        if abs(kappa) > 1e-9:
            v = min(v, p.max_w / abs(kappa), math.sqrt(0.5 / abs(kappa)))
        dv = p.acc_v * p.control_dt
        v = float(np.clip(v, current.v - dv, current.v + dv))
        v = max(0.0, v)
        w = self._clip_w(current, v * kappa)
        length = min(max(v, 0.05) * p.sim_time, d_stop + 0.005)
        return v, w, length

    def _clip_w(self, current: Twist, w: float) -> float:
        p = self.params
        dw = p.acc_w * p.control_dt
        return float(np.clip(w, max(-p.max_w, current.w - dw), min(p.max_w, current.w + dw)))


@njit(cache=True)
def _track_geometry(path, m, x, y, corner_angle, corner_tolerance, lookahead):
    """Where the tracker stands on ``path`` and what lies ahead.

    The robot's place is the projection onto the earliest of the first ``m`` segments
    that is about as near as the nearest (where a path doubles back, like zig-zag lanes,
    the robot keeps its place), moved on to the nearest point of that stretch. Returns
    ``(ok, heading of the path there, at a corner, distance to stop at — the next sharp
    corner or the end —, heading after that corner (nan: none), carrot x, carrot y)``;
    ``ok`` is false when nothing of length lies ahead. Corners within ``corner_tolerance``
    ahead are passed (the robot is at them); the carrot lies ``lookahead`` along the path,
    straight on past the next corner.
    """
    nan = math.nan
    tq = np.empty(m)
    l2s = np.empty(m)
    qx = np.empty(m)
    qy = np.empty(m)
    dq = np.empty(m)
    for i in range(m):
        ax = path[i, 0]
        ay = path[i, 1]
        ex = path[i + 1, 0] - ax
        ey = path[i + 1, 1] - ay
        l2 = ex * ex + ey * ey
        t = ((x - ax) * ex + (y - ay) * ey) / l2 if l2 > 1e-12 else 0.0
        t = min(max(t, 0.0), 1.0)
        tq[i] = t
        l2s[i] = l2
        qx[i] = ax + t * ex
        qy[i] = ay + t * ey
        dq[i] = math.hypot(qx[i] - x, qy[i] - y)
    dmin = dq.min()
    j = 0
    while dq[j] > dmin + 0.1:
        j += 1
    while j + 1 < m and dq[j + 1] <= dq[j]:
        j += 1
    # the polyline ahead: the projection, then the vertices after it, each step of no
    # length dropped (a step keeps its own two ends)
    n = path.shape[0] - j
    px = np.empty(n)
    py = np.empty(n)
    sx = np.empty(n)
    sy = np.empty(n)
    sl = np.empty(n)
    px[0] = qx[j]
    py[0] = qy[j]
    k = 0
    lastx, lasty = qx[j], qy[j]
    for i in range(j + 1, path.shape[0]):
        dx = path[i, 0] - lastx
        dy = path[i, 1] - lasty
        d = math.hypot(dx, dy)
        lastx, lasty = path[i, 0], path[i, 1]
        if d > 1e-9:
            sx[k] = dx
            sy[k] = dy
            sl[k] = d
            k += 1
            px[k] = path[i, 0]
            py[k] = path[i, 1]
    if k == 0:
        return False, 0.0, False, 0.0, nan, 0.0, 0.0
    head = np.empty(k)
    for i in range(k):
        head[i] = math.atan2(sy[i], sx[i])
    two_pi = 2.0 * math.pi
    # at a corner already: drop the stretch up to it
    at_corner = False
    s0 = 0  # first step still ahead
    while True:
        acc = 0.0
        sharp = -1
        for i in range(s0, k - 1):
            acc += sl[i]
            turn = abs((head[i + 1] - head[i] + math.pi) % two_pi - math.pi)
            if turn > corner_angle:
                sharp = i
                break
        if sharp >= 0 and acc < corner_tolerance:
            at_corner = True
            s0 = sharp + 1
            continue
        break
    if not at_corner and j > 0 and tq[j] * math.sqrt(l2s[j]) < corner_tolerance \
            and l2s[j - 1] > 1e-12:
        # just past a corner (the projection sits on the vertex after it)
        hp = math.atan2(path[j, 1] - path[j - 1, 1], path[j, 0] - path[j - 1, 0])
        at_corner = abs((head[s0] - hp + math.pi) % two_pi - math.pi) > corner_angle
    # distance to stop at: the next sharp corner, or the path's end
    stop_at = sharp + 1 if sharp >= 0 else k  # steps up to the stop
    d_stop = 0.0
    for i in range(s0, stop_at):
        d_stop += sl[i]
    corner_head = head[sharp + 1] if sharp >= 0 else nan
    # carrot: lookahead along the path, straight on past the corner
    if lookahead >= d_stop:
        i = stop_at - 1
        ux = sx[i] / sl[i]
        uy = sy[i] / sl[i]
        cx = px[stop_at] + (lookahead - d_stop) * ux
        cy = py[stop_at] + (lookahead - d_stop) * uy
    else:
        acc = 0.0
        i = s0
        while acc + sl[i] < lookahead:
            acc += sl[i]
            i += 1
        cx = px[i] + (lookahead - acc) * sx[i] / sl[i]
        cy = py[i] + (lookahead - acc) * sy[i] / sl[i]
    return True, head[s0], at_corner, d_stop, corner_head, cx, cy


def _without_obstacles_near(costs: np.ndarray, res: float, ox: float, oy: float, x: float,
                            y: float, radius: float, reach: float) -> np.ndarray:
    """A copy of ``costs`` without the obstacles that come within ``radius`` of (x, y):
    the 8-connected groups of lethal cells, within ``reach`` of it, one of whose squares
    lies that near (their cost set to 0: free)."""
    from scipy import ndimage

    out = np.array(costs, copy=True)
    h, w = out.shape
    fc, fr = (x - ox) / res, (y - oy) / res
    k = int(math.ceil(reach / res)) + 1
    r0, r1 = max(0, int(math.floor(fr)) - k), min(h, int(math.floor(fr)) + k + 1)
    c0, c1 = max(0, int(math.floor(fc)) - k), min(w, int(math.floor(fc)) + k + 1)
    if r0 >= r1 or c0 >= c1:
        return out
    win = out[r0:r1, c0:c1]
    labels, n = ndimage.label(win == 254, structure=np.ones((3, 3), bool))
    if n == 0:
        return out
    rs, cs = np.arange(r0, r1, dtype=float), np.arange(c0, c1, dtype=float)
    dy = np.maximum(np.maximum(rs - fr, fr - (rs + 1.0)), 0.0)
    dx = np.maximum(np.maximum(cs - fc, fc - (cs + 1.0)), 0.0)
    near = dy[:, None] ** 2 + dx[None, :] ** 2 < (radius / res) ** 2
    win[np.isin(labels, np.unique(labels[near & (labels > 0)]))] = 0
    return out


def _points_within(path: np.ndarray, length: float) -> int:
    """How many points of ``path`` lie within ``length`` m along it from its start (at
    least two when it has them)."""
    if len(path) < 2:
        return len(path)
    return max(2, last_within(path, 0, length) + 1)


@njit(cache=True)
def last_within(xy, k, length):
    """Index of the last point of the polyline ``xy`` (N, 2) within ``length`` m of travel
    along it from point ``k`` (``k`` itself when the next one is further).

    >>> last_within(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]), 1, 1.5)
    2
    """
    last = k
    along = 0.0
    for j in range(k, xy.shape[0] - 1):
        along += math.hypot(xy[j + 1, 0] - xy[j, 0], xy[j + 1, 1] - xy[j, 1])
        if along > length:
            break
        last = j + 1
    return last


@functools.lru_cache(maxsize=8)
def _arc_times(sim_time: float, sim_dt: float) -> np.ndarray:
    t = np.arange(1, int(math.ceil(sim_time / sim_dt - 1e-9)) + 1) * sim_dt
    t.setflags(write=False)
    return t


def _arc_points(pose: Pose2D, v: float, w: float, sim_time: float, sim_dt: float) -> np.ndarray:
    t = _arc_times(float(sim_time), float(sim_dt))
    if abs(w) < 1e-9:
        return np.column_stack(
            [pose.x + v * t * math.cos(pose.theta), pose.y + v * t * math.sin(pose.theta)]
        )
    r = v / w
    th = pose.theta + w * t
    return np.column_stack(
        [pose.x + r * (np.sin(th) - math.sin(pose.theta)),
         pose.y - r * (np.cos(th) - math.cos(pose.theta))]
    )


@njit(cache=True)
def _push_points(costs, res, ox, oy, xs, ys, radius, rounds):
    """Move each point that is nearer than ``radius`` to a lethal cell's square straight
    away from the nearest point of that square, out to ``radius`` (a few rounds, for
    points between two cells)."""
    for i in range(xs.shape[0]):
        for _ in range(rounds):
            best2, bx, by, found = _nearest_lethal(costs, res, ox, oy, xs[i], ys[i], radius)
            if not found:
                break
            d = math.sqrt(best2)
            if d < 1e-9:
                break  # inside a lethal cell: no direction to leave by
            fc = (xs[i] - ox) / res
            fr = (ys[i] - oy) / res
            s = (radius / res) / d
            xs[i] = ox + (bx + (fc - bx) * s) * res
            ys[i] = oy + (by + (fr - by) * s) * res


def push_clear(costs: np.ndarray, resolution: float, origin_xy, xy, radius: float,
               rounds: int = 4) -> np.ndarray:
    """A copy of the points ``xy`` (N, 2) where every point whose disc of ``radius`` m
    overlaps the square of a lethal cell (cost 254) of ``costs`` is moved straight away
    from the nearest such square until it just clears it; other points are unchanged.
    A point inside a lethal cell stays where it is.

    >>> c = np.zeros((5, 5), np.uint8); c[2, 2] = 254  # the square 0.1 .. 0.15 m
    >>> push_clear(c, 0.05, (0.0, 0.0), [[0.125, 0.2], [0.125, 0.3]], 0.1).round(3).tolist()
    [[0.125, 0.25], [0.125, 0.3]]
    """
    pts = np.array(xy, float).reshape(-1, 2)
    xs = np.ascontiguousarray(pts[:, 0])
    ys = np.ascontiguousarray(pts[:, 1])
    _push_points(np.ascontiguousarray(costs), float(resolution), float(origin_xy[0]),
                 float(origin_xy[1]), xs, ys, float(radius) + 1e-6, int(rounds))
    return np.column_stack([xs, ys])
