"""``cleanbot clean`` and ``cleanbot plan-coverage``: zig-zag cleaning of a zone.

``clean`` plans a coverage route for a zone (a polygon of map points, or a named room of
the world), drives it in the simulator and writes a picture (zone, planned lanes, driven
path, coverage heat-map, skipped narrow spaces) and a JSON summary. ``plan-coverage`` only
plans and draws.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

__all__ = ["register"]


def _setup(world: str, map_: Path | None, zone: str | None, room: str | None, seed: int):
    import numpy as np

    from cleanbot.core.errors import ConfigError
    from cleanbot.coverage.zone import Zone, parse_zone
    from cleanbot.io.ros_map import load_map
    from cleanbot.maps.layers.keepout import KeepoutZone
    from cleanbot.robot.description import load_robot_model
    from cleanbot.sim.world import load_world

    w = load_world(world, seed=seed)
    grid = load_map(map_) if map_ is not None else w.ground_truth_map(0.05)
    if (zone is None) == (room is None):
        raise ConfigError('give exactly one of --zone "x1,y1 x2,y2 x3,y3 ..." or --room NAME')
    z = parse_zone(zone) if zone is not None else Zone(np.asarray(w.room(room).polygon, float),
                                                        room)
    # stair drop-offs are invisible to the lidar: the user marks them as no-go zones
    keep = [KeepoutZone(np.asarray(c.polygon, float), c.name) for c in w.cliffs]
    return w, grid, z, keep, load_robot_model()


def load_rooms(world, grid, map_: Path | None, rooms_file: Path | None):
    """The named rooms as ``{name: map mask}``, with the no-go zones to respect: from
    ``rooms_file`` (or a ``rooms.yaml`` beside ``map_``), else the world's named rooms."""
    import numpy as np

    from cleanbot.core.errors import ConfigError
    from cleanbot.maps.layers.keepout import KeepoutZone

    if rooms_file is None and map_ is not None and (Path(map_).parent / "rooms.yaml").is_file():
        rooms_file = Path(map_).parent / "rooms.yaml"
    keep = [KeepoutZone(np.asarray(c.polygon, float), c.name) for c in world.cliffs]
    if rooms_file is not None:
        from cleanbot.rooms.tags import load_room_map

        rm = load_room_map(rooms_file)
        if rm.labels.shape != grid.shape:
            raise ConfigError(f"{rooms_file}: its label image does not match the map's size")
        return {n: rm.room_mask(n) for n in rm.names}, keep + list(rm.keepout_zones()), rm
    if not world.rooms:
        raise ConfigError("no rooms known: segment the map first (cleanbot rooms segment)")
    from cleanbot.coverage.zone import zone_mask

    masks = {r.name: zone_mask(np.asarray(r.polygon, float), grid) for r in world.rooms}
    return masks, keep, None


