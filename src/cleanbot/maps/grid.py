"""The occupancy grid: ``nav_msgs/OccupancyGrid`` semantics in a numpy array.

Cells hold ``-1`` (unknown) or an occupancy probability in percent ``0..100``.
The array is indexed ``[row, col] = [iy, ix]`` with row 0 at the map origin (the
bottom of a picture): the ROS PGM row flip happens only in :mod:`cleanbot.io.ros_map`.
Cell ``(r, c)`` covers ``[c, c+1) x [r, r+1)`` cells from the origin; its centre is
``origin ⊕ ((c + 0.5) res, (r + 0.5) res)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cleanbot.core.errors import MapError
from cleanbot.core.geometry import Pose2D

__all__ = ["OccupancyGrid", "FREE", "OCCUPIED", "UNKNOWN", "copy_overlap"]

FREE = 0
OCCUPIED = 100
UNKNOWN = -1


@dataclass(eq=False)
class OccupancyGrid:
    """A 2-D occupancy grid with a resolution (m/cell) and an origin pose (lower-left cell corner).

    >>> g = OccupancyGrid(np.zeros((2, 3), np.int8), resolution=0.5, origin=Pose2D(-1.0, 0.0))
    >>> g.world_to_cell(0.2, 0.7)
    (1, 2)
    >>> g.cell_to_world(1, 2)
    (0.25, 0.75)
    """

    data: np.ndarray
    resolution: float
    origin: Pose2D = field(default_factory=Pose2D)

    def __post_init__(self) -> None:
        data = np.asarray(self.data)
        if data.ndim != 2 or data.size == 0:
            raise MapError(f"occupancy grid must be a non-empty 2-D array, got shape {data.shape}")
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise MapError(f"map resolution must be positive, got {self.resolution}")
        if data.dtype != np.int8:
            if data.min() < -1 or data.max() > 100:
                raise MapError("occupancy values must lie in -1..100")
            data = data.astype(np.int8)
        self.data = data
        self.resolution = float(self.resolution)

    # --- shape -------------------------------------------------------------------
    @property
    def height(self) -> int:
        return int(self.data.shape[0])

    @property
    def width(self) -> int:
        return int(self.data.shape[1])

    @property
    def shape(self) -> tuple[int, int]:
        return self.height, self.width

    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of an axis-aligned map (origin yaw 0), for plotting."""
        x0, y0 = self.origin.x, self.origin.y
        return x0, x0 + self.width * self.resolution, y0, y0 + self.height * self.resolution

    # --- conversions ---------------------------------------------------------------
    def world_to_map(self, x, y):
        """Continuous map coordinates (col, row) in cells, floats (vectorised)."""
        o = self.origin
        dx = np.asarray(x, dtype=float) - o.x
        dy = np.asarray(y, dtype=float) - o.y
        if o.theta != 0.0:
            c, s = math.cos(o.theta), math.sin(o.theta)
            dx, dy = c * dx + s * dy, -s * dx + c * dy
        return dx / self.resolution, dy / self.resolution

    def world_to_cell(self, x, y):
        """(row, col) integer cell indices of a world point (vectorised; may be out of bounds)."""
        mx, my = self.world_to_map(x, y)
        r, c = np.floor(my).astype(np.int64), np.floor(mx).astype(np.int64)
        if r.ndim == 0:
            return int(r), int(c)
        return r, c

    def cell_to_world(self, row, col):
        """World coordinates of a cell centre (vectorised)."""
        mx = (np.asarray(col, dtype=float) + 0.5) * self.resolution
        my = (np.asarray(row, dtype=float) + 0.5) * self.resolution
        o = self.origin
        if o.theta != 0.0:
            c, s = math.cos(o.theta), math.sin(o.theta)
            mx, my = c * mx - s * my, s * mx + c * my
        x, y = mx + o.x, my + o.y
        if np.ndim(x) == 0:
            return float(x), float(y)
        return x, y

    def in_bounds(self, row, col):
        row = np.asarray(row)
        col = np.asarray(col)
        ok = (row >= 0) & (row < self.height) & (col >= 0) & (col < self.width)
        return bool(ok) if ok.ndim == 0 else ok

    def contains(self, x, y) -> bool:
        return bool(self.in_bounds(*self.world_to_cell(x, y)))

    # --- views -----------------------------------------------------------------------
    def occupied_mask(self, threshold: int = 65) -> np.ndarray:
        return self.data >= threshold

    def free_mask(self, threshold: int = 25) -> np.ndarray:
        return (self.data >= 0) & (self.data <= threshold)

    def unknown_mask(self) -> np.ndarray:
        return self.data < 0

    def copy(self) -> OccupancyGrid:
        return OccupancyGrid(self.data.copy(), self.resolution, self.origin)

    @classmethod
    def from_masks(
        cls,
        occupied: np.ndarray,
        resolution: float,
        origin: Pose2D | None = None,
        unknown: np.ndarray | None = None,
    ) -> OccupancyGrid:
        """Build a trinary grid from boolean masks (occupied wins over unknown)."""
        data = np.zeros(np.shape(occupied), np.int8)
        if unknown is not None:
            data[np.asarray(unknown, bool)] = UNKNOWN
        data[np.asarray(occupied, bool)] = OCCUPIED
        return cls(data, resolution, origin or Pose2D())


def copy_overlap(src: np.ndarray, src_xy, dst: np.ndarray, dst_xy, resolution: float) -> bool:
    """Copy into ``dst`` the cells of ``src`` that it also covers: two grids of the same
    ``resolution`` whose lower-left corners lie at ``src_xy`` and ``dst_xy`` (m). False,
    with nothing copied, when their cells are not aligned.

    >>> dst = np.zeros((2, 4), int)
    >>> copy_overlap(np.ones((2, 2), int), (0.5, 0.5), dst, (0.0, 0.0), 0.5)
    True
    >>> dst.tolist()
    [[0, 0, 0, 0], [0, 1, 1, 0]]
    """
    dc = (src_xy[0] - dst_xy[0]) / resolution
    dr = (src_xy[1] - dst_xy[1]) / resolution
    if abs(dc - round(dc)) > 1e-6 or abs(dr - round(dr)) > 1e-6:
        return False
    dc, dr = int(round(dc)), int(round(dr))
    r0, c0 = max(0, dr), max(0, dc)
    r1, c1 = min(dst.shape[0], dr + src.shape[0]), min(dst.shape[1], dc + src.shape[1])
    if r0 < r1 and c0 < c1:
        dst[r0:r1, c0:c1] = src[r0 - dr : r1 - dr, c0 - dc : c1 - dc]
    return True
