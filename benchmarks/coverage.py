"""Coverage benchmark: zig-zag cleaning of rooms, planned and driven in the simulator.

Rooms: the five rooms of the home world, plus every ground-truth room over 4 m² of each
``<name>_furnitures.png`` in ``--maps DIR`` (rooms from ``<name>_gt_segmentation.png``:
pixels > 250, 8-connected regions > 100 px; 0.05 m/px). The planner is given the room as
its zone. Per room: free = room ∩ free space; C = free eroded by the body radius; A = (C
dilated by half the cleaning width) ∩ free; LB = area(A) / cleaning width.

Planned (every room): coverage of A by the cleaning strip along the planned route, length
/ LB, turning, planning time; the same for a plain grid sweep (parallel lanes over the
plan region at 0°, row after row, no decomposition, no edge pass). Executed (the home
rooms and the first ``--execute N`` other rooms): coverage of A from the robot's real
path in the simulator, collisions. Also the ceiling: the most of A that any
collision-free route could clean (see :func:`coverage_ceiling`). Prints one JSON line at
the end.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy import ndimage

from cleanbot.core.errors import CleanbotError
from cleanbot.coverage.planner import grid_sweep, plan_coverage, plan_figures
from cleanbot.coverage.tracker import CoverageTracker
from cleanbot.io.images import read_grey_image
from cleanbot.maps.costmap import global_costmap
from cleanbot.maps.layers.keepout import KeepoutZone, rasterize_zones
from cleanbot.mission.coverage_execution import coverage_navigator, execute_plan
from cleanbot.robot.description import load_robot_model
from cleanbot.sim.simulator import Simulator
from cleanbot.sim.world import load_world


def segmented_rooms(seg_png: Path, shape, resolution: float = 0.05,
                    min_area: float = 4.0) -> list[np.ndarray]:
    """Room masks (map row order: row 0 at the bottom) of a ground-truth segmentation."""
    img = read_grey_image(seg_png)
    free = np.flipud(img > 250)
    if free.shape != tuple(shape):
        raise CleanbotError(f"{seg_png.name}: shape {free.shape} differs from the map {shape}")
    labels, n = ndimage.label(free, structure=np.ones((3, 3), bool))
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    rooms = []
    for k in range(1, n + 1):
        if sizes[k] > 100 and sizes[k] * resolution**2 > min_area:
            rooms.append(labels == k)
    return rooms


def coverage_ceiling(plan, free_map: np.ndarray, body_radius: float, cleaning_width: float,
                     fine: int = 4, pad: int = 8) -> float:
    """The most of ``A`` that any collision-free route could clean: the fraction of ``A``
    within half the cleaning width of a point where the robot's centre keeps at least
    its body radius from every blocked cell (no margin), in the connected free space the
    plan works in (traced on a grid ``fine`` times finer, over the room's window and
    ``pad`` cells round it). ``C`` is ``free`` eroded by the radius from cell centres, so
    it takes in places where the body would overlap the edge of a blocked cell (by up to
    3.5 cm along a diagonal wall); ``A`` counts what the strip would clean from there."""
    from cleanbot.coverage.regions import clearance_field

    reg = plan.regions
    res = reg.resolution
    win = reg.window
    r0, c0 = max(0, win.r0 - pad), max(0, win.c0 - pad)
    r1 = min(free_map.shape[0], win.r0 + win.h + pad)
    c1 = min(free_map.shape[1], win.c0 + win.w + pad)
    up = np.ones((fine, fine), bool)
    feasible = clearance_field(np.kron(free_map[r0:r1, c0:c1], up), res / fine) >= body_radius
    labels, _ = ndimage.label(feasible, structure=np.ones((3, 3), bool))
    sl = (slice((win.r0 - r0) * fine, (win.r0 - r0 + win.h) * fine),
          slice((win.c0 - c0) * fine, (win.c0 - c0 + win.w) * fine))
    inside = labels[sl][np.kron(plan.reachable, up)]
    inside = inside[inside > 0]
    if inside.size == 0:
        return 0.0
    main = labels == np.bincount(inside).argmax()
    dist = ndimage.distance_transform_edt(~main)[sl] * (res / fine)
    # at each cell centre (the fine cell just up and right of it, half a fine cell off)
    near = dist[fine // 2::fine, fine // 2::fine] <= 0.5 * cleaning_width + 0.75 * res / fine
    return float(np.count_nonzero(near & reg.A)) / max(1, int(np.count_nonzero(reg.A)))


def run_plan(grid, zone, robot, start, keep, cm) -> dict:
    p = plan_coverage(grid, zone, robot, start=start, keepout=keep, costmap=cm)
    b = grid_sweep(grid, zone, robot, start=start, keepout=keep, costmap=cm)
    f = plan_figures(p, grid, robot.cleaning_width)
    fb = plan_figures(b, grid, robot.cleaning_width)
    free = grid.free_mask()
    if keep:
        free &= ~rasterize_zones(keep, grid)
    f["ceiling"] = coverage_ceiling(p, free, robot.body_radius, robot.cleaning_width)
    return {"plan": p, "f": f, "fb": fb}


def run_exec(world, grid, zone, robot, keep, start, seed: int) -> dict:
    sim = Simulator(world, robot, seed=seed, start=start)
    p = plan_coverage(grid, zone, robot, start=sim.pose, keepout=keep)
    tracker = CoverageTracker(grid, robot.cleaning_width, p.regions.window)
    nav = coverage_navigator(sim, grid, robot, keepout=keep, tracker=tracker)
    run = execute_plan(nav, p, tracker)
    return {"coverage": run.coverage, "collisions": run.collisions, "ok": run.succeeded,
            "duration": run.duration, "distance": run.distance, "reasons": run.reasons}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", type=Path, default=None,
                    help="directory with <name>_furnitures.png and <name>_gt_segmentation.png")
    ap.add_argument("--execute", type=int, default=10,
                    help="also drive the first N rooms of --maps in the simulator")
    ap.add_argument("--no-exec", action="store_true", help="plan only")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--verbose", "-v", action="store_true")
    args = ap.parse_args(argv)
    robot = load_robot_model()
    planned, executed = [], []

    def log(msg: str) -> None:
        if args.verbose:
            print(msg, file=sys.stderr, flush=True)

    # the home world: its rooms, the stairs as a no-go zone
    home = load_world("home")
    grid = home.ground_truth_map(0.05)
    keep = [KeepoutZone(np.asarray(c.polygon, float), c.name) for c in home.cliffs]
    cm = global_costmap(grid, robot=robot, keepout=keep, with_obstacle_layer=False)
    start = home.resolve_start(args.seed)
    for room in home.rooms:
        zone = np.asarray(room.polygon, float)
        r = run_plan(grid, zone, robot, start, keep, cm)
        planned.append(r)
        log(f"home/{room.name}: plan {r['f']['coverage']:.3f} (ceiling {r['f']['ceiling']:.3f})"
            f" ratio {r['f']['length_ratio']:.3f}"
            f" ({r['plan'].plan_s:.2f} s); sweep {r['fb']['coverage']:.3f} "
            f"{r['fb']['length_ratio']:.3f}")
        if not args.no_exec:
            e = run_exec(home, grid, zone, robot, keep, None, args.seed)
            executed.append(e)
            log(f"  exec {e['coverage']:.3f}, {e['collisions']} collisions, {e['reasons']}")
    # floor plans
    n_exec = 0
    if args.maps is not None:
        for furn in sorted(args.maps.glob("*_furnitures.png")):
            name = furn.name[: -len("_furnitures.png")]
            seg = args.maps / f"{name}_gt_segmentation.png"
            if not seg.exists():
                continue
            world = load_world(furn)
            g = world.ground_truth_map(0.05)
            c = global_costmap(g, robot=robot, with_obstacle_layer=False)
            for i, mask in enumerate(segmented_rooms(seg, g.shape, g.resolution)):
                try:
                    r = run_plan(g, mask, robot, None, (), c)
                except CleanbotError as err:
                    log(f"{name}/{i}: skipped ({err})")
                    continue
                planned.append(r)
                log(f"{name}/{i}: plan {r['f']['coverage']:.3f} (ceiling "
                    f"{r['f']['ceiling']:.3f}) ratio "
                    f"{r['f']['length_ratio']:.3f} ({r['plan'].plan_s:.2f} s); sweep "
                    f"{r['fb']['coverage']:.3f} {r['fb']['length_ratio']:.3f}")
                if not args.no_exec and n_exec < args.execute:
                    n_exec += 1
                    e = run_exec(world, g, mask, robot, (), r["plan"].start, args.seed)
                    executed.append(e)
                    log(f"  exec {e['coverage']:.3f}, {e['collisions']} collisions, "
                        f"{e['reasons']}")
    cov = np.array([r["f"]["coverage"] for r in planned])
    out = {
        "rooms": len(planned),
        "plan_coverage_min": round(float(cov.min()), 4),
        "plan_coverage_mean": round(float(cov.mean()), 4),
        "ceiling_coverage_min": round(float(min(r["f"]["ceiling"] for r in planned)), 4),
        "ceiling_coverage_mean": round(float(np.mean([r["f"]["ceiling"] for r in planned])), 4),
        "length_ratio": round(float(np.median([r["f"]["length_ratio"] for r in planned])), 3),
        "rotation_rad_mean": round(float(np.mean([r["f"]["rotation_rad"] for r in planned])), 2),
        "plan_s_max": round(float(max(r["plan"].plan_s for r in planned)), 3),
        "baseline_length_ratio": round(float(np.median(
            [r["fb"]["length_ratio"] for r in planned])), 3),
        "baseline_coverage_mean": round(float(np.mean([r["fb"]["coverage"] for r in planned])),
                                        4),
    }
    if executed:
        ec = np.array([e["coverage"] for e in executed])
        out.update({
            "exec_rooms": len(executed),
            "exec_coverage_min": round(float(ec.min()), 4),
            "exec_coverage_mean": round(float(ec.mean()), 4),
            "collisions": int(sum(e["collisions"] for e in executed)),
            "exec_completed": int(sum(e["ok"] for e in executed)),
        })
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    t0 = time.perf_counter()
    rc = main()
    sys.exit(rc)