def _clean_rooms(world, map_, rooms_file, names, all_rooms, order, seed, out, summary):
    import numpy as np

    from cleanbot.core.atomic import atomic_write_text
    from cleanbot.core.errors import ConfigError
    from cleanbot.coverage.tracker import CoverageTracker
    from cleanbot.io.ros_map import load_map
    from cleanbot.mission.cleaning import (
        CleaningHead,
        clean_rooms,
        cleaning_navigator,
        zone_coverage,
    )
    from cleanbot.robot.description import load_robot_model
    from cleanbot.sim.simulator import Simulator
    from cleanbot.sim.world import load_world
    from cleanbot.viz.mission import save_cleaning_picture

    w = load_world(world, seed=seed)
    grid = load_map(map_) if map_ is not None else w.ground_truth_map(0.05)
    masks, keep, room_map = load_rooms(w, grid, map_, rooms_file)
    names = list(masks) if all_rooms else list(names)
    unknown = [n for n in names if n not in masks]
    if unknown:
        raise ConfigError(f"unknown room {unknown[0]!r}; known rooms: {', '.join(masks)}")
    robot = load_robot_model()
    sim = Simulator(w, robot, seed=seed)
    if order == "shortest" and room_map is not None:
        from cleanbot.rooms.doors import order_rooms

        names = order_rooms(room_map, names, order="shortest", start=(sim.pose.x, sim.pose.y))
    elif order == "shortest":
        names = _nearest_first(names, masks, grid, sim.pose)
    elif order != "given":
        raise ConfigError(f"--order must be given or shortest, got {order!r}")
    tracker = CoverageTracker(grid, robot.cleaning_width)
    nav, cparams = cleaning_navigator(sim, grid, robot, keepout=keep)
    head = CleaningHead()
    path = []

    def on_cycle(nav, obs, pose):
        path.append((obs.pose.x, obs.pose.y))
        if head.on:  # what is cleaned is measured from the real path
            tracker.update(obs.pose.x, obs.pose.y, obs.time)
        else:
            tracker.lift()

    nav.on_cycle = on_cycle
    results = clean_rooms(nav, grid, robot, [(n, masks[n]) for n in names],
                          cleaned=tracker.cleaned, keepout=keep, head=head, params=cparams)
    outside = np.zeros_like(tracker.cleaned)
    for n in names:
        outside |= masks[n]
    info = {
        "rooms": [{"name": r.name, "coverage": round(r.coverage, 4), "succeeded": r.succeeded,
                   "reasons": r.reasons, "skipped": r.skipped, "error": r.error}
                  for r in results],
        "coverage": round(zone_coverage(grid, outside, tracker.cleaned, robot, keep), 4),
        "cleaned_outside_m2": round(float((tracker.cleaned & ~outside & grid.free_mask()).sum())
                                    * grid.resolution ** 2, 3),
        "collisions": int(sim.collisions),
        "sim_time_s": round(sim.time, 1),
    }
    save_cleaning_picture(out, grid, tracker, np.asarray(path), masks, names,
                          title=f"cleaned {', '.join(names)}: {100 * info['coverage']:.1f} %")
    atomic_write_text(summary, json.dumps(info, indent=2) + "\n")
    typer.echo(", ".join(f"{r.name} {100 * r.coverage:.1f} %" for r in results)
               + f"; {info['collisions']} collisions; wrote {out} and {summary}")
    if not all(r.succeeded for r in results):
        raise typer.Exit(1)


def _nearest_first(names, masks, grid, pose):
    """Greedy nearest-next order of rooms by their centroids, from the robot."""
    import numpy as np

    left = list(names)
    here = np.array([pose.x, pose.y])
    out = []
    while left:
        cents = []
        for n in left:
            r, c = np.nonzero(masks[n])
            cents.append(np.array(grid.cell_to_world(r.mean(), c.mean())))
        k = int(np.argmin([np.hypot(*(c - here)) for c in cents]))
        out.append(left.pop(k))
        here = cents[k]
    return out


def _summary(plan, grid, robot, run=None) -> dict:
    from cleanbot.coverage.planner import plan_figures

    f = plan_figures(plan, grid, robot.cleaning_width)
    out = {
        "zone": plan.zone.points.round(3).tolist() if plan.zone is not None else None,
        "angle_rad": round(plan.angle, 4),
        "cells": plan.n_cells,
        "lanes": plan.n_lanes,
        "plan_length_m": round(f["length"], 2),
        "lower_bound_m": round(f["lower_bound"], 2),
        "length_ratio": round(f["length_ratio"], 3),
        "plan_coverage": round(f["coverage"], 4),
        "rotation_rad": round(f["rotation_rad"], 2),
        "plan_s": round(f["plan_s"], 3),
        "reachable_area_m2": round(f["area_A"], 3),
        "skipped": [s.as_dict() for s in plan.skipped],
    }
    if run is not None:
        out["run"] = run.summary()
    return out


