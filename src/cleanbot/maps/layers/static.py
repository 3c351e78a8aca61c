"""The static layer (Nav2 ``StaticLayer``): the map's walls and unknown space as costs."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import Pose2D
from cleanbot.maps.costmap import CellBounds, Costmap2D, ScanObservation
from cleanbot.maps.costs import FREE_SPACE, NO_INFORMATION, occupancy_to_cost
from cleanbot.maps.grid import OccupancyGrid

__all__ = ["StaticLayerParams", "StaticLayer"]


@dataclass(frozen=True, kw_only=True)
class StaticLayerParams:
    """How map values become costs (Nav2 costmap parameters of the same names).

    ``track_unknown_space`` defaults to true here (Nav2's node default is false, its shipped
    global costmap configuration sets it true): exploration and planning need to tell
    unknown space from free space.
    """

    lethal_cost_threshold: int = 100
    unknown_cost_value: int = 255
    track_unknown_space: bool = True
    trinary_costmap: bool = True
    use_maximum: bool = False

    def __post_init__(self) -> None:
        if not 0 <= self.lethal_cost_threshold <= 100:
            raise ConfigError(
                f"lethal_cost_threshold must lie in 0..100, got {self.lethal_cost_threshold}"
            )
        if not 0 <= self.unknown_cost_value <= 255:
            raise ConfigError(
                f"unknown_cost_value must lie in 0..255, got {self.unknown_cost_value}"
            )


class StaticLayer:
    """Writes the costs of an :class:`OccupancyGrid` into the master grid.

    On a master with the map's geometry the costs are copied cell for cell; on any other
    master (a rolling window) each master cell takes the cost of the map cell under its
    centre, and cells off the map are unknown (or free when unknown space is not tracked).
    Values overwrite the master unless ``use_maximum`` is set.
    """

    def __init__(
        self, grid: OccupancyGrid, params: StaticLayerParams | None = None, *, name: str = "static"
    ):
        self.name = name
        self.enabled = True
        self.params = params or StaticLayerParams()
        self._grid = grid
        self._costs = self._convert(grid)
        self._dirty = True
        self._changed = CellBounds.empty()  # map cells changed by set_map since the update

    def _convert(self, grid: OccupancyGrid) -> np.ndarray:
        p = self.params
        return occupancy_to_cost(
            grid.data,
            lethal_threshold=p.lethal_cost_threshold,
            unknown_cost_value=p.unknown_cost_value,
            track_unknown_space=p.track_unknown_space,
            trinary=p.trinary_costmap,
        )

    @property
    def grid(self) -> OccupancyGrid:
        return self._grid

    @property
    def costs(self) -> np.ndarray:
        """The map converted to cost bytes, in the map's own geometry."""
        return self._costs

    def set_map(self, grid: OccupancyGrid) -> None:
        """Replace the map (e.g. a new SLAM map). When its geometry changes the owner must
        :meth:`~cleanbot.maps.costmap.LayeredCostmap.resize` the costmap to match.

        A map of the same geometry as the last one (the SLAM map redrawn on the same
        canvas) rewrites, on a master aligned with it, only the box of the cells whose cost
        changed (the inflation layer grows it by its radius): the same costs as a full
        rewrite, for a fraction of the work."""
        old_grid, old = self._grid, self._costs
        self._grid = grid
        self._costs = self._convert(grid)
        same = (old.shape == self._costs.shape and old_grid.resolution == grid.resolution
                and old_grid.origin == grid.origin)
        if not same:
            self._dirty = True
            return
        rows = np.flatnonzero((old != self._costs).any(axis=1))
        if len(rows):
            cols = np.flatnonzero((old[rows[0]:rows[-1] + 1]
                                   != self._costs[rows[0]:rows[-1] + 1]).any(axis=0))
            self._changed = self._changed.union(
                CellBounds(int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1))

    def _aligned(self, master: Costmap2D) -> bool:
        g = self._grid
        eps = 1e-6 * g.resolution
        return (
            g.origin.theta == 0.0
            and master.shape == g.shape
            and abs(master.resolution - g.resolution) < 1e-9
            and abs(master.origin_x - g.origin.x) < eps
            and abs(master.origin_y - g.origin.y) < eps
        )

    def match_size(self, master: Costmap2D) -> None:
        self._dirty = True

    def update_bounds(
        self,
        master: Costmap2D,
        robot_pose: Pose2D | None,
        observations: Sequence[ScanObservation],
        bounds: CellBounds,
    ) -> CellBounds:
        changed, self._changed = self._changed, CellBounds.empty()
        if self._dirty or (not changed.is_empty and not self._aligned(master)):
            self._dirty = False
            return bounds.union(CellBounds.full(master.shape))
        return bounds.union(changed)

    def _costs_for(self, master: Costmap2D, bounds: CellBounds) -> np.ndarray:
        if self._aligned(master):
            return self._costs[bounds.slices]
        rows = np.arange(bounds.r0, bounds.r1)
        cols = np.arange(bounds.c0, bounds.c1)
        x, y = master.cell_to_world(rows[:, None], cols[None, :])
        x, y = np.broadcast_arrays(x, y)
        r, c = self._grid.world_to_cell(x, y)
        ok = self._grid.in_bounds(r, c)
        outside = NO_INFORMATION if self.params.track_unknown_space else FREE_SPACE
        out = np.full(ok.shape, outside, np.uint8)
        out[ok] = self._costs[r[ok], c[ok]]
        return out

    def update_costs(self, master: Costmap2D, bounds: CellBounds) -> None:
        if bounds.is_empty:
            return
        values = self._costs_for(master, bounds)
        window = master.data[bounds.slices]
        if self.params.use_maximum:
            # Nav2 updateWithMax: unknown never overwrites, anything beats unknown
            take = (values != NO_INFORMATION) & ((window == NO_INFORMATION) | (window < values))
            window[take] = values[take]
        else:
            window[...] = values

    def reset(self) -> None:
        self._dirty = True
