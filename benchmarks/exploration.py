"""Exploration benchmark: our frontier exploration against an explore_lite-like baseline.

For the home world and each ``<name>_furnitures.png`` of ``--maps DIR`` (0.05 m/px; maps
with more than ``--max-area`` m² of free space are skipped), both selectors explore the
same world with the same seeds, online (SLAM pose and map, navigator, cliff sensors).
Figures: ``worlds``, ``explored_fraction_min`` (mapped free area / ground-truth free area
reachable from the start, worst world), ``map_agreement_min``,
``distance_ratio_vs_baseline`` (our driven distance / the baseline's, median over runs),
``collisions``, ``falls``, ``sim_minutes_median``, ``wall_s_median``, ``home_sim_minutes``,
``cut_short`` (our runs stopped by the time limit before exploration ended). A run may take
``--time-limit`` simulated seconds or ``--time-per-m2`` per m² of the world's free area,
whichever is more: a large floor takes longer to explore, and a run cut short measures
nothing about how well it would have ended. Prints one JSON line at the end.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

from cleanbot.cli.explore import run_exploration
from cleanbot.sim.world import load_world


def worlds(maps: Path | None, max_area: float):
    """(name, world, free area in m²) for the home world and each plan of ``maps``."""
    home = load_world("home")
    yield "home", home, home.free_area_m2(0.05)
    if maps is None:
        return
    for png in sorted(maps.glob("*_furnitures.png")):
        w = load_world(str(png))
        area = w.free_area_m2(0.05)
        if area > max_area:
            print(f"skip {png.name}: {area:.0f} m² > {max_area:.0f}", file=sys.stderr)
            continue
        yield png.stem.replace("_furnitures", ""), w, area


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", type=Path, default=None, help="folder of ipa-style PNG maps")
    ap.add_argument("--max-area", type=float, default=600.0)
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--time-limit", type=float, default=1800.0,
                    help="simulated s a run may take at least")
    ap.add_argument("--time-per-m2", type=float, default=8.0,
                    help="simulated s a run may take per m² of free area, if more")
    args = ap.parse_args(argv)
    per = {}
    ratios, minutes, walls = [], [], []
    falls = collisions = 0
    explored, agreement = [], []
    cut_short = 0
    for name, w, area in worlds(args.maps, args.max_area):
        limit = max(args.time_limit, args.time_per_m2 * area)
        for seed in range(args.seeds):
            runs = {}
            for sel in ("ours", "explore_lite"):
                res, fig = run_exploration(w, seed=seed, selector=sel, time_limit=limit)
                runs[sel] = {"reason": res.reason, "time_limit_s": round(limit),
                             "distance_m": round(res.distance, 2),
                             "sim_min": round(res.sim_time / 60, 2),
                             "wall_s": round(res.wall_time, 1), **fig}
                print(name, seed, sel, json.dumps(runs[sel]), file=sys.stderr, flush=True)
            o, b = runs["ours"], runs["explore_lite"]
            per[f"{name}/{seed}"] = runs
            ratios.append(o["distance_m"] / max(b["distance_m"], 1e-9))
            minutes.append(o["sim_min"])
            walls.append(o["wall_s"])
            explored.append(o["explored_fraction"])
            agreement.append(o["map_agreement"])
            falls += int(o["fell"])
            cut_short += int(o["reason"] == "time limit")
            collisions += int(o["true_collisions"])
    out = {
        "worlds": sorted({k.split("/")[0] for k in per}),
        "explored_fraction_min": min(explored),
        "map_agreement_min": min(agreement),
        "distance_ratio_vs_baseline": round(statistics.median(ratios), 3),
        "collisions": collisions,
        "falls": falls,
        "sim_minutes_median": round(statistics.median(minutes), 2),
        "wall_s_median": round(statistics.median(walls), 1),
        "home_sim_minutes": max(r["ours"]["sim_min"] for k, r in per.items()
                                if k.startswith("home/")),
        "cut_short": cut_short,
        "baseline": {k: r["explore_lite"] for k, r in per.items()},
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
