"""Room segmentation benchmark: the ipa floor plans (Bormann et al. 2016) and the home world.

For every ``<name>_gt_segmentation.png`` in ``--maps`` the plain plan ``<name>.png`` and
the furnished plan ``<name>_furnitures.png`` are segmented (0.05 m/pixel, grey >= 250 is
free) and scored by the rule of the ipa benchmark:

- ground-truth pixels > 250 are free; each 8-connected free region is one room; rooms and
  segments of 100 pixels or less are dropped;
- each room is matched to the segment that overlaps it most: its recall is that overlap
  over the room's pixels; each segment is matched to the room that overlaps it most: its
  precision is that overlap over the segment's pixels;
- recall and precision of a map are the means over its rooms and over its segments; the
  figures are the means over maps.

The home world is scored the same way against its named rooms (cut to the free space of
its true map). Prints one JSON line (the last line of stdout); ``--labels DIR`` also
writes each label image as a 16-bit PNG in the plan's pixel frame.

Usage::

    python benchmarks/rooms.py --maps ../shared/data/maps/ipa
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

DEFAULT_MAPS = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "maps" / "ipa"
MIN_PIXELS = 100  # rooms and segments of this size or smaller are dropped


def ground_truth_rooms(gt_grey: np.ndarray) -> np.ndarray:
    """Room labels of an ipa ground-truth image: 8-connected regions of pixels > 250."""
    from scipy import ndimage

    lab, _ = ndimage.label(gt_grey > 250, structure=np.ones((3, 3), bool))
    return lab


def score(gt_labels: np.ndarray, seg_labels: np.ndarray, min_pixels: int = MIN_PIXELS):
    """(recall, precision, n_rooms, n_segments) of a segmentation against ground truth."""
    gt = np.asarray(gt_labels, np.int64)
    seg = np.asarray(seg_labels, np.int64)
    ng, ns = int(gt.max()) + 1, int(seg.max()) + 1
    gsize = np.bincount(gt.ravel(), minlength=ng)
    ssize = np.bincount(seg.ravel(), minlength=ns)
    gkeep = gsize > min_pixels
    skeep = ssize > min_pixels
    gkeep[0] = skeep[0] = False
    both = gkeep[gt] & skeep[seg]
    code = gt[both] * ns + seg[both]
    uc, cnt = np.unique(code, return_counts=True)
    gi, si = uc // ns, uc % ns
    best_g = np.zeros(ng)
    np.maximum.at(best_g, gi, cnt)
    best_s = np.zeros(ns)
    np.maximum.at(best_s, si, cnt)
    g_ids, s_ids = np.flatnonzero(gkeep), np.flatnonzero(skeep)
    recall = float(np.mean(best_g[g_ids] / gsize[g_ids])) if g_ids.size else 0.0
    precision = float(np.mean(best_s[s_ids] / ssize[s_ids])) if s_ids.size else 0.0
    return recall, precision, int(g_ids.size), int(s_ids.size)


def segment_plan(path: Path, params):
    """Label image of a floor-plan picture, in the picture's pixel frame, and the seconds."""
    from cleanbot.io.ros_map import load_floor_plan
    from cleanbot.rooms.segmentation import segment_free_space

    grid = load_floor_plan(path, 0.05)
    t0 = time.perf_counter()
    labels = segment_free_space(grid.free_mask(params.free_threshold), grid.resolution, params)
    seconds = time.perf_counter() - t0
    return labels[::-1], seconds


def write_labels(path: Path, labels: np.ndarray) -> None:
    from PIL import Image

    from cleanbot.core.atomic import atomic_open

    im = Image.fromarray(np.ascontiguousarray(labels.astype(np.uint16)))
    with atomic_open(path, "wb") as fh:
        im.save(fh, format="PNG")