def _clean(zone, room, all_rooms, order, rooms_file, world, map_, edge, seed, out,
           summary) -> None:
    """``cleanbot clean``: a zone, or named rooms, planned, driven and reported."""
    if room or all_rooms:
        if zone is not None:
            from cleanbot.core.errors import ConfigError

            raise ConfigError("give either --zone or --room/--all, not both")
        _clean_rooms(world, map_, rooms_file, room, all_rooms, order, seed, out, summary)
        return
    from cleanbot.core.atomic import atomic_write_text
    from cleanbot.coverage.planner import CoverageParams, plan_coverage
    from cleanbot.coverage.tracker import CoverageTracker
    from cleanbot.mission.coverage_execution import coverage_navigator, execute_plan
    from cleanbot.sim.simulator import Simulator
    from cleanbot.viz.coverage import save_coverage_picture

    w, grid, z, keep, robot = _setup(world, map_, zone, None, seed)
    sim = Simulator(w, robot, seed=seed)
    p = plan_coverage(grid, z, robot, start=sim.pose, keepout=keep,
                      params=CoverageParams(edge_pass=edge))
    tracker = CoverageTracker(grid, robot.cleaning_width, p.regions.window)
    nav = coverage_navigator(sim, grid, robot, keepout=keep, tracker=tracker)
    run = execute_plan(nav, p, tracker)
    info = _summary(p, grid, robot, run)
    save_coverage_picture(grid, p, out, run=run, world=w if map_ is None else None,
                          title=f"cleaned {100 * run.coverage:.1f} % of the reachable "
                                f"area, {run.distance:.1f} m, {run.duration:.0f} s")
    atomic_write_text(summary, json.dumps(info, indent=2) + "\n")
    status = "done" if run.succeeded else f"INCOMPLETE ({', '.join(run.reasons)})"
    typer.echo(
        f"{status}: cleaned {100 * run.coverage:.1f} % of the reachable area "
        f"(planned {100 * info['plan_coverage']:.1f} %), {run.distance:.1f} m in "
        f"{run.duration:.0f} s simulated, {run.collisions} collisions, "
        f"{len(p.skipped)} skipped; wrote {out} and {summary}"
    )
    if not run.succeeded:
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    zone_help = 'Zone polygon "x1,y1 x2,y2 x3,y3 ..." in metres (map frame).'

    @app.command("plan-coverage")
    def plan_coverage_cmd(
        zone: str | None = typer.Option(None, "--zone", help=zone_help),
        room: str | None = typer.Option(None, "--room", help="Clean a named room instead."),
        world: str = typer.Option("home", help="World (name or file) for the start pose."),
        map_: Path | None = typer.Option(
            None, "--map", help="map_server YAML to plan on (default: the world's true map)."
        ),
        edge: bool = typer.Option(True, help="Add the edge pass along walls and furniture."),
        seed: int = typer.Option(0, help="Seed (start pose of worlds without one)."),
        out: Path = typer.Option(Path("coverage_plan.png"), "--out", "-o",
                                 help="Picture to write."),
        summary: Path | None = typer.Option(None, "--json", help="JSON summary to write."),
    ) -> None:
        """Plan a zig-zag coverage route for a zone and draw it (no driving)."""
        from cleanbot.core.atomic import atomic_write_text
        from cleanbot.coverage.planner import CoverageParams, plan_coverage
        from cleanbot.viz.coverage import save_coverage_picture

        w, grid, z, keep, robot = _setup(world, map_, zone, room, seed)
        start = w.resolve_start(seed)
        p = plan_coverage(grid, z, robot, start=start, keepout=keep,
                          params=CoverageParams(edge_pass=edge))
        info = _summary(p, grid, robot)
        save_coverage_picture(grid, p, out, world=w if map_ is None else None,
                              title=f"coverage plan: {info['lanes']} lanes, "
                                    f"{info['plan_length_m']} m, "
                                    f"{100 * info['plan_coverage']:.1f} % planned")
        if summary is not None:
            atomic_write_text(summary, json.dumps(info, indent=2) + "\n")
        typer.echo(
            f"planned {info['lanes']} lanes in {info['cells']} cells, {info['plan_length_m']} m "
            f"({info['length_ratio']} x lower bound), planned coverage "
            f"{100 * info['plan_coverage']:.1f} %, {len(info['skipped'])} skipped; wrote {out}"
        )

    @app.command("clean")
    def clean_cmd(
        zone: str | None = typer.Option(None, "--zone", help=zone_help),
        room: list[str] = typer.Option(
            [], "--room", help="Clean a named room instead (repeat for several rooms)."
        ),
        all_rooms: bool = typer.Option(False, "--all", help="Clean every room."),
        order: str = typer.Option("shortest", help="Order of several rooms: given or shortest."),
        rooms_file: Path | None = typer.Option(
            None, "--rooms", help="rooms.yaml with the room names (default: beside --map, "
            "else the world's named rooms)."
        ),
        world: str = typer.Option("home", help="World to clean in (name or file)."),
        map_: Path | None = typer.Option(
            None, "--map", help="map_server YAML to plan on (default: the world's true map)."
        ),
        edge: bool = typer.Option(True, help="Add the edge pass along walls and furniture."),
        seed: int = typer.Option(0, help="Simulator seed."),
        out: Path = typer.Option(Path("clean.png"), "--out", "-o", help="Picture to write."),
        summary: Path = typer.Option(Path("clean.json"), "--json", help="JSON summary to write."),
    ) -> None:
        """Plan a zig-zag route for a zone (or rooms), drive it in the simulator, report the
        coverage."""
        from cleanbot.core.warmup import background_warmup

        with background_warmup():
            _clean(zone, room, all_rooms, order, rooms_file, world, map_, edge, seed, out,
                   summary)
