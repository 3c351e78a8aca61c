"""The mission executive: explore → save the map → rooms → localize → clean → return.

The mission is a state machine given as data (:data:`TRANSITIONS`): each step is a method
that returns an outcome (``ok``, ``partial`` or ``failed``), and the table says which step
follows which outcome, so a failure is reported and handled (cleaning what can be cleaned,
driving home anyway) instead of aborting the mission. Status values follow Valetudo's:
``idle``, ``exploring``, ``cleaning``, ``returning``, ``paused``, ``manual``, ``error``,
with flags (``zone``, ``room``, ``resumable``).

Progress is saved atomically to ``DIR/mission.json`` (plus the map, ``rooms.yaml`` and the
cleaned-cells mask ``cleaned.npy``) after every step and every room, so that
:meth:`MissionExecutive.resume` continues an interrupted mission — from the saved step, the
robot where it was, the rooms already cleaned skipped and the cells already cleaned kept.
"""

from __future__ import annotations

import io
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cleanbot.core.errors import CleanbotError, ConfigError
from cleanbot.core.geometry import Pose2D
from cleanbot.core.jit import compile_seconds

__all__ = ["MissionParams", "MissionExecutive", "TRANSITIONS", "STATUS_OF_STEP",
           "merge_cliff_zones"]

#: What the robot believes it cleaned (stamped along its estimated pose: its plans,
#: mop-ups and resumes go by it; a map-sized mask) and what it really cleaned (along the
#: simulator's true pose: the report's figures and the heat-map; when each cell was first
#: cleaned, in mission seconds, NaN where not yet), both saved with the mission.
CLEANED, MEASURED = "cleaned.npy", "cleaned_measured.npy"
HITS = "map_hits.npy"  # how many scans hit each cell of map.yaml (the cleaning's guard)

#: step → {outcome → next step}; "done" ends the mission.
TRANSITIONS: dict[str, dict[str, str]] = {
    "explore": {"ok": "save_map", "partial": "save_map", "failed": "error"},
    "save_map": {"ok": "rooms", "failed": "error"},
    "rooms": {"ok": "localize", "failed": "localize"},
    "localize": {"ok": "clean", "partial": "clean", "failed": "return"},
    "clean": {"ok": "return", "partial": "return", "failed": "return"},
    "return": {"ok": "done", "failed": "done"},
    "error": {"ok": "done", "failed": "done"},
}

#: Valetudo-style status while a step runs.
STATUS_OF_STEP = {
    "explore": "exploring",
    "save_map": "exploring",
    "rooms": "exploring",
    "localize": "cleaning",
    "clean": "cleaning",
    "return": "returning",
    "error": "error",
    "done": "idle",
}


@dataclass(frozen=True, kw_only=True)
class MissionParams:
    world: str = "home"
    seed: int = 0
    rooms: tuple[str, ...] = ()  # rooms to clean; empty: all
    order: str = "shortest"  # or "given"
    max_rooms: int | None = None  # clean at most this many rooms (quick runs)
    explore_time_limit: float = 1200.0  # simulated s
    actors: bool = True
    record_bag: bool = True
    frame_period: float = 4.0  # simulated s between animation frames

    def __post_init__(self) -> None:
        if self.order not in ("shortest", "given"):
            raise ConfigError(f"order must be 'shortest' or 'given', got {self.order!r}")
        if self.max_rooms is not None and self.max_rooms < 1:
            raise ConfigError("max_rooms must be at least 1")


@dataclass
class MissionState:
    """What is saved in ``mission.json``."""

    params: dict
    step: str = "explore"
    status: str = "idle"
    flags: dict = field(default_factory=lambda: {"zone": False, "room": False,
                                                 "resumable": True})
    true_pose: list[float] | None = None  # where the robot is (the simulator's truth)
    estimated_pose: list[float] | None = None
    start_pose: list[float] | None = None  # the dock: where the mission began
    rooms_todo: list[str] = field(default_factory=list)
    rooms_done: list[str] = field(default_factory=list)
    room_coverage: dict = field(default_factory=dict)
    failures: list[dict] = field(default_factory=list)
    recoveries: dict = field(default_factory=dict)
    skipped_narrow: list[dict] = field(default_factory=list)
    cliff_zones: list[list[list[float]]] = field(default_factory=list)
    explored_fraction: float | None = None
    map_agreement: float | None = None
    distance_m: float = 0.0
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    compile_s: float = 0.0  # of the wall time: compiling kernels (a first run)
    collisions: int = 0
    falls: int = 0
    sessions: int = 0

    def to_json(self) -> str:
        return json.dumps(self.__dict__, indent=2)

    @classmethod
    def from_json(cls, text: str) -> MissionState:
        data = json.loads(text)
        known = set(cls.__dataclass_fields__)
        unknown = set(data) - known
        if unknown:
            raise ConfigError(f"mission.json: unknown keys {sorted(unknown)}")
        return cls(**data)