def home_world_figures(params) -> dict:
    """Recall/precision of the home world's segmentation against its named rooms."""
    import shapely
    from shapely import prepared

    from cleanbot.rooms.segmentation import segment_rooms
    from cleanbot.sim.world import load_world

    world = load_world("home")
    grid = world.ground_truth_map(0.05)
    t0 = time.perf_counter()
    seg = segment_rooms(grid, params)
    seconds = time.perf_counter() - t0
    rows, cols = np.indices(grid.shape)
    xs, ys = grid.cell_to_world(rows.ravel(), cols.ravel())
    gt = np.zeros(grid.shape, np.int64)
    free = grid.free_mask(params.free_threshold).ravel()
    for i, room in enumerate(world.rooms, start=1):
        geom = prepared.prep(shapely.Polygon(room.polygon))
        inside = np.array([geom.contains(shapely.Point(x, y)) for x, y in zip(xs, ys, strict=True)])
        gt.ravel()[inside & free] = i
    recall, precision, n_gt, n_seg = score(gt, seg.labels)
    return {
        "home_rooms": n_gt,
        "home_segments": n_seg,
        "home_recall": round(recall, 4),
        "home_precision": round(precision, 4),
        "home_seconds": round(seconds, 3),
    }


def main(argv: list[str] | None = None) -> int:
    from cleanbot.io.images import read_grey_image
    from cleanbot.rooms.segmentation import SegmentationParams

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", type=Path, default=DEFAULT_MAPS, help="folder of ipa floor plans")
    ap.add_argument("--labels", type=Path, default=None, help="write label PNGs here")
    ap.add_argument("--no-home", action="store_true", help="skip the home world")
    ap.add_argument("--verbose", action="store_true", help="print per-map lines to stderr")
    args = ap.parse_args(argv)
    params = SegmentationParams()
    # compile the numba kernels once, outside the timed runs
    from cleanbot.rooms.segmentation import segment_free_space

    warm = np.zeros((60, 100), bool)
    warm[5:55, 5:95] = True
    warm[5:20, 49:51] = False  # a wall with a door: every kernel runs
    warm[40:55, 49:51] = False
    segment_free_space(warm, 0.05, params)

    gts = sorted(args.maps.glob("*_gt_segmentation.png")) if args.maps.is_dir() else []
    per_map = {}
    figures = {"furnished": ([], []), "plain": ([], [])}
    seconds_max = 0.0
    for gt_path in gts:
        name = gt_path.name[: -len("_gt_segmentation.png")]
        gt = ground_truth_rooms(read_grey_image(gt_path))
        entry = {}
        for kind, suffix in (("plain", ".png"), ("furnished", "_furnitures.png")):
            plan = gt_path.with_name(name + suffix)
            if not plan.exists():
                continue
            labels, seconds = segment_plan(plan, params)
            if labels.shape != gt.shape:
                print(f"{plan}: size differs from its ground truth", file=sys.stderr)
                return 2
            recall, precision, n_gt, n_seg = score(gt, labels)
            figures[kind][0].append(recall)
            figures[kind][1].append(precision)
            seconds_max = max(seconds_max, seconds)
            entry[kind] = {
                "recall": round(recall, 4),
                "precision": round(precision, 4),
                "rooms": n_gt,
                "segments": n_seg,
                "seconds": round(seconds, 3),
            }
            if args.labels is not None:
                args.labels.mkdir(parents=True, exist_ok=True)
                write_labels(args.labels / f"{name}{suffix[:-4]}_labels.png", labels)
            if args.verbose:
                print(name, kind, entry[kind], file=sys.stderr)
        per_map[name] = entry

    def mean(v):
        return round(float(np.mean(v)), 4) if v else None

    out = {
        "maps": len(per_map),
        "recall_furnished": mean(figures["furnished"][0]),
        "precision_furnished": mean(figures["furnished"][1]),
        "recall_plain": mean(figures["plain"][0]),
        "precision_plain": mean(figures["plain"][1]),
        "seconds_per_map_max": round(seconds_max, 3),
    }
    if not args.no_home:
        out.update(home_world_figures(params))
    out["per_map"] = per_map
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
