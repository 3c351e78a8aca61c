"""SLAM benchmark: accuracy and speed of the mapper in the simulator and on real CARMEN logs.

Simulator (``--sim``, on by default; ``--no-sim`` skips it): in the built-in home world and
in every ``<name>_furnitures.png`` world of ``--maps DIR``, the robot drives ``--runs``
seeded tours of ``--goals`` random goals (the navigator on the true map with the true pose
is only the driver) while the mapper is fed the lidar scans (360 beams, 3.5 m, σ 0.01 m)
and the odometry integrated from the slipping wheel encoders, with the robot's lidar
preset (:meth:`MapperParams.for_lidar`). The odometry is expressed so that it equals the
true pose at the first scan: the map frame is then the world frame. Per world and overall:

* ``sim_ate_m``: mean position error of every scan's final estimate after a rigid
  alignment onto the true poses (``sim_ate_rmse_m`` the RMSE),
* ``sim_rpe_m`` / ``sim_rpe_deg``: mean relation error over consecutive scans,
* ``sim_map_agreement``: cell agreement on the cells known in both the SLAM map and
  ``world.ground_truth_map(0.05)``; the map is built from the node poses under the same
  rigid alignment and sampled on the ground truth's cells (``sim_map_agreement_raw``:
  the mapper's own map without the alignment),
* ``sim_odom_ate_m``: the same ATE for the odometry alone, ``sim_realtime_factor``:
  simulated time / mapper time.

Real logs: for every ``*-corrected.log.gz`` in ``--logs`` the mapper runs online on the
scans with the de-anchored dead reckoning as odometry (never the corrected poses), and its
final pose of every scan is compared with the publishers' corrected poses:

* ``rpe_trans_m`` / ``rpe_rot_deg``: mean relation error over consecutive scans,
* ``rpe10_trans_m`` / ``rpe10_rot_deg``: the same over scans 10 apart,
* ``ate_m``: position RMSE after a rigid alignment,
* ``odom_rpe10_trans_m``: RPE10 of the dead reckoning alone,
* ``realtime_factor``: log duration / processing time (logs without usable time stamps:
  distance driven / 0.3 m/s),
* ``clip35_rpe_trans_m``: RPE of a second run with every reading clipped to 3.5 m (the
  household lidar's range).

The last line of stdout is one JSON object with all figures.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from cleanbot.core.geometry import Pose2D
from cleanbot.core.types import LaserScan
from cleanbot.io.carmen import read_carmen
from cleanbot.slam.evaluation import absolute_trajectory_error, relative_pose_error
from cleanbot.slam.mapper import Mapper, MapperParams
from cleanbot.slam.offline import run_log

DEFAULT_LOGS = Path("/work/shared/data/slam")
NOMINAL_SPEED = 0.3  # m/s, for logs without usable time stamps


def log_params() -> MapperParams:
    """Mapper parameters for the real logs (180° scans, long ranges, sparse keyframes)."""
    return MapperParams()


def warm_up() -> None:
    """Compile (or load from the numba cache) every kernel once, outside the timings."""
    rng = np.random.default_rng(0)
    m = Mapper(MapperParams())
    for k in range(3):
        r = 3.0 + 0.01 * rng.standard_normal(180)
        m.update(LaserScan(r, -math.pi / 2, math.pi / 180, 0.0, 50.0), Pose2D(0.3 * k, 0, 0),
                 float(k))
    m.map()


def evaluate_log(path: Path, pictures: Path | None, clip: bool = True) -> dict:
    log = read_carmen(path)
    ref = log.reference
    params = log_params()
    mapper, elapsed = run_log(log, params)
    est = mapper.update_poses()[:, 1:]
    rpe1 = relative_pose_error(est, ref, 1)
    rpe10 = relative_pose_error(est, ref, 10)
    ate = absolute_trajectory_error(est, ref)
    odom10 = relative_pose_error(log.odometry, ref, 10)
    dist = float(np.sum(np.hypot(*np.diff(ref[:, :2], axis=0).T)))
    duration = log.duration() if log.has_timestamps() else dist / NOMINAL_SPEED
    t_map = time.perf_counter()
    grid = mapper.map()
    map_time = time.perf_counter() - t_map
    if clip:
        clip_mapper, _ = run_log(log, params, clip=3.5)
        clip_rpe = relative_pose_error(clip_mapper.update_poses()[:, 1:], ref, 1)
    else:
        clip_rpe = relative_pose_error(est[:0], ref[:0], 1)
    out = {
        "scans": len(log),
        "nodes": mapper.num_nodes,
        "rpe_trans_m": round(rpe1.trans_mean, 4),
        "rpe_trans_std_m": round(rpe1.trans_std, 4),
        "rpe_rot_deg": round(math.degrees(rpe1.rot_mean), 3),
        "rpe10_trans_m": round(rpe10.trans_mean, 4),
        "rpe10_rot_deg": round(math.degrees(rpe10.rot_mean), 3),
        "ate_m": round(ate.rmse, 4),
        "odom_rpe_trans_m": round(relative_pose_error(log.odometry, ref, 1).trans_mean, 4),
        "odom_rpe10_trans_m": round(odom10.trans_mean, 4),
        "odom_ate_m": round(absolute_trajectory_error(log.odometry, ref).rmse, 4),
        "duration_s": round(duration, 1),
        "duration_from": "timestamps" if log.has_timestamps() else "distance/0.3m/s",
        "processing_s": round(elapsed, 3),
        "realtime_factor": round(duration / elapsed, 1),
        "map_rebuild_s": round(map_time, 3),
        "loop_closures": mapper.n_loop_closures,
        "loop_closures_removed": mapper.n_removed_closures,
        "optimizations": mapper.n_optimizations,
        "clip35_rpe_trans_m": round(clip_rpe.trans_mean, 4),
        "clip35_rpe_rot_deg": round(math.degrees(clip_rpe.rot_mean), 3),
        "warnings": len(log.warnings),
    }
    if pictures is not None:
        save_picture(grid, est, ref, pictures / f"{path.name.split('-')[0]}.png")
    return out


def save_picture(grid, est: np.ndarray, ref: np.ndarray | None, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cleanbot.core.atomic import atomic_open

    img = np.where(grid.data < 0, 0.75, 1.0 - grid.data / 100.0)
    fig, ax = plt.subplots(figsize=(8, 8), dpi=120)
    ax.imshow(img, cmap="gray", origin="lower", extent=grid.extent(), vmin=0, vmax=1)
    ax.plot(est[:, 0], est[:, 1], "-", lw=0.8, color="tab:blue", label="estimate")
    if ref is not None:
        ax.plot(ref[:, 0], ref[:, 1], "--", lw=0.6, color="tab:red", label="reference")
    ax.legend(loc="upper right")
    ax.set_aspect("equal")
    fig.tight_layout()
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, format="png")
    plt.close(fig)


def sim_world(world, runs: int, goals: int, seed: int, pictures: Path | None,
              name: str) -> dict:
    """Simulator figures of one world (see the module docs)."""
    from cleanbot.mission.slam_run import simulate_slam
    from cleanbot.slam.evaluation import map_agreement, resample_like, rigid_alignment
    from cleanbot.slam.occupancy import build_map

    gt = world.ground_truth_map(0.05)
    per = []
    for i in range(runs):
        run = simulate_slam(world, seed=seed + i, goals=goals)
        est, truth, odo = run.arrays()
        m = run.mapper
        ate = absolute_trajectory_error(est, truth)
        rpe = relative_pose_error(est, truth, 1)
        ang, t = rigid_alignment(est, truth)
        c, s = math.cos(ang), math.sin(ang)
        nodes = m.trajectory()[:, 1:]
        aligned = np.column_stack([c * nodes[:, 0] - s * nodes[:, 1] + t[0],
                                   s * nodes[:, 0] + c * nodes[:, 1] + t[1], nodes[:, 2] + ang])
        occ = m.params.occupancy_params()
        grid = build_map(aligned, m.scans(), occ,
                         sensor_offset=m.params.sensor_offset).to_occupancy_grid()
        raw_grid = m.map()
        per.append({
            "seed": seed + i,
            "scans": len(est),
            "nodes": m.num_nodes,
            "goals_reached": run.goals_reached,
            "goals": run.goals,
            "sim_ate_m": ate.mean,
            "sim_ate_rmse_m": ate.rmse,
            "sim_rpe_m": rpe.trans_mean,
            "sim_rpe_deg": math.degrees(rpe.rot_mean),
            "sim_map_agreement": map_agreement(resample_like(grid, gt), gt),
            "sim_map_agreement_raw": map_agreement(resample_like(raw_grid, gt), gt),
            "sim_odom_ate_m": absolute_trajectory_error(odo, truth).mean,
            "sim_realtime_factor": run.sim_seconds / max(run.mapper_seconds, 1e-9),
            "loop_closures": m.n_loop_closures,
            "loop_closures_removed": m.n_removed_closures,
        })
        if pictures is not None:
            save_picture(raw_grid, est, truth, pictures / f"sim_{name}_{seed + i}.png")
    keys = [k for k in per[0] if k.startswith("sim_")]
    out = {k: round(float(np.mean([r[k] for r in per])), 4) for k in keys}
    out["sim_ate_m_max"] = round(float(max(r["sim_ate_m"] for r in per)), 4)
    out["sim_map_agreement_min"] = round(float(min(r["sim_map_agreement"] for r in per)), 4)
    out["runs"] = [{k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()}
                   for r in per]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=Path, default=DEFAULT_LOGS if DEFAULT_LOGS.is_dir() else None,
                    help="folder with *-corrected.log.gz CARMEN logs")
    ap.add_argument("--only", default=None, help="comma-separated log names to run")
    ap.add_argument("--pictures", type=Path, default=None, help="write a PNG of each map here")
    ap.add_argument("--no-clip", action="store_true", help="skip the 3.5 m clipped runs")
    ap.add_argument("--sim", action=argparse.BooleanOptionalAction, default=True,
                    help="run the simulator part (default on)")
    ap.add_argument("--maps", type=Path, default=None,
                    help="folder of <name>_furnitures.png worlds to add to the home world")
    ap.add_argument("--runs", type=int, default=3, help="seeded drives per world")
    ap.add_argument("--goals", type=int, default=10, help="goals per drive")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-logs", action="store_true", help="skip the real logs")
    args = ap.parse_args(argv)
    if args.pictures is not None and not args.pictures.is_dir():
        print(f"--pictures {args.pictures}: not a folder", file=sys.stderr)
        return 2
    if args.maps is not None and not args.maps.is_dir():
        print(f"--maps {args.maps}: not a folder", file=sys.stderr)
        return 2

    warm_up()
    result: dict = {}
    if args.sim:
        from cleanbot.sim.world import load_world

        worlds = [("home", "home")]
        if args.maps is not None:
            worlds += [(p.name[: -len("_furnitures.png")], str(p))
                       for p in sorted(args.maps.glob("*_furnitures.png"))]
        per = {}
        for name, spec in worlds:
            t0 = time.perf_counter()
            per[name] = sim_world(load_world(spec), args.runs, args.goals, args.seed,
                                  args.pictures, name)
            per[name]["wall_s"] = round(time.perf_counter() - t0, 1)
            print(f"sim {name}: {json.dumps({k: v for k, v in per[name].items() if k != 'runs'})}",
                  file=sys.stderr)
        for key in ("sim_ate_m", "sim_rpe_m", "sim_map_agreement"):
            result[key] = round(float(np.mean([w[key] for w in per.values()])), 4)
        result["sim_ate_m_max"] = max(w["sim_ate_m_max"] for w in per.values())
        result["sim_map_agreement_min"] = min(w["sim_map_agreement_min"] for w in per.values())
        result["sim"] = per
    result["logs"] = {}
    if args.logs is not None and not args.no_logs:
        files = sorted(Path(args.logs).glob("*-corrected.log.gz"))
        if args.only:
            keep = set(args.only.split(","))
            files = [f for f in files if f.name.split("-")[0] in keep]
        for f in files:
            name = f.name.split("-")[0]
            res = evaluate_log(f, args.pictures, clip=not args.no_clip)
            result["logs"][name] = res
            print(f"{name}: {res}", file=sys.stderr)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
