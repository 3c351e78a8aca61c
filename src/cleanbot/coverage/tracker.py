"""What a path cleans: the cleaning strip swept along it, rasterised on the map grid.

The strip is ``cleaning_width`` wide and centred under the robot; swept along a path (the
robot turns in place at the ends of lanes) it covers the points within half the width of
the path — the path's Minkowski sum with a disc. A cell counts as cleaned when its centre
lies in that set. Segments are stamped exactly (point-to-segment distance of every cell
centre near the segment), in compiled code, so a control cycle costs microseconds.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["stamp_path", "CoverageTracker", "path_length", "path_rotation", "path_coverage"]


@njit(cache=True)
def _stamp(mask, times, mx, my, radius, t):
    """Mark cells whose centre is within ``radius`` (cells) of the polyline ``(mx, my)``;
    ``times`` (when not empty) records ``t`` for cells seen the first time."""
    h, w = mask.shape
    r2 = radius * radius + 1e-9
    n = mx.shape[0]
    for k in range(max(1, n - 1)):
        ax, ay = mx[k], my[k]
        bx, by = (mx[k + 1], my[k + 1]) if n > 1 else (ax, ay)
        c0 = max(0, int(math.floor(min(ax, bx) - radius - 0.5)))
        c1 = min(w - 1, int(math.ceil(max(ax, bx) + radius - 0.5)))
        r0 = max(0, int(math.floor(min(ay, by) - radius - 0.5)))
        r1 = min(h - 1, int(math.ceil(max(ay, by) + radius - 0.5)))
        dx, dy = bx - ax, by - ay
        ll = dx * dx + dy * dy
        for r in range(r0, r1 + 1):
            py = r + 0.5
            for c in range(c0, c1 + 1):
                px = c + 0.5
                if ll > 0.0:
                    s = ((px - ax) * dx + (py - ay) * dy) / ll
                    s = min(1.0, max(0.0, s))
                else:
                    s = 0.0
                ex = ax + s * dx - px
                ey = ay + s * dy - py
                if ex * ex + ey * ey <= r2:
                    if not mask[r, c]:
                        mask[r, c] = True
                        if times.shape[0] > 0:
                            times[r, c] = t


def stamp_path(mask: np.ndarray, mx: np.ndarray, my: np.ndarray, radius_cells: float,
               times: np.ndarray | None = None, t: float = 0.0) -> None:
    """Set the cells of ``mask`` within ``radius_cells`` of the polyline ``(mx, my)``
    (continuous cell coordinates: cell ``[r, c]`` is centred at ``(c + 0.5, r + 0.5)``).

    >>> m = np.zeros((3, 7), bool)
    >>> stamp_path(m, np.array([1.5, 5.5]), np.array([1.5, 1.5]), 1.0)
    >>> m.astype(int).tolist()
    [[0, 1, 1, 1, 1, 1, 0], [1, 1, 1, 1, 1, 1, 1], [0, 1, 1, 1, 1, 1, 0]]
    """
    tt = times if times is not None else np.zeros((0, 0))
    _stamp(mask, tt, np.ascontiguousarray(mx, float), np.ascontiguousarray(my, float),
           float(radius_cells), float(t))


class CoverageTracker:
    """Accumulates what the robot cleans from its real path (one pose per control cycle).

    Parameters
    ----------
    grid : the map (an :class:`~cleanbot.maps.grid.OccupancyGrid`); cells of the window
        ``window`` (rows, cols slices; the whole map by default) are tracked.
    cleaning_width : the strip's width (m), from the robot model.
    """

    def __init__(self, grid, cleaning_width: float, window=None) -> None:
        self.grid = grid
        if window is None:
            r0, c0, h, w = 0, 0, grid.height, grid.width
        else:
            r0, c0, h, w = window.r0, window.c0, window.h, window.w
        self.r0, self.c0 = int(r0), int(c0)
        self.cleaned = np.zeros((h, w), bool)
        self.first_time = np.full((h, w), np.nan)
        self.radius_cells = 0.5 * float(cleaning_width) / grid.resolution
        self._last: tuple[float, float] | None = None
        self.poses: list[tuple[float, float]] = []

    def view(self, window) -> CoverageTracker:
        """A tracker of the cells of ``window`` (inside this one's) that shares this one's
        arrays: what either stamps, both see (a room's run on a whole-map tracker)."""
        r = window.r0 - self.r0
        c = window.c0 - self.c0
        if r < 0 or c < 0 or r + window.h > self.cleaned.shape[0] \
                or c + window.w > self.cleaned.shape[1]:
            raise ValueError("the window lies outside the tracked cells")
        v = CoverageTracker(self.grid, 0.0, window)
        v.cleaned = self.cleaned[r : r + window.h, c : c + window.w]
        v.first_time = self.first_time[r : r + window.h, c : c + window.w]
        v.radius_cells = self.radius_cells
        return v

    def _to_cells(self, x, y):
        mx, my = self.grid.world_to_map(np.atleast_1d(x), np.atleast_1d(y))
        return np.asarray(mx, float) - self.c0, np.asarray(my, float) - self.r0

    def update(self, x: float, y: float, t: float = 0.0) -> None:
        """The robot's centre is at ``(x, y)`` (map frame) at time ``t``."""
        pts = [(float(x), float(y))] if self._last is None else [self._last, (float(x), float(y))]
        xy = np.array(pts)
        mx, my = self._to_cells(xy[:, 0], xy[:, 1])
        _stamp(self.cleaned, self.first_time, mx, my, self.radius_cells, float(t))
        self._last = (float(x), float(y))
        self.poses.append(self._last)

    def add_path(self, xy: np.ndarray, t: float = 0.0) -> None:
        """Stamp a whole polyline (e.g. a planned path)."""
        xy = np.asarray(xy, float).reshape(-1, 2)
        if len(xy) == 0:
            return
        mx, my = self._to_cells(xy[:, 0], xy[:, 1])
        _stamp(self.cleaned, self.first_time, mx, my, self.radius_cells, float(t))
        self._last = (float(xy[-1, 0]), float(xy[-1, 1]))

    def lift(self) -> None:
        """Forget the last pose (the next update starts a new stroke)."""
        self._last = None

    def on_cycle(self, nav, obs, pose) -> None:
        """Navigator hook: ``Navigator(..., on_cycle=tracker.on_cycle)``."""
        self.update(pose.x, pose.y, getattr(obs, "time", 0.0))

    def coverage(self, target: np.ndarray) -> float:
        """Fraction of the ``target`` cells (same window) cleaned so far."""
        n = int(np.count_nonzero(target))
        return float(np.count_nonzero(self.cleaned & target)) / n if n else 1.0


def path_length(xy: np.ndarray) -> float:
    """Length (m) of a polyline.

    >>> path_length(np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]]))
    6.0
    """
    xy = np.asarray(xy, float).reshape(-1, 2)
    return float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else 0.0


def path_rotation(xy: np.ndarray) -> float:
    """Total turning (rad) along a polyline: the sum of absolute heading changes between
    its segments (repeated points ignored).

    >>> round(path_rotation(np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 1]])), 4)
    3.1416
    """
    xy = np.asarray(xy, float).reshape(-1, 2)
    d = np.diff(xy, axis=0)
    d = d[np.hypot(d[:, 0], d[:, 1]) > 1e-9]
    if len(d) < 2:
        return 0.0
    h = np.arctan2(d[:, 1], d[:, 0])
    return float(np.sum(np.abs(np.angle(np.exp(1j * np.diff(h))))))


def path_coverage(xy: np.ndarray, grid, window, target: np.ndarray, cleaning_width: float
                  ) -> tuple[float, np.ndarray]:
    """Fraction of ``target`` (cells of ``window``) the strip cleans along ``xy``, and the
    cleaned mask."""
    tr = CoverageTracker(grid, cleaning_width, window)
    tr.add_path(xy)
    return tr.coverage(target), tr.cleaned
