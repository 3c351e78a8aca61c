"""The keepout layer: no-go zones and virtual walls, rasterised as lethal cells.

A zone is a polygon (three or more points: its inside and its outline are lethal) or a
two-point line (a virtual wall). Outlines and walls are rasterised with a supercover line
(every cell the segment touches, both cells at an exact corner), so a wall is 4-connected
and cannot be slipped through diagonally. Zone cells become ``LETHAL_OBSTACLE`` whatever
the cell held before, unknown included. Placed before the inflation layer, zones are
inflated like walls, which keeps the robot's whole body out of them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import Pose2D
from cleanbot.maps.costmap import CellBounds, Costmap2D, ScanObservation
from cleanbot.maps.costs import LETHAL_OBSTACLE
from cleanbot.maps.raytrace import supercover_cells

__all__ = ["KeepoutZone", "KeepoutLayer", "as_zones", "rasterize_zones", "supercover_line"]


@dataclass(frozen=True, eq=False)
class KeepoutZone:
    """A no-go polygon (``(N, 2)`` world points, N >= 3) or a virtual wall (N == 2)."""

    points: np.ndarray
    name: str = ""

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2:
            raise ConfigError(
                f"a keepout zone needs an (N, 2) array of N >= 2 points, got shape {pts.shape}"
            )
        if not np.all(np.isfinite(pts)):
            raise ConfigError("keepout zone points must be finite")
        object.__setattr__(self, "points", pts)

    @property
    def is_wall(self) -> bool:
        return self.points.shape[0] == 2


@njit(cache=True)
def _supercover(grid, x0, y0, x1, y1, value):
    """Set every cell the segment (x0, y0)-(x1, y1) (continuous (col, row) coords) touches."""
    h, w = grid.shape
    m = 2 * (abs(int(math.floor(x1)) - int(math.floor(x0)))
             + abs(int(math.floor(y1)) - int(math.floor(y0)))) + 1
    rows = np.empty(m, np.int64)
    cols = np.empty(m, np.int64)
    side = np.empty(m, np.bool_)
    n = supercover_cells(x0, y0, x1, y1, rows, cols, side)
    for i in range(n):
        if 0 <= cols[i] < w and 0 <= rows[i] < h:
            grid[rows[i], cols[i]] = value


def supercover_line(
    grid: np.ndarray, p0: tuple[float, float], p1: tuple[float, float], value: int
) -> None:
    """Set ``value`` on every cell of ``grid`` the segment ``p0 → p1`` touches; points are
    continuous ``(col, row)`` cell coordinates (cell ``(r, c)`` spans ``[c, c+1) x [r, r+1)``).

    >>> g = np.zeros((2, 3), np.uint8); supercover_line(g, (0.5, 0.5), (2.5, 1.5), 1); g.tolist()
    [[1, 1, 0], [0, 1, 1]]
    """
    _supercover(grid, float(p0[0]), float(p0[1]), float(p1[0]), float(p1[1]), value)


def rasterize_zones(zones: Iterable[KeepoutZone], costmap: Costmap2D) -> np.ndarray:
    """Boolean mask of the cells of ``costmap`` covered by the zones (inside or on the outline)."""
    mask = np.zeros(costmap.shape, np.uint8)
    for zone in zones:
        mx, my = costmap.world_to_map(zone.points[:, 0], zone.points[:, 1])
        if not zone.is_wall:
            from skimage.draw import polygon

            # skimage puts pixel centres at integer coordinates; ours are at +0.5
            rr, cc = polygon(my - 0.5, mx - 0.5, shape=costmap.shape)
            mask[rr, cc] = 1
            n = len(mx)
            edges = [(i, (i + 1) % n) for i in range(n)]
        else:
            edges = [(0, 1)]
        for i, j in edges:
            _supercover(mask, float(mx[i]), float(my[i]), float(mx[j]), float(my[j]), 1)
    return mask.astype(bool)


class KeepoutLayer:
    """Lethal no-go zones and virtual walls given in world coordinates."""

    def __init__(self, zones: Iterable = (), *, name: str = "keepout"):
        self.name = name
        self.enabled = True
        self._zones: list[KeepoutZone] = [_as_zone(z) for z in zones]
        self._mask: np.ndarray | None = None
        self._mask_key: tuple | None = None
        self._dirty = True

    @property
    def zones(self) -> tuple[KeepoutZone, ...]:
        return tuple(self._zones)

    def add_zone(self, zone) -> KeepoutZone:
        z = _as_zone(zone)
        self._zones.append(z)
        self._dirty = True
        return z

    def add_polygon(self, points, name: str = "") -> KeepoutZone:
        z = KeepoutZone(np.asarray(points, float), name)
        if z.is_wall:
            raise ConfigError("a keepout polygon needs at least three points")
        return self.add_zone(z)

    def add_wall(self, p0, p1, name: str = "") -> KeepoutZone:
        return self.add_zone(KeepoutZone(np.array([p0, p1], float), name))

    def set_zones(self, zones: Iterable) -> None:
        self._zones = [_as_zone(z) for z in zones]
        self._dirty = True

    def clear_zones(self) -> None:
        self.set_zones(())

    def match_size(self, master: Costmap2D) -> None:
        self._dirty = True

    def _mask_for(self, master: Costmap2D) -> np.ndarray:
        key = (master.shape, master.resolution, master.origin_x, master.origin_y)
        if self._mask is None or self._mask_key != key:
            self._mask = rasterize_zones(self._zones, master)
            self._mask_key = key
        return self._mask

    def update_bounds(
        self,
        master: Costmap2D,
        robot_pose: Pose2D | None,
        observations: Sequence[ScanObservation],
        bounds: CellBounds,
    ) -> CellBounds:
        if self._dirty:
            self._dirty = False
            self._mask = None
            return bounds.union(CellBounds.full(master.shape))
        return bounds

    def update_costs(self, master: Costmap2D, bounds: CellBounds) -> None:
        if bounds.is_empty or not self._zones:
            return
        mask = self._mask_for(master)[bounds.slices]
        master.data[bounds.slices][mask] = LETHAL_OBSTACLE

    def reset(self) -> None:
        self._dirty = True


def as_zones(zones: Iterable) -> tuple[KeepoutZone, ...]:
    """``zones`` as :class:`KeepoutZone` objects (zones, or point lists: 3+ points a
    polygon, 2 a virtual wall)."""
    return tuple(_as_zone(z) for z in zones)


def _as_zone(z) -> KeepoutZone:
    if isinstance(z, KeepoutZone):
        return z
    if isinstance(z, Sequence | np.ndarray):
        return KeepoutZone(np.asarray(z, float))
    raise ConfigError(f"cannot read a keepout zone from {type(z).__name__}")