class _Paused(Exception):
    """Raised inside a step to pause the mission at a save point."""


def merge_cliff_zones(kept: list, zones) -> list:
    """``kept`` (polygons as lists of ``[x, y]``) with the drop-off marks among the keepout
    ``zones`` (:class:`~cleanbot.maps.layers.keepout.KeepoutZone` named ``cliff:...``, as
    the navigator names them) that it does not hold yet, rounded to the millimetre."""
    out = [list(z) for z in kept]
    have = {json.dumps(z) for z in out}
    for z in zones:
        if not z.name.startswith("cliff:"):
            continue
        pts = np.asarray(z.points, float).round(3).tolist()
        key = json.dumps(pts)
        if key not in have:
            out.append(pts)
            have.add(key)
    return out


class _Recorder:
    """Taps the simulator: distance, collisions, animation frames, and the rosbag."""

    def __init__(self, sim, robot, bag, frame_period: float, pose_fn: Callable[[], Pose2D | None]):
        from cleanbot.robot.odometry import OdometryIntegrator

        self.sim = sim
        self.robot = robot
        self.bag = bag
        self.frame_period = frame_period
        self.pose_fn = pose_fn
        self.odometry = OdometryIntegrator(robot)
        self.path: list[tuple[float, float]] = []
        self.frames: list[tuple[float, int]] = []  # (time, path length at that frame)
        self.distance = 0.0
        self._last_frame = -1e9
        self.time_offset = 0.0

    def step(self, twist, dt):
        obs = self.sim.step(twist, dt)
        p = obs.pose
        if self.path:
            self.distance += math.hypot(p.x - self.path[-1][0], p.y - self.path[-1][1])
        self.path.append((p.x, p.y))
        t = obs.time + self.time_offset
        if t - self._last_frame >= self.frame_period:
            self._last_frame = t
            self.frames.append((t, len(self.path)))
        odom = self.odometry.update(obs.ticks)
        if self.bag is not None:
            self.bag.write_cmd_vel(twist, t)
            self.bag.write_odom(odom.pose, t, twist=obs.twist)
            est = self.pose_fn()
            map_to_odom = est @ odom.pose.inverse() if est is not None else None
            self.bag.write_tf(map_to_odom, odom.pose, t)
            for scan in obs.scans:
                self.bag.write_scan(scan, scan.stamp + self.time_offset)
        return obs

    # the rest of the simulator's interface, for code that asks for it
    def __getattr__(self, name):
        return getattr(self.sim, name)


