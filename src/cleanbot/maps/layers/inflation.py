"""The inflation layer (Nav2 ``InflationLayer``): costs that fall off with distance to obstacles.

For a cell whose centre is ``d`` cells from the centre of the nearest lethal cell
(Nav2 ``computeCost``)::

    d == 0                      -> LETHAL_OBSTACLE (254)
    d * resolution <= inscribed -> INSCRIBED_INFLATED_OBSTACLE (253)
    otherwise                   -> int(252 * exp(-k * (d * resolution - inscribed)))

with ``k = cost_scaling_factor``, and only cells with
``d <= ceil(inflation_radius / resolution)`` are touched. The result is combined with the
master as Nav2 does: an unknown cell only takes the inflated cost when it is inscribed or
lethal (any non-zero cost with ``inflate_unknown``), every other cell keeps the larger of
its cost and the inflated cost. Distances come from an exact Euclidean distance transform
over the dirty window instead of Nav2's wavefront, which picks the
nearest obstacle only approximately.

With ``measure_to_edge`` the distance is taken from the cell's centre to the nearest
*edge* of the nearest lethal cell (``hypot(max(|dr| - 1/2, 0), max(|dc| - 1/2, 0))``
cells) instead of to its centre: an obstacle fills its cell somewhere, possibly up to
the border, so a cell is inscribed exactly when a robot centred on it may touch the
obstacle, and every cost means the same clearance whatever the direction (Nav2's
centre distances let the body overlap a wall face on a cell border by up to half a
cell while the cell is still below ``INSCRIBED``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import Pose2D
from cleanbot.maps.costmap import CellBounds, Costmap2D, ScanObservation
from cleanbot.maps.costs import (
    FREE_SPACE,
    INSCRIBED_INFLATED_OBSTACLE,
    LETHAL_OBSTACLE,
    NO_INFORMATION,
)
from cleanbot.maps.distance import squared_cell_distance

__all__ = ["InflationLayerParams", "InflationLayer", "inflation_cost", "edge_inflation_cost",
           "cell_distance"]


@dataclass(frozen=True, kw_only=True)
class InflationLayerParams:
    """Nav2 inflation parameters (same names, same defaults), and ``measure_to_edge``
    (off: Nav2's centre-to-centre distances)."""

    inflation_radius: float = 0.55
    cost_scaling_factor: float = 10.0
    inflate_unknown: bool = False
    inflate_around_unknown: bool = False
    measure_to_edge: bool = False  # distances to the lethal cell's edge, not its centre

    def __post_init__(self) -> None:
        if not (math.isfinite(self.inflation_radius) and self.inflation_radius >= 0.0):
            raise ConfigError(f"inflation_radius must be >= 0, got {self.inflation_radius}")
        if not (math.isfinite(self.cost_scaling_factor) and self.cost_scaling_factor >= 0.0):
            raise ConfigError(
                f"cost_scaling_factor must be >= 0, got {self.cost_scaling_factor}"
            )


def cell_distance(world_distance: float, resolution: float) -> int:
    """Nav2 ``Costmap2D::cellDistance``: ``max(0, ceil(d / resolution))`` cells."""
    return int(max(0.0, math.ceil(world_distance / resolution)))


def edge_inflation_cost(
    distance_m: np.ndarray, inscribed_radius: float, cost_scaling_factor: float
) -> np.ndarray:
    """Costs of cells whose centre is ``distance_m`` from the nearest edge of a lethal cell
    (``measure_to_edge``); ``nan`` marks the lethal cells themselves.

    >>> edge_inflation_cost(np.array([np.nan, 0.025, 0.165, 0.175]), 0.165, 10.0).tolist()
    [254, 253, 253, 228]
    """
    d = np.asarray(distance_m, float)
    return _edge_cost_array(np.ascontiguousarray(d.ravel()), float(inscribed_radius),
                            float(cost_scaling_factor)).reshape(d.shape)


@njit(cache=True)
def _edge_cost(de, inscribed, k):
    """The cost at ``de`` m from the nearest edge of a lethal cell (``nan``: on it)."""
    if math.isnan(de):
        return LETHAL_OBSTACLE
    if de <= inscribed:
        return INSCRIBED_INFLATED_OBSTACLE
    top = INSCRIBED_INFLATED_OBSTACLE - 1
    return int(min(top * math.exp(-k * (de - inscribed)), top))


@njit(cache=True)
def _edge_cost_array(de, inscribed, k):
    out = np.empty(de.shape[0], np.uint8)
    for i in range(de.shape[0]):
        out[i] = _edge_cost(de[i], inscribed, k)
    return out


def inflation_cost(
    distance_cells: float, resolution: float, inscribed_radius: float, cost_scaling_factor: float
) -> int:
    """The cost of a cell ``distance_cells`` (centre to centre) from the nearest obstacle.

    >>> inflation_cost(0.0, 0.05, 0.165, 10.0), inflation_cost(3.0, 0.05, 0.165, 10.0)
    (254, 253)
    >>> inflation_cost(4.0, 0.05, 0.165, 10.0)  # int(252 * exp(-10 * 0.035))
    177
    """
    if distance_cells == 0:
        return LETHAL_OBSTACLE
    d = distance_cells * resolution
    if d <= inscribed_radius:
        return INSCRIBED_INFLATED_OBSTACLE
    factor = math.exp(-1.0 * cost_scaling_factor * (d - inscribed_radius))
    return int((INSCRIBED_INFLATED_OBSTACLE - 1) * factor)


class InflationLayer:
    """Inflates lethal cells of the master grid by the robot's inscribed radius and beyond."""

    def __init__(
        self,
        params: InflationLayerParams | None = None,
        inscribed_radius: float = 0.0,
        *,
        name: str = "inflation",
    ):
        if not (math.isfinite(inscribed_radius) and inscribed_radius >= 0.0):
            raise ConfigError(f"inscribed radius must be >= 0, got {inscribed_radius}")
        self.name = name
        self.enabled = True
        self.params = params or InflationLayerParams()
        self.inscribed_radius = float(inscribed_radius)
        self._resolution = 0.0
        self.cell_inflation_radius = 0
        self._lut = np.zeros(1, np.uint8)
        self._edge_cache = None  # (window key, sources, costs) of the last edge update

    def match_size(self, master: Costmap2D) -> None:
        if master.resolution == self._resolution:
            return
        self._resolution = master.resolution
        p = self.params
        radius = cell_distance(p.inflation_radius, master.resolution)
        self.cell_inflation_radius = radius
        # cost by squared cell distance; the entry past radius² means "not inflated"
        lut = np.zeros(radius * radius + 2, np.uint8)
        for d2 in range(radius * radius + 1):
            lut[d2] = inflation_cost(
                math.sqrt(d2), master.resolution, self.inscribed_radius, p.cost_scaling_factor
            )
        lut[-1] = FREE_SPACE
        self._lut = lut

    def sure_clear_below(self, radius: float) -> int:
        """A cost below which every point of a cell lies more than ``radius`` m from the
        square of every lethal cell (0 if no cost tells that, e.g. beyond the inflation).

        A point within ``radius`` of a lethal square has that square's centre within
        ``radius + res·√2`` of its own cell's centre, and costs fall with that distance
        (with ``measure_to_edge`` the distance they are taken at is shorter still). Call
        after :meth:`match_size`."""
        res = self._resolution
        if res <= 0.0:
            return 0
        reach = radius + res * math.sqrt(2.0)
        if reach > self.cell_inflation_radius * res:
            return 0
        if self.params.measure_to_edge:
            return int(edge_inflation_cost(np.array([reach]), self.inscribed_radius,
                                           self.params.cost_scaling_factor)[0])
        return int(self._lut[int(math.floor((reach / res) ** 2 + 1e-9))])

    def cost_table(self) -> np.ndarray:
        """Cost by squared cell distance ``0 .. radius²`` (last entry: outside the radius)."""
        return self._lut.copy()

    def update_bounds(
        self,
        master: Costmap2D,
        robot_pose: Pose2D | None,
        observations: Sequence[ScanObservation],
        bounds: CellBounds,
    ) -> CellBounds:
        return bounds.expanded(self.cell_inflation_radius)

    def update_costs(self, master: Costmap2D, bounds: CellBounds) -> None:
        radius = self.cell_inflation_radius
        if bounds.is_empty or radius == 0:
            return
        src = bounds.expanded(radius).clipped(master.shape)
        window = master.data[src.slices]
        sources = window == LETHAL_OBSTACLE
        if self.params.inflate_around_unknown:
            sources |= window == NO_INFORMATION
        inner = (
            slice(bounds.r0 - src.r0, bounds.r1 - src.r0),
            slice(bounds.c0 - src.c0, bounds.c1 - src.c0),
        )
        if self.params.measure_to_edge:
            # the costs follow from the sources alone: a window whose sources have not
            # changed since the last update (a robot standing still or driving along
            # static walls) takes the costs computed then
            key = (src.r0, src.c0, bounds.r0, bounds.c0, bounds.r1, bounds.c1,
                   master.resolution)
            cached = self._edge_cache
            if cached is not None and cached[0] == key and np.array_equal(cached[1], sources):
                cost = cached[2]
            else:
                cost = self._edge_costs(sources, inner, master.resolution)
                self._edge_cache = (key, sources, cost)
            if cost is None:
                return
        else:
            d2 = squared_cell_distance(sources)
            if d2[0, 0] < 0:  # no obstacle anywhere near
                return
            d2 = d2[inner]
            cost = self._lut[np.minimum(d2, radius * radius + 1)]
        old = master.data[bounds.slices]
        unknown = old == NO_INFORMATION
        if self.params.inflate_unknown:
            take_unknown = unknown & (cost > FREE_SPACE)
        else:
            take_unknown = unknown & (cost >= INSCRIBED_INFLATED_OBSTACLE)
        new = np.maximum(old, cost)
        new[take_unknown] = cost[take_unknown]
        master.data[bounds.slices] = new

    def _edge_costs(self, sources: np.ndarray, inner, resolution: float) -> np.ndarray | None:
        """Costs over ``inner`` by distance to the nearest lethal cell's edge (the nearest
        lethal cell by centre distance), ``None`` when there is no lethal cell."""
        from scipy import ndimage

        if not sources.any():
            return None
        d, (ir, ic) = ndimage.distance_transform_edt(~sources, return_indices=True)
        return _edge_costs(d, ir, ic, inner[0].start, inner[0].stop, inner[1].start,
                           inner[1].stop, float(resolution), float(self.inscribed_radius),
                           float(self.params.cost_scaling_factor),
                           float(self.cell_inflation_radius))

    def reset(self) -> None:
        """Nothing to forget: inflation is recomputed from the master on every update."""


@njit(cache=True)
def _edge_costs(d, ir, ic, r0, r1, c0, c1, resolution, inscribed, k, max_cells):
    """:func:`edge_inflation_cost` of the cells ``[r0:r1, c0:c1]`` of a window from their
    centre distance ``d`` (cells) to the nearest lethal cell, at row ``ir`` and column
    ``ic`` of the window: lethal where ``d`` is 0, free beyond ``max_cells``, else the
    cost at the distance to that cell's nearest edge."""
    out = np.empty((r1 - r0, c1 - c0), np.uint8)
    for r in range(r0, r1):
        for c in range(c0, c1):
            if d[r, c] == 0.0:
                cost = LETHAL_OBSTACLE
            elif d[r, c] > max_cells:
                cost = FREE_SPACE
            else:
                cost = _edge_cost(math.hypot(max(abs(ir[r, c] - r) - 0.5, 0.0),
                                             max(abs(ic[r, c] - c) - 0.5, 0.0)) * resolution,
                                  inscribed, k)
            out[r - r0, c - c0] = cost
    return out
