"""The simulator: the robot's dynamics and sensors in a world, deterministic for a seed.

Time advances in fixed physics steps (``physics_dt``, 5 ms by default); :meth:`Simulator.step`
runs as many whole physics steps as its ``dt`` holds and carries the remainder over, so
the outcome does not depend on how a run is sliced into calls. Each physics step

1. moves the actors (people, pets), which wait rather than walk into the robot;
2. turns the commanded twist into wheel speed targets (clamped into the body limits)
   and moves the wheels towards them within the wheel speed and acceleration limits;
3. integrates the pose exactly about the instantaneous centre of curvature;
4. refuses the motion if the body disc would overlap a blocked cell or an actor: the
   robot stops at the last contact-free point of the step (found by bisection), the
   wheels stop, and the contact is counted (``collided``; ``bump`` when it lies in the
   bumper's arc);
5. checks the wheel contact points and the casters against the drop cells: a robot with
   one of them over a drop-off has fallen, and the episode is over.

Sensors sample the ground truth on their own clocks: the lidar (5 Hz, rays cast on the
blocked grid and the actors' circles), the IMU (200 Hz), the wheel encoders (every
physics step), the cliff sensors (at the end of each call). One generator, seeded once,
is split into an independent stream per sensor, so adding a sensor or reading one more
often never changes what the others see.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from cleanbot.core.errors import ConfigError, WorldError
from cleanbot.core.geometry import Pose2D
from cleanbot.core.types import CliffReading, ImuSample, LaserScan, Twist, WheelTicks
from cleanbot.robot.kinematics import (
    DiffDriveLimits,
    integrate_pose_nb,
    limit_wheel_speeds_nb,
    twist_to_wheels,
)
from cleanbot.robot.model import RobotModel
from cleanbot.sensors.bumper import Bumper, disc_circle_contact, disc_grid_contact
from cleanbot.sensors.cliff import CliffSensors, any_point_over_drop
from cleanbot.sensors.encoders import EncoderSimulator
from cleanbot.sensors.imu import ImuSimulator
from cleanbot.sensors.lidar import LidarSimulator, RayCaster, distance_field
from cleanbot.sim.actors import Actors, advance_actors
from cleanbot.sim.world_raster import WorldRaster

if TYPE_CHECKING:
    from cleanbot.sim.world import World

__all__ = ["Observation", "Simulator"]

#: Random streams, in spawn order. Append new ones at the end: existing streams keep
#: their numbers.
_STREAMS = ("lidar", "imu", "encoders", "scan_now")
#: Gap (m) an actor keeps between its rim and the robot's rim.
_ACTOR_MARGIN = 0.05
#: Bisection rounds that find the last contact-free fraction of a refused physics step.
_BISECT = 10
#: Out-row columns of the physics kernel.
_X, _Y, _TH, _VL, _VR, _DL, _DR, _HIT, _FRONT = range(9)


@dataclass(frozen=True, kw_only=True, eq=False)
class Observation:
    """What one :meth:`Simulator.step` produced.

    Attributes
    ----------
    time : simulated time (s) at the end of the step.
    pose : ground-truth pose of ``base_footprint`` in the world.
    twist : true body twist at the end of the step.
    scans : lidar scans taken during the step (stamped, oldest first).
    imu : IMU samples taken during the step (stamped, oldest first).
    ticks : cumulative wheel encoder counts at the end of the step.
    cliff : cliff sensor reading at the end of the step.
    bump : a motion was stopped by an obstacle in the bumper's arc during the step.
    collided : a motion was stopped by any obstacle during the step.
    fallen : the robot has rolled off a drop-off.
    done : the episode is over (the robot fell); further steps change nothing.
    """

    time: float
    pose: Pose2D
    twist: Twist
    scans: list[LaserScan]
    imu: Sequence[ImuSample]
    ticks: WheelTicks
    cliff: CliffReading
    bump: bool
    collided: bool
    fallen: bool
    done: bool


@njit(cache=True)
def _body_contact(
    x, y, th, body_r, blocked, dist, res, ox, oy, arc_c, arc_h, a_pos, a_radius, need_front
):
    contact, front = disc_grid_contact(
        blocked, dist, res, ox, oy, x, y, th, body_r, arc_c, arc_h, need_front
    )
    if front or (contact and not need_front):
        return contact, front
    for k in range(a_pos.shape[0]):
        c, f = disc_circle_contact(
            a_pos[k, 0], a_pos[k, 1], a_radius[k], x, y, th, body_r, arc_c, arc_h
        )
        if c:
            contact = True
            if f or not need_front:
                return True, f
    return contact, False


@njit(cache=True)
def _physics(
    state, tgt_l, tgt_r, n, dt, sep, max_speed, max_accel, body_r,
    blocked, dist, res, ox, oy, drop, support, cliff_pts, arc_c, arc_h,
    a_pos, a_target, a_dir, a_pause, a_waited, a_wp, a_nwp, a_speed, a_radius, a_pause_s,
    a_loop, keep_out, out,
):
    """Run up to ``n`` physics steps; returns (steps run, fallen). ``state`` is
    (x, y, theta, v_l, v_r) and is updated in place; row i of ``out`` records step i."""
    x = state[0]
    y = state[1]
    th = state[2]
    vl = state[3]
    vr = state[4]
    done = 0
    fallen = False
    for i in range(n):
        advance_actors(
            a_pos, a_target, a_dir, a_pause, a_waited, a_wp, a_nwp, a_speed, a_radius,
            a_pause_s, a_loop, x, y, keep_out, dt,
        )
        cl = tgt_l
        cr = tgt_r
        v_cmd = 0.5 * (cl + cr)
        # flags passed as np.bool_(...) are run-time booleans: a literal True or False would
        # compile the callee once more for each (numba types constants as literals)
        if v_cmd > 0.0 and any_point_over_drop(drop, res, ox, oy, x, y, th, cliff_pts,
                                               np.bool_(False)):
            # the base's cliff reflex (like a Create's safe mode): no forward motion
            # while a front cliff sensor sees a drop; turning and reversing stay allowed
            cl -= v_cmd
            cr -= v_cmd
        vl, vr = limit_wheel_speeds_nb(cl, cr, vl, vr, dt, max_speed, max_accel)
        nx, ny, nth = integrate_pose_nb(x, y, th, vl, vr, dt, sep)
        hit, front = _body_contact(
            nx, ny, nth, body_r, blocked, dist, res, ox, oy, arc_c, arc_h, a_pos, a_radius,
            np.bool_(True),
        )
        if hit:
            lo = 0.0
            hi = 1.0
            for _ in range(_BISECT):
                mid = 0.5 * (lo + hi)
                mx, my, mth = integrate_pose_nb(x, y, th, vl, vr, dt * mid, sep)
                c, _f = _body_contact(
                    mx, my, mth, body_r, blocked, dist, res, ox, oy, arc_c, arc_h,
                    a_pos, a_radius, np.bool_(False),
                )
                if c:
                    hi = mid
                else:
                    lo = mid
            if lo > 0.0:
                nx, ny, nth = integrate_pose_nb(x, y, th, vl, vr, dt * lo, sep)
            else:
                nx, ny, nth = x, y, th
            out[i, _DL] = vl * dt * lo
            out[i, _DR] = vr * dt * lo
            vl = 0.0
            vr = 0.0
        else:
            out[i, _DL] = vl * dt
            out[i, _DR] = vr * dt
        x = nx
        y = ny
        th = nth
        out[i, _X] = x
        out[i, _Y] = y
        out[i, _TH] = th
        out[i, _VL] = vl
        out[i, _VR] = vr
        out[i, _HIT] = 1.0 if hit else 0.0
        out[i, _FRONT] = 1.0 if front else 0.0
        done = i + 1
        if any_point_over_drop(drop, res, ox, oy, x, y, th, support, np.bool_(True)):
            fallen = True
            break
    state[0] = x
    state[1] = y
    state[2] = th
    state[3] = vl
    state[4] = vr
    return done, fallen


@njit(cache=True)
def _imu_kinematics(rows, k0, v0, w0, dt, ratio, sep, out):
    """True body motion at the physics steps where an IMU clock (``ratio`` = dt / period)
    fires: rows of (stamp, omega, alpha, dv/dt, v * omega). Returns the number of rows."""
    m = 0
    vp = v0
    wp = w0
    count = math.floor(k0 * ratio + 1e-9)
    for i in range(rows.shape[0]):
        v = 0.5 * (rows[i, _VL] + rows[i, _VR])
        w = (rows[i, _VR] - rows[i, _VL]) / sep
        k = k0 + 1 + i
        c = math.floor(k * ratio + 1e-9)
        if c > count:
            out[m, 0] = k * dt
            out[m, 1] = w
            out[m, 2] = (w - wp) / dt
            out[m, 3] = (v - vp) / dt
            out[m, 4] = v * w
            m += 1
        count = c
        vp = v
        wp = w
    return m


class Simulator:
    """A differential-drive robot with its sensors in a world.

    Parameters
    ----------
    world : a :class:`~cleanbot.sim.world.World` (rasterised at 1 cm; brings its start
        pose and its actors) or a bare :class:`WorldRaster`.
    robot : the robot's numbers; the packaged description when omitted.
    seed : seeds every random stream (sensor noise, IMU biases, the world's start pose).
    physics_dt : the fixed physics step (s).
    start : start pose; otherwise the world's (``World.resolve_start(seed)``) or, for a
        bare raster, the floor cell farthest from obstacles and drop-offs, facing +x.
    actors : whether the world's actors walk about.
    resolution : cell size (m) to rasterise a ``World`` at; by default 0.01 for vector
        worlds and the image's own resolution for raster worlds (a finer copy of an
        image holds the same squares, only more memory).

    Examples
    --------
    >>> from cleanbot.sim.world_raster import WorldRaster
    >>> b = np.zeros((200, 200), bool); b[[0, -1], :] = True; b[:, [0, -1]] = True
    >>> room = WorldRaster(b, np.zeros_like(b), ~b, 0.01, 0.0, 0.0)
    >>> sim = Simulator(room, start=Pose2D(1.0, 1.0, 0.0))
    >>> obs = sim.step(Twist(0.2, 0.0), 1.0)
    >>> round(obs.time, 6), len(obs.scans), len(obs.imu)
    (1.0, 5, 200)
    """

    def __init__(
        self,
        world: World | WorldRaster,
        robot: RobotModel | None = None,
        *,
        seed: int = 0,
        physics_dt: float = 0.005,
        start: Pose2D | None = None,
        actors: bool = True,
        resolution: float | None = None,
    ) -> None:
        if not (math.isfinite(physics_dt) and 0.0 < physics_dt <= 0.05):
            raise ConfigError(f"physics_dt must be in (0, 0.05] s, got {physics_dt}")
        if robot is None:
            from cleanbot.robot.description import load_robot_model

            robot = load_robot_model()
        self.robot = robot
        self.physics_dt = float(physics_dt)
        self._world = None
        if isinstance(world, WorldRaster):
            raster = world
            actor_specs: tuple = ()
        elif hasattr(world, "rasterize"):
            self._world = world
            if resolution is None:
                src = getattr(world, "raster_source", None)
                resolution = src.resolution if src is not None else 0.01
            raster = world.rasterize(resolution)
            actor_specs = tuple(getattr(world, "actors", ()))
        else:
            raise WorldError(f"expected a World or a WorldRaster, got {type(world).__name__}")
        if raster.blocked.shape != raster.drop.shape:
            raise WorldError("world raster: blocked and drop grids differ in shape")
        self.raster = raster
        self.caster = RayCaster.from_raster(raster)
        self._blocked = self.caster.blocked
        self._dist = self.caster.dist
        self._drop = np.ascontiguousarray(raster.drop, dtype=np.bool_)
        self._actors = Actors(actor_specs if actors else ())
        self._limits = DiffDriveLimits.from_model(robot)
        self._bumper = Bumper(robot.bumper)
        self._cliff = CliffSensors(robot.cliff_sensors)
        # the front sensors (watching the floor well ahead of the axle) drive the reflex
        pts = self._cliff.points
        self._front_cliff = np.ascontiguousarray(pts[pts[:, 0] > 0.5 * pts[:, 0].max()])
        self._support = self._support_points(robot)
        self._keep_out = robot.body_radius + _ACTOR_MARGIN
        self._start_arg = start
        self._out = np.zeros((64, 9))
        self._imu_buf = np.zeros((64, 5))
        self.reset(seed)

    # ------------------------------------------------------------------ set-up

    @staticmethod
    def _support_points(robot: RobotModel) -> np.ndarray:
        """Where the body rests on the floor: wheel contact points and casters."""
        f = robot.frames
        half = 0.5 * robot.wheel_separation
        left = f.get("left_wheel_link", Pose2D(0.0, half, 0.0))
        right = f.get("right_wheel_link", Pose2D(0.0, -half, 0.0))
        pts = [(left.x, left.y), (right.x, right.y)]
        pts += [(c.x, c.y) for c in robot.caster_positions]
        return np.array(pts, dtype=float)

    def _default_start(self) -> Pose2D:
        r = self.raster
        free = ~self._blocked & ~self._drop
        if r.inside.shape == free.shape and (free & r.inside).any():
            free &= r.inside
        if not free.any():
            raise WorldError("world raster has no free floor cell to start on")
        clearance = np.minimum(self._dist, distance_field(self._drop, r.resolution))
        iy, ix = np.unravel_index(int(np.argmax(np.where(free, clearance, -1.0))), free.shape)
        return Pose2D(r.origin_x + (ix + 0.5) * r.resolution,
                      r.origin_y + (iy + 0.5) * r.resolution, 0.0)

    def _check_pose(self, pose: Pose2D, what: str) -> None:
        r = self.raster
        hit, _ = _body_contact(
            pose.x, pose.y, pose.theta, self.robot.body_radius, self._blocked, self._dist,
            r.resolution, r.origin_x, r.origin_y, 0.0, 0.0, self._actors.pos,
            self._actors.radius, False,
        )
        if hit:
            raise ConfigError(
                f"{what} ({pose.x:.3f}, {pose.y:.3f}) puts the robot into an obstacle"
            )
        if any_point_over_drop(
            self._drop, r.resolution, r.origin_x, r.origin_y, pose.x, pose.y, pose.theta,
            self._support, True,
        ):
            raise ConfigError(f"{what} ({pose.x:.3f}, {pose.y:.3f}) is over a drop-off")

    def reset(self, seed: int | None = None) -> Observation:
        """Start the episode again (with a new ``seed`` if given); returns the first
        observation (time 0, no scans or IMU samples yet)."""
        if seed is not None:
            self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        streams = dict(zip(_STREAMS, self.rng.spawn(len(_STREAMS)), strict=True))
        robot = self.robot
        self._lidar = LidarSimulator(robot.lidar, streams["lidar"])
        self._scan_now_lidar = LidarSimulator(robot.lidar, streams["scan_now"])
        self._imu = ImuSimulator(robot.imu, streams["imu"])
        self._encoders = EncoderSimulator(robot.encoders, robot.wheel_radius, streams["encoders"])
        self._actors.reset()
        if self._start_arg is not None:
            start = self._start_arg
        elif self._world is not None:
            start = self._world.resolve_start(self.seed)
        else:
            start = self._default_start()
        self._check_pose(start, "start pose")
        self._state = np.array([start.x, start.y, start.theta, 0.0, 0.0])
        self._k = 0
        self._carry = 0.0
        self._scan_period = 1.0 / robot.lidar.rate_hz
        self._imu_period = 1.0 / robot.imu.rate_hz
        self._scans_fired = 0
        self._next_scan = self._scan_step(1)
        self._fallen = False
        self._in_contact = False
        self.collisions = 0
        self._last = self._observation([], [], False, False)
        return self._last

    def _scan_step(self, n: int) -> int:
        return int(math.ceil(n * self._scan_period / self.physics_dt - 1e-9))

    # ------------------------------------------------------------------ state

    @property
    def pose(self) -> Pose2D:
        """Ground-truth pose of ``base_footprint``."""
        return Pose2D(self._state[0], self._state[1], self._state[2])

    @property
    def time(self) -> float:
        """Simulated time (s)."""
        return self._k * self.physics_dt

    @property
    def done(self) -> bool:
        """Whether the episode is over (the robot fell)."""
        return self._fallen

    @property
    def wheel_speeds(self) -> tuple[float, float]:
        """Current true rim speeds (m/s) of the left and right wheel."""
        return float(self._state[3]), float(self._state[4])

    @property
    def twist(self) -> Twist:
        """True body twist."""
        vl, vr = self.wheel_speeds
        return Twist(0.5 * (vl + vr), (vr - vl) / self.robot.wheel_separation)

    def actor_circles(self) -> np.ndarray:
        """(K, 3) array of the actors' ``(x, y, radius)`` now."""
        return self._actors.circles()

    def teleport(self, pose: Pose2D) -> None:
        """Put the robot at ``pose`` at rest, unseen by its encoders and IMU (kidnapping)."""
        self._check_pose(pose, "teleport pose")
        self._state[:] = (pose.x, pose.y, pose.theta, 0.0, 0.0)
        self._in_contact = False

    def scan_now(self) -> LaserScan:
        """A lidar scan at the current pose (own noise stream: the 5 Hz scans are unchanged)."""
        return self._scan_now_lidar.scan(self.caster, self.pose, self.time, self.actor_circles())

    # ------------------------------------------------------------------ stepping

    def _observation(self, scans, imu, bump, collided) -> Observation:
        t = self.time
        pose = self.pose
        return Observation(
            time=t,
            pose=pose,
            twist=self.twist,
            scans=scans,
            imu=imu,
            ticks=self._encoders.ticks(t),
            cliff=self._cliff.read_grid(
                self._drop, self.raster.resolution, self.raster.origin_x,
                self.raster.origin_y, pose, t,
            ),
            bump=bump,
            collided=collided,
            fallen=self._fallen,
            done=self._fallen,
        )

    def step(self, cmd: Twist, dt: float) -> Observation:
        """Drive with the body twist ``cmd`` for ``dt`` seconds.

        Runs ``floor((dt + carried) / physics_dt)`` physics steps; the remainder is carried
        into the next call. After a fall the episode is over: the step changes nothing and
        returns an observation with ``done`` set (call :meth:`reset`).
        """
        if not (math.isfinite(dt) and dt >= 0.0):
            raise ConfigError(f"step dt must be a finite non-negative number, got {dt}")
        if not (math.isfinite(cmd.v) and math.isfinite(cmd.w)):
            raise ConfigError(f"twist command must be finite, got ({cmd.v}, {cmd.w})")
        if self._fallen:
            self._last = self._observation([], [], False, False)
            return self._last
        pdt = self.physics_dt
        total = self._carry + dt
        n = int(math.floor(total / pdt + 1e-9))
        self._carry = max(total - n * pdt, 0.0)
        lim = self._limits
        tgt_l, tgt_r = twist_to_wheels(*lim.clamp_twist(cmd.v, cmd.w), lim.wheel_separation)
        if self._out.shape[0] < n:
            self._out = np.zeros((max(n, 2 * self._out.shape[0]), 9))
        out = self._out
        r = self.raster
        a = self._actors
        robot = self.robot
        v0, w0 = self.twist.v, self.twist.w
        k0 = self._k
        scans: list[LaserScan] = []
        done = 0
        while done < n and not self._fallen:
            seg = min(n - done, self._next_scan - self._k)
            ran, fallen = _physics(
                self._state, tgt_l, tgt_r, seg, pdt, lim.wheel_separation,
                lim.max_wheel_speed, lim.max_wheel_accel, robot.body_radius,
                self._blocked, self._dist, r.resolution, r.origin_x, r.origin_y, self._drop,
                self._support, self._front_cliff, self._bumper.arc_center,
                self._bumper.half_angle, *a.state(), self._keep_out, out[done:],
            )
            done += ran
            self._k += ran
            self._fallen = bool(fallen)
            if self._k == self._next_scan and not self._fallen:
                scans.append(
                    self._lidar.scan(self.caster, self.pose, self.time, a.circles())
                )
                self._scans_fired += 1
                self._next_scan = self._scan_step(self._scans_fired + 1)
        rows = out[:done]
        hits = rows[:, _HIT] > 0.5
        collided = bool(hits.any())
        bump = bool((rows[:, _FRONT] > 0.5).any())
        if done:
            # count contact events, not the physics steps spent pressing against something
            starts = hits & ~np.concatenate(([self._in_contact], hits[:-1]))
            self.collisions += int(starts.sum())
            self._in_contact = bool(hits[-1])
            self._encoders.update(rows[:, _DL], rows[:, _DR])
        imu = self._imu_samples(rows, k0, v0, w0)
        self._last = self._observation(scans, imu, bump, collided)
        return self._last

    def _imu_samples(self, rows: np.ndarray, k0: int, v0: float, w0: float
                     ) -> Sequence[ImuSample]:
        m = rows.shape[0]
        if m == 0:
            return []
        if self._imu_buf.shape[0] < m:
            self._imu_buf = np.zeros((m, 5))
        buf = self._imu_buf
        n = _imu_kinematics(
            rows, k0, v0, w0, self.physics_dt, self.physics_dt / self._imu_period,
            self.robot.wheel_separation, buf,
        )
        if n == 0:
            return []
        b = buf[:n]
        return self._imu.samples(b[:, 1], b[:, 2], b[:, 3], b[:, 4], b[:, 0])
