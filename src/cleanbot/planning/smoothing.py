"""Path smoothing: shortcut a grid path along lines of sight, then optionally densify it.

From each kept waypoint the smoother walks forward along the path and keeps the furthest
waypoint it can reach in a straight line whose cells (every cell the segment touches,
both cells where it passes exactly through a corner) are

- never blocked (cost ``>= lethal_cost``, or unknown unless ``allow_unknown``), and
- no costlier than the costliest cell of the stretch of path being replaced plus
  ``max_cost_increase``, so a shortcut does not hug a wall the original path kept away from.

The first and last points are kept; the original moves between consecutive waypoints are
always allowed (A* already made sure they are legal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from cleanbot.core.errors import ConfigError
from cleanbot.core.types import Path
from cleanbot.maps.costmap import Costmap2D
from cleanbot.maps.costs import INSCRIBED_INFLATED_OBSTACLE, NO_INFORMATION
from cleanbot.maps.raytrace import supercover_cells

__all__ = ["SmoothingParams", "shortcut", "densify", "smooth_path", "segment_max_cost"]


@dataclass(frozen=True, kw_only=True)
class SmoothingParams:
    """Parameters of :func:`smooth_path`.

    Attributes
    ----------
    lethal_cost
        Cells at or above this cost block a shortcut (as in :class:`AStarParams`).
    allow_unknown
        Whether a shortcut may cross unknown cells.
    max_cost_increase
        How much costlier than the replaced stretch's costliest cell a shortcut's cells may be.
    densify_step
        Metres between points after smoothing (0: keep only the corners).
    """

    lethal_cost: int = INSCRIBED_INFLATED_OBSTACLE
    allow_unknown: bool = False
    max_cost_increase: int = 0
    densify_step: float = 0.0

    def __post_init__(self) -> None:
        if not 1 <= int(self.lethal_cost) <= 254:
            raise ConfigError(f"lethal_cost must lie in 1..254, got {self.lethal_cost}")
        if not 0 <= int(self.max_cost_increase) <= 255:
            raise ConfigError(
                f"max_cost_increase must lie in 0..255, got {self.max_cost_increase}"
            )
        if not (math.isfinite(self.densify_step) and self.densify_step >= 0.0):
            raise ConfigError(f"densify_step must be >= 0, got {self.densify_step}")


def _blocked_table(lethal_cost: int, allow_unknown: bool) -> np.ndarray:
    t = np.zeros(256, np.bool_)
    t[int(lethal_cost) :] = True
    t[NO_INFORMATION] = not allow_unknown
    return t


@njit(cache=True)
def _cell_cost(cost, blocked, r, c):
    h, w = cost.shape
    if r < 0 or r >= h or c < 0 or c >= w:
        return 256
    v = cost[r, c]
    if blocked[v]:
        return 256
    return np.int64(v)


@njit(cache=True)
def _trace_max(cost, blocked, x0, y0, x1, y1, limit, corners):
    """Max cost of the cells the segment touches (continuous (col, row) coords); 256 as soon
    as a cell is blocked, off the grid or above ``limit``. With ``corners`` both cells beside
    an exact corner crossing count."""
    m = 2 * (abs(int(math.floor(x1)) - int(math.floor(x0)))
             + abs(int(math.floor(y1)) - int(math.floor(y0)))) + 1
    rows = np.empty(m, np.int64)
    cols = np.empty(m, np.int64)
    side = np.empty(m, np.bool_)
    n = supercover_cells(x0, y0, x1, y1, rows, cols, side)
    best = np.int64(0)
    for i in range(n):
        if side[i] and not corners:
            continue
        v = _cell_cost(cost, blocked, rows[i], cols[i])
        if v > limit:
            return 256
        best = max(best, v)
    return best


@njit(cache=True)
def _shortcut(cost, blocked, mx, my, increase):
    n = mx.shape[0]
    keep = np.empty(n, np.int64)
    keep[0] = 0
    m = 1
    a = 0
    while a < n - 1:
        best = a + 1
        # run-time arguments (np.int64, np.bool_): literal ones would compile _trace_max again
        stretch = _trace_max(cost, blocked, mx[a], my[a], mx[a + 1], my[a + 1], np.int64(255),
                             np.bool_(False))
        j = a + 2
        while j < n:
            seg = _trace_max(cost, blocked, mx[j - 1], my[j - 1], mx[j], my[j], np.int64(255),
                             np.bool_(False))
            stretch = max(stretch, seg)
            limit = min(stretch + increase, 255)
            if _trace_max(cost, blocked, mx[a], my[a], mx[j], my[j], limit, np.bool_(True)) > limit:
                break
            best = j
            j += 1
        keep[m] = best
        m += 1
        a = best
    return keep[:m]


def segment_max_cost(
    costmap: Costmap2D, p0: tuple[float, float], p1: tuple[float, float], *,
    lethal_cost: int = INSCRIBED_INFLATED_OBSTACLE, allow_unknown: bool = False,
) -> int:
    """Costliest cell the world segment ``p0 → p1`` touches (256: blocked or off the map)."""
    blocked = _blocked_table(lethal_cost, allow_unknown)
    x0, y0 = costmap.world_to_map(p0[0], p0[1])
    x1, y1 = costmap.world_to_map(p1[0], p1[1])
    return int(_trace_max(costmap.data, blocked, float(x0), float(y0), float(x1), float(y1),
                          255, True))


def shortcut(costmap: Costmap2D, xy: np.ndarray, params: SmoothingParams | None = None):
    """Indices of the waypoints of ``xy`` ((N, 2) world points) that the shortcut keeps."""
    params = params or SmoothingParams()
    xy = np.asarray(xy, dtype=float)
    if len(xy) <= 2:
        return np.arange(len(xy))
    mx, my = costmap.world_to_map(xy[:, 0], xy[:, 1])
    blocked = _blocked_table(params.lethal_cost, params.allow_unknown)
    return _shortcut(
        costmap.data, blocked, np.ascontiguousarray(mx), np.ascontiguousarray(my),
        int(params.max_cost_increase),
    )


def densify(xy: np.ndarray, step: float) -> np.ndarray:
    """Insert evenly spaced points so that no two consecutive points are more than ``step``
    apart (the original points are kept).

    >>> densify(np.array([[0.0, 0.0], [1.0, 0.0]]), 0.4).round(3).tolist()
    [[0.0, 0.0], [0.333, 0.0], [0.667, 0.0], [1.0, 0.0]]
    """
    xy = np.asarray(xy, dtype=float)
    if step <= 0 or len(xy) < 2:
        return xy.copy()
    seg = np.hypot(*np.diff(xy, axis=0).T)
    pieces = np.maximum(1, np.ceil(seg / step - 1e-9).astype(np.int64))
    out = [xy[:1]]
    for i, k in enumerate(pieces):
        t = (np.arange(1, k + 1) / k)[:, None]
        out.append(xy[i] + t * (xy[i + 1] - xy[i]))
    return np.vstack(out)


def smooth_path(costmap: Costmap2D, path: Path, params: SmoothingParams | None = None) -> Path:
    """Shortcut ``path`` on ``costmap`` and densify it; yaw follows the new segments and the
    last yaw of ``path`` is kept."""
    params = params or SmoothingParams()
    xy = np.asarray(path.xy, dtype=float)
    if len(xy) == 0:
        return Path(xy.copy(), None if path.yaw is None else path.yaw.copy(), path.frame_id)
    keep = shortcut(costmap, xy, params)
    new = xy[keep]
    new = densify(new, params.densify_step)
    yaw = np.zeros(len(new))
    if len(new) >= 2:
        d = np.diff(new, axis=0)
        yaw[:-1] = np.arctan2(d[:, 1], d[:, 0])
        yaw[-1] = yaw[-2]
    if path.yaw is not None and len(path.yaw):
        yaw[-1] = path.yaw[-1]
        if len(new) == 1:
            yaw[0] = path.yaw[0]
    return Path(new, yaw, path.frame_id)
