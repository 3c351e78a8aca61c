"""Distance transforms on grids: how far every cell is from the nearest marked cell.

Distances are measured between cell centres (exact Euclidean distance transform, not a
chamfer approximation), so a cell at ``(dr, dc)`` cells from the nearest source is at
``hypot(dr, dc)`` cells. Used by the inflation layer (and by anything else that needs
clearance: likelihood fields, narrow-passage checks).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy import ndimage

__all__ = ["squared_cell_distance", "distance_to_mask", "nearest_square"]


def squared_cell_distance(sources: np.ndarray) -> np.ndarray:
    """Squared distance, in cells², from every cell to the nearest ``True`` cell of ``sources``.

    Returns an ``int64`` array (exact integers ``dr² + dc²``). When ``sources`` has no
    ``True`` cell every value is ``-1`` (no source anywhere).

    >>> m = np.zeros((1, 5), bool); m[0, 1] = True
    >>> squared_cell_distance(m).tolist()
    [[1, 0, 1, 4, 9]]
    """
    sources = np.asarray(sources, dtype=bool)
    if not sources.any():
        return np.full(sources.shape, -1, np.int64)
    d = ndimage.distance_transform_edt(~sources)
    return np.rint(np.square(d)).astype(np.int64)


def distance_to_mask(sources: np.ndarray, resolution: float = 1.0) -> np.ndarray:
    """Euclidean distance (in metres when ``resolution`` is m/cell) to the nearest source cell.

    Cells are ``inf`` when there is no source at all.

    >>> m = np.zeros((3, 3), bool); m[0, 0] = True
    >>> float(distance_to_mask(m, 0.5)[2, 2]) == 0.5 * 8 ** 0.5
    True
    """
    sources = np.asarray(sources, dtype=bool)
    if not sources.any():
        return np.full(sources.shape, np.inf)
    return ndimage.distance_transform_edt(~sources) * float(resolution)


@njit(cache=True)
def nearest_square(cells, value, res, ox, oy, x, y, max_d):
    """The nearest point to (x, y) of the square of a cell of ``cells`` holding ``value``,
    nearer than ``max_d`` m (a grid of ``res`` m cells whose corner is at (ox, oy)):
    ``(squared distance in cells², its column, its row, found)`` in continuous cell
    coordinates; ``((max_d / res)², 0, 0, False)`` if there is none."""
    fc = (x - ox) / res
    fr = (y - oy) / res
    k = int(math.ceil(max_d / res)) + 1
    c0 = int(math.floor(fc))
    r0 = int(math.floor(fr))
    h, w = cells.shape
    best2 = (max_d / res) ** 2
    bx = 0.0
    by = 0.0
    found = False
    # rows and columns outwards from the point's own (r0, r0 + 1, r0 - 1, ...): the
    # nearest squares come first, and whatever lies beyond the best distance so far is
    # skipped before its cell is read
    for i in range(2 * k + 1):
        r = r0 + (i + 1) // 2 if i % 2 else r0 - i // 2
        if r < 0 or r >= h or abs(r - r0) > k:
            continue
        dy = max(r - fr, 0.0, fr - (r + 1))
        if dy * dy >= best2:
            continue
        for j in range(2 * k + 1):
            c = c0 + (j + 1) // 2 if j % 2 else c0 - j // 2
            if c < 0 or c >= w:
                continue
            dx = max(c - fc, 0.0, fc - (c + 1))
            if dx * dx + dy * dy >= best2:
                continue
            if cells[r, c] != value:
                continue
            best2 = dx * dx + dy * dy
            bx = min(max(fc, c), c + 1.0)
            by = min(max(fr, r), r + 1.0)
            found = True
    return best2, bx, by, found