class MissionExecutive:
    """Runs a whole autonomous mission in the simulator and writes its results to ``out``.

    Parameters
    ----------
    out : the mission's folder (created).
    params : :class:`MissionParams`.
    on_progress : called as ``on_progress(step, status, info: dict)`` at step boundaries and
        while exploring/cleaning (progress displays).
    """

    def __init__(self, out: str | Path, params: MissionParams | None = None, *,
                 on_progress: Callable | None = None, state: MissionState | None = None):
        from cleanbot.robot.description import load_robot_model
        from cleanbot.sim.world import load_world

        self.out = Path(out)
        self.params = params or MissionParams()
        self.on_progress = on_progress or (lambda *a, **k: None)
        self.robot = load_robot_model()
        self.world = load_world(self.params.world, seed=self.params.seed)
        self.state = state or MissionState(params=_params_dict(self.params))
        self.grid = None
        self.hits = None  # scans that hit each cell of ``grid``, from the SLAM that drew it
        self.room_map = None
        self.tracker = None  # what the robot believes it cleaned (its estimated pose)
        self.measured = None  # what it really cleaned (the simulator's true pose)
        self.sim = None
        self.io = None
        self._stop = None
        self._pose_source = None
        self._bag = None
        self._wall0 = time.perf_counter()
        self._wall_before = self.state.wall_time_s
        self._compile0 = compile_seconds()
        self._compile_before = self.state.compile_s
        self._sim_before = self.state.sim_time_s

    # ------------------------------------------------------------------ persistence
    @classmethod
    def resume(cls, out: str | Path, *, on_progress: Callable | None = None) -> MissionExecutive:
        """Continue the mission saved in ``out`` (``mission.json``)."""
        from cleanbot.io.ros_map import load_map

        out = Path(out)
        path = out / "mission.json"
        if not path.is_file():
            raise ConfigError(f"{out}: no mission to resume (mission.json missing)")
        try:
            state = MissionState.from_json(path.read_text())
        except (json.JSONDecodeError, TypeError) as e:
            raise ConfigError(f"{path}: unreadable mission state ({e})") from None
        if state.step == "done":
            raise ConfigError(f"{out}: the mission is already finished")
        p = dict(state.params)
        p["rooms"] = tuple(p.get("rooms", ()))
        ex = cls(out, MissionParams(**p), on_progress=on_progress, state=state)
        if (out / "map.yaml").is_file() and state.step not in ("explore", "save_map"):
            ex.grid = load_map(out / "map.yaml")
            ex.hits = ex._saved(HITS)
        if (out / "rooms.yaml").is_file() and state.step not in ("explore", "save_map", "rooms"):
            from cleanbot.rooms.tags import load_room_map

            ex.room_map = load_room_map(out / "rooms.yaml")
        return ex

    def _save_state(self) -> None:
        from cleanbot.core.atomic import atomic_write_text

        s = self.state
        if self.sim is not None:
            p = self.sim.pose
            s.true_pose = [p.x, p.y, p.theta]
            s.sim_time_s = self._sim_before + self.sim.time
            s.distance_m = self._distance_before + self.io.distance
            s.collisions = self._collisions_before + self.sim.collisions
        est = self._estimate()
        if est is not None:
            s.estimated_pose = [est.x, est.y, est.theta]
        self._clock()
        records = []
        if self.tracker is not None:
            records.append((CLEANED, self.tracker.cleaned))
        if self.measured is not None:
            m = self.measured
            records.append((MEASURED, np.where(m.cleaned, np.nan_to_num(m.first_time), np.nan)))
        for name, data in records:
            self._save_array(name, data)
        atomic_write_text(self.out / "mission.json", s.to_json())

    def _save_array(self, name: str, data: np.ndarray) -> None:
        from cleanbot.core.atomic import atomic_write_bytes

        buf = io.BytesIO()
        np.save(buf, data)
        atomic_write_bytes(self.out / name, buf.getvalue())

    def _should_stop(self) -> bool:
        if self._stop is None or not self._stop(self.state):
            return False
        self.state.status = "paused"
        self._save_state()
        return True

    def _estimate(self) -> Pose2D | None:
        src = self._pose_source
        if src is None or self.sim is None:
            return None
        if hasattr(src, "estimate") and getattr(src, "estimate", None) is not None:
            est = src.estimate
            return getattr(est, "pose", None)
        return None

    # ------------------------------------------------------------------ the run
    def run(self, *, stop: Callable[[MissionState], bool] | None = None) -> MissionState:
        """Run (or continue) the mission until it is done.

        ``stop(state)`` is asked at every save point (after each step and each cleaned
        room); when it answers true the mission pauses there, resumably — as if the
        process had been killed right after saving. The closed loop runs the compiled
        kernels on one thread (:func:`~cleanbot.core.jit.serial_kernels`)."""
        from cleanbot.core.jit import serial_kernels

        with serial_kernels():
            return self._run(stop)

    def _run(self, stop: Callable[[MissionState], bool] | None) -> MissionState:
        self._stop = stop
        from cleanbot.sim.simulator import Simulator

        self.out.mkdir(parents=True, exist_ok=True)
        s = self.state
        s.sessions += 1
        if s.sessions == 1:
            # a new mission in a folder an earlier one used: its cleaning is not ours
            for name in (CLEANED, MEASURED, HITS):
                (self.out / name).unlink(missing_ok=True)
        start = Pose2D(*s.true_pose) if s.true_pose is not None else None
        self.sim = Simulator(self.world, self.robot, seed=self.params.seed + s.sessions - 1,
                             start=start, actors=self.params.actors)
        if s.start_pose is None:
            p = self.sim.pose
            s.start_pose = [p.x, p.y, p.theta]
        self._distance_before = s.distance_m
        self._collisions_before = s.collisions
        self._open_bag()
        self.io = _Recorder(self.sim, self.robot, self._bag, self.params.frame_period,
                            self._estimate)
        self.io.time_offset = self._sim_before
        try:
            while s.step != "done":
                step = s.step
                s.status = STATUS_OF_STEP[step]
                self.on_progress(step, s.status, {})
                self._save_state()
                try:
                    outcome = getattr(self, f"_step_{step}")()
                except _Paused:
                    return s
                except CleanbotError as e:
                    s.failures.append({"step": step, "reason": str(e)})
                    outcome = "failed"
                if self.sim.done:
                    s.falls = 1
                    s.failures.append({"step": step, "reason": "the robot fell"})
                    s.step = "done"
                    s.status = "error"
                    break
                s.step = TRANSITIONS[step][outcome]
                self._save_state()
                if s.step != "done" and self._should_stop():
                    return s
            # back at the dock: idle, with what could not be done listed in the failures
            home_failed = any(f["step"] in ("return", "explore", "error") for f in s.failures)
            s.status = "error" if (s.falls or home_failed) else "idle"
            s.flags["resumable"] = False
            self._save_state()
            self._write_outputs()
        finally:
            self._close_bag()
        return s

    # ------------------------------------------------------------------ steps
    def _step_explore(self) -> str:
        from cleanbot.exploration import PathCostSelector
        from cleanbot.exploration.evaluation import (
            explored_fraction,
            map_agreement,
            reachable_free,
        )
        from cleanbot.mission.explorer import Explorer, ExplorerParams

        s = self.state
        last_map = [-1e9]

        def progress(explorer, now, area):
            self.on_progress("explore", "exploring", {"area_m2": area, "sim_time": now})
            if self._bag is not None and now - last_map[0] >= 10.0 and explorer.slam.has_map:
                last_map[0] = now
                self._bag.write_map(explorer.slam.map(), now + self._sim_before)

        explorer = Explorer(self.io, self.robot, selector=PathCostSelector(),
                            params=ExplorerParams(time_limit=self.params.explore_time_limit),
                            initial=self.sim.pose, on_progress=progress)
        self._pose_source = explorer.slam
        result = explorer.run()
        self.grid, self.hits = result.map, result.hits
        res = self.grid.resolution
        truth = self.world.ground_truth_map(res)
        with_drops = self.world.ground_truth_map(res, drop_as_occupied=True)
        drop = (with_drops.data >= 65) & (truth.data < 65)
        st = Pose2D(*s.start_pose)
        reach = reachable_free(with_drops, (st.x, st.y))
        s.explored_fraction = round(explored_fraction(self.grid, truth, reach), 4)
        s.map_agreement = round(map_agreement(self.grid, truth, drop), 4)
        s.cliff_zones = [np.asarray(z, float).round(3).tolist() for z in result.cliff_zones]
        if self._bag is not None:
            self._bag.write_map(self.grid, self.sim.time + self._sim_before)
        if result.reason != "complete":
            s.failures.append({"step": "explore", "reason": result.reason})
            return "partial"
        return "ok"

    def _step_save_map(self) -> str:
        from cleanbot.io.ros_map import save_map

        save_map(self.grid, self.out / "map.yaml")
        if self.hits is not None:
            self._save_array(HITS, self.hits)
        return "ok"

    def _step_rooms(self) -> str:
        from cleanbot.rooms.segmentation import segment_rooms
        from cleanbot.rooms.tags import RoomMap, name_from_world

        seg = segment_rooms(self.grid)
        rm = RoomMap.from_segmentation(seg, map_file="map.yaml")
        if self.world.rooms:
            rm = name_from_world(rm, self.world)  # the simulator stands in for the user
        self.room_map = rm
        rm.save(self.out / "rooms.yaml")
        s = self.state
        names = list(self.params.rooms) or list(rm.names)
        missing = [n for n in names if n not in rm.names]
        if missing:
            raise ConfigError(f"unknown room(s) {missing}; known rooms: {', '.join(rm.names)}")
        from cleanbot.rooms.doors import order_rooms

        here = self.sim.pose
        names = order_rooms(rm, names, order=self.params.order, start=(here.x, here.y))
        if self.params.max_rooms is not None:
            names = names[: self.params.max_rooms]
        s.rooms_todo = [n for n in names if n not in s.rooms_done]
        return "ok"

    def _step_localize(self) -> str:
        from cleanbot.mission.pose_sources import AmclPose

        s = self.state
        guess = s.estimated_pose or s.true_pose or s.start_pose
        self._pose_source = AmclPose(self.grid, self.robot, initial=Pose2D(*guess),
                                     seed=self.params.seed)
        return "ok"

    def _keepout(self):
        zones = list(self.room_map.keepout_zones()) if self.room_map is not None else []
        return zones + [np.asarray(z, float) for z in self.state.cliff_zones]

    def _saved(self, name: str) -> np.ndarray | None:
        """The array saved as ``name`` for this map, if any."""
        path = self.out / name
        if self.grid is None or not path.is_file():
            return None
        prev = np.load(path)
        return prev if prev.shape == self.grid.shape else None

    def _saved_first_times(self) -> np.ndarray | None:
        """When the true path first cleaned each cell (NaN: not yet), as saved. A mission
        saved before the times were kept has a mask there (its cells count as cleaned at
        time 0), or before the two records were kept only ``cleaned.npy``, which was then
        stamped along the true path."""
        times = self._saved(MEASURED)
        if times is None and not (self.out / MEASURED).is_file():
            times = self._saved(CLEANED)
        if times is not None and times.dtype == bool:
            times = np.where(times, 0.0, np.nan)
        return times

    def _step_clean(self) -> str:
        from cleanbot.coverage.tracker import CoverageTracker
        from cleanbot.mission.cleaning import (
            CleaningHead,
            clean_rooms,
            cleaning_navigator,
            marked_keepout,
            zone_coverage,
        )

        s = self.state
        if self._pose_source is None:
            self._step_localize()
        # the robot plans, mops up and resumes on what it believes it cleaned, stamped
        # along its estimated pose; the report measures what the true path cleaned
        self.tracker = tracker = CoverageTracker(self.grid, self.robot.cleaning_width)
        self.measured = measured = CoverageTracker(self.grid, self.robot.cleaning_width)
        prev = self._saved(CLEANED)
        if prev is not None:
            tracker.cleaned |= prev
        times = self._saved_first_times()
        if times is not None:  # with the times of earlier sessions, for the heat-map
            done = ~np.isnan(times)
            measured.cleaned |= done
            measured.first_time[done] = times[done]

        head = CleaningHead()

        def on_cycle(nav, obs, pose):
            if head.on:
                now = self._sim_before + obs.time  # mission time, over all sessions
                tracker.update(pose.x, pose.y, now)
                measured.update(obs.pose.x, obs.pose.y, now)
            else:
                tracker.lift()
                measured.lift()

        nav, cparams = cleaning_navigator(self.io, self.grid, self.robot,
                                          keepout=self._keepout(), pose_source=self._pose_source,
                                          hits=self.hits)
        nav.on_cycle = on_cycle
        s.flags["room"] = True

        def on_plan(plan):
            if self._bag is not None:
                from cleanbot.core.types import Path as PathMsg

                self._bag.write_plan(PathMsg(plan.route), self.sim.time + self._sim_before)

        def keep_cliffs():
            # drop-offs the cliff sensors found while cleaning are kept with the mission, so
            # that a resumed mission and the way home avoid them too
            s.cliff_zones = merge_cliff_zones(s.cliff_zones, nav.keepout_zones)

        def count(reasons):
            for r in reasons:
                s.recoveries[r] = s.recoveries.get(r, 0) + 1

        def record(res):
            # the room's failure (if any) and coverage, replacing an earlier try's
            s.failures = [f for f in s.failures if f.get("room") != res.name]
            if not res.succeeded:
                s.failures.append({"step": "clean", "room": res.name,
                                   "reason": res.error or ", ".join(res.reasons) or "incomplete"})
            # measured on the true path (``res.coverage`` is what the robot believes)
            s.room_coverage[res.name] = round(zone_coverage(
                self.grid, masks[res.name], measured.cleaned, self.robot,
                marked_keepout(nav, self._keepout())), 4)

        def on_room(res):
            keep_cliffs()
            s.skipped_narrow += [{"room": res.name, **d} for d in res.skipped]
            count(res.reasons)
            record(res)
            s.rooms_todo.remove(res.name)
            s.rooms_done.append(res.name)
            self._save_state()
            if s.rooms_todo and not self.sim.done and self._should_stop():
                raise _Paused

        def on_retry(res):
            keep_cliffs()
            # the second try's recoveries are counted; the room's failure is what is left
            count(res.reasons[res.reasons.index("retry"):])
            record(res)
            self._save_state()

        rooms = [(n, self.room_map.room_mask(n)) for n in list(s.rooms_todo)]
        masks = dict(rooms)
        results = clean_rooms(nav, self.grid, self.robot, rooms, cleaned=tracker.cleaned,
                              keepout=self._keepout(), on_room=on_room, on_plan=on_plan,
                              head=head, params=cparams, on_retry=on_retry, tracker=tracker,
                              aim=False,  # on AMCL's estimate and the SLAM map
                              plan_grid=nav.grid)
        s.flags["room"] = False
        if self.sim.done:
            return "failed"
        return "ok" if all(r.succeeded for r in results) else "partial"

    def _step_return(self) -> str:
        from cleanbot.mission.navigator import Navigator, NavigatorParams

        s = self.state
        # the way home is an ordinary trip: not the cleaning navigator's tight clearances
        # and short patience with people in the way (the drop-offs found are kept). The
        # map's own walls seen again are not marked: the robot may start a centimetre
        # from one, and a mark a cell in front of it would close it in
        nav = Navigator(self.io, self.grid, self.robot, pose_source=self._pose_source,
                        keepout=self._keepout(),
                        params=NavigatorParams(ignore_static_hits=1.5 * self.grid.resolution))
        home = Pose2D(*s.start_pose)
        res = nav.navigate_to(home)
        if not res.succeeded:
            s.failures.append({"step": "return", "reason": res.reason})
            return "failed"
        return "ok"

    def _step_error(self) -> str:
        return "ok"

    # ------------------------------------------------------------------ outputs
    def _open_bag(self) -> None:
        if not self.params.record_bag:
            return
        from cleanbot.io.bag import BagRecorder

        name = "bag" if self.state.sessions <= 1 else f"bag_{self.state.sessions}"
        self._bag = BagRecorder(self.out / name, robot=self.robot)

    def _close_bag(self) -> None:
        if self._bag is not None:
            self._bag.close()
            self._bag = None

    def report(self) -> dict:
        """The figures of ``report.json``."""
        s = self.state
        total = on_map = None
        # a mission resumed after its cleaning has only the saved measurement
        if self.measured is not None:
            cleaned = self.measured.cleaned
        else:
            times = self._saved_first_times()
            cleaned = None if times is None else ~np.isnan(times)
        if cleaned is not None and self.grid is not None:
            from cleanbot.exploration.evaluation import reachable_free
            from cleanbot.mission.cleaning import true_floor_coverage, zone_coverage

            # of the true floor the robot can reach from its dock (stairs excluded) ...
            truth = self.world.ground_truth_map(self.grid.resolution, drop_as_occupied=True)
            floor = reachable_free(truth, tuple(s.start_pose[:2]))
            total = round(true_floor_coverage(self.grid, cleaned, truth, floor,
                                              self.robot), 4)
            # ... and of the free floor of the robot's own map, outside no-go zones and
            # the drop-offs it found
            on_map = round(zone_coverage(self.grid, self.grid.free_mask(),
                                         cleaned, self.robot, self._keepout()), 4)
        return {
            "world": self.params.world,
            "seed": self.params.seed,
            "status": s.status,
            "explored_fraction": s.explored_fraction,
            "map_agreement": s.map_agreement,
            "rooms_cleaned": s.rooms_done,
            "room_coverage": s.room_coverage,
            "coverage": total,
            "coverage_of_map": on_map,
            "distance_m": round(s.distance_m, 2),
            "sim_time_s": round(s.sim_time_s, 1),
            "wall_time_s": round(s.wall_time_s, 1),
            "compile_s": round(s.compile_s, 1),
            "collisions": s.collisions,
            "falls": s.falls,
            "recoveries": s.recoveries,
            "skipped_narrow_spaces": s.skipped_narrow,
            "failures": s.failures,
            "sessions": s.sessions,
        }

    def _clock(self) -> None:
        s = self.state
        s.wall_time_s = self._wall_before + time.perf_counter() - self._wall0
        s.compile_s = self._compile_before + compile_seconds() - self._compile0

    def _write_outputs(self) -> None:
        from cleanbot.core.atomic import atomic_write_text

        self._clock()
        rep = self.report()
        atomic_write_text(self.out / "report.json", json.dumps(rep, indent=2))
        from cleanbot.viz.mission import save_mission_pictures

        save_mission_pictures(self.out, self.grid, self.room_map, self.measured,
                              np.asarray(self.io.path), self.io.frames)


def _params_dict(p: MissionParams) -> dict:
    d = dict(p.__dict__)
    d["rooms"] = list(p.rooms)
    return d
