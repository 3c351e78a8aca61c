"""The costmap: a grid of Nav2 cost bytes, and ordered layers that fill it.

:class:`Costmap2D` is the plain grid (``uint8`` values from :mod:`cleanbot.maps.costs`,
indexed ``[row, col] = [iy, ix]`` with row 0 at the origin, axis-aligned, origin at the
lower-left corner of cell ``(0, 0)``). :class:`LayeredCostmap` owns a master
``Costmap2D`` and a list of layers applied in order, exactly like Nav2's
``LayeredCostmap``: every :meth:`~LayeredCostmap.update` first asks each layer which cells
it changed (``update_bounds``), then resets the master inside that window and lets each
layer write its costs there (``update_costs``). A rolling costmap (the local costmap)
re-centres its window on the robot before each update.

The two usual costmaps are built by :func:`global_costmap` (over a map: static, obstacle,
keepout, inflation layers) and :func:`local_costmap` (a rolling window around the robot:
obstacle, keepout, inflation, and optionally the static map).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from cleanbot.core.errors import ConfigError, MapError
from cleanbot.core.geometry import Pose2D
from cleanbot.core.types import LaserScan
from cleanbot.maps.costs import FREE_SPACE, NO_INFORMATION

if TYPE_CHECKING:
    from cleanbot.maps.grid import OccupancyGrid
    from cleanbot.maps.layers.inflation import InflationLayerParams
    from cleanbot.maps.layers.obstacle import ObstacleLayerParams
    from cleanbot.maps.layers.static import StaticLayerParams
    from cleanbot.robot.model import RobotModel

__all__ = [
    "CellBounds",
    "Costmap2D",
    "ScanObservation",
    "Layer",
    "LayeredCostmap",
    "footprint_radii",
    "global_costmap",
    "local_costmap",
]

_BIG = 1 << 62


@dataclass(frozen=True, slots=True)
class CellBounds:
    """A half-open window of cells ``[r0, r1) x [c0, c1)``; empty when either range is empty."""

    r0: int
    r1: int
    c0: int
    c1: int

    @classmethod
    def empty(cls) -> CellBounds:
        return cls(_BIG, -_BIG, _BIG, -_BIG)

    @classmethod
    def full(cls, shape: tuple[int, int]) -> CellBounds:
        return cls(0, int(shape[0]), 0, int(shape[1]))

    @property
    def is_empty(self) -> bool:
        return self.r0 >= self.r1 or self.c0 >= self.c1

    def union(self, other: CellBounds) -> CellBounds:
        if other.is_empty:
            return self
        if self.is_empty:
            return other
        return CellBounds(
            min(self.r0, other.r0), max(self.r1, other.r1),
            min(self.c0, other.c0), max(self.c1, other.c1),
        )

    def include(self, r0: int, r1: int, c0: int, c1: int) -> CellBounds:
        """Union with the inclusive cell range ``r0..r1`` x ``c0..c1``."""
        return self.union(CellBounds(int(r0), int(r1) + 1, int(c0), int(c1) + 1))

    def expanded(self, n: int) -> CellBounds:
        if self.is_empty:
            return self
        return CellBounds(self.r0 - n, self.r1 + n, self.c0 - n, self.c1 + n)

    def clipped(self, shape: tuple[int, int]) -> CellBounds:
        if self.is_empty:
            return self
        b = CellBounds(
            max(self.r0, 0), min(self.r1, int(shape[0])),
            max(self.c0, 0), min(self.c1, int(shape[1])),
        )
        return CellBounds.empty() if b.is_empty else b

    @property
    def slices(self) -> tuple[slice, slice]:
        return slice(self.r0, self.r1), slice(self.c0, self.c1)


def _cell_shift(delta_cells: float) -> int:
    """Nav2's ``int(delta / resolution)`` with a tolerance for round-off at whole cells."""
    near = round(delta_cells)
    if abs(delta_cells - near) < 1e-6:
        return int(near)
    return int(delta_cells)  # truncation toward zero, as in Nav2


class Costmap2D:
    """A grid of cost bytes with a resolution (m/cell) and an axis-aligned origin.

    >>> cm = Costmap2D(np.zeros((2, 4), np.uint8), 0.5, origin_x=-1.0)
    >>> cm.world_to_cell(0.3, 0.6)
    (1, 2)
    >>> cm.cell_to_world(1, 2)
    (0.25, 0.75)
    >>> cm.cost_at(0.3, 0.6), cm.cost_at(9.0, 0.0)
    (0, 255)
    """

    __slots__ = ("data", "resolution", "origin_x", "origin_y", "default_value")

    def __init__(
        self,
        data: np.ndarray,
        resolution: float,
        origin_x: float = 0.0,
        origin_y: float = 0.0,
        default_value: int = NO_INFORMATION,
    ) -> None:
        data = np.asarray(data)
        if data.ndim != 2 or data.size == 0:
            raise MapError(f"costmap must be a non-empty 2-D array, got shape {data.shape}")
        if data.dtype != np.uint8:
            if data.min() < 0 or data.max() > 255:
                raise MapError("costmap values must lie in 0..255")
            data = data.astype(np.uint8)
        if not (math.isfinite(resolution) and resolution > 0):
            raise MapError(f"costmap resolution must be positive, got {resolution}")
        if not (math.isfinite(origin_x) and math.isfinite(origin_y)):
            raise MapError("costmap origin must be finite")
        if not 0 <= int(default_value) <= 255:
            raise MapError(f"default cost must lie in 0..255, got {default_value}")
        self.data = np.ascontiguousarray(data)
        self.resolution = float(resolution)
        self.origin_x = float(origin_x)
        self.origin_y = float(origin_y)
        self.default_value = int(default_value)

    @classmethod
    def filled(
        cls,
        rows: int,
        cols: int,
        resolution: float,
        origin_x: float = 0.0,
        origin_y: float = 0.0,
        value: int = NO_INFORMATION,
    ) -> Costmap2D:
        """A ``rows x cols`` costmap with every cell (and the default) set to ``value``."""
        if rows <= 0 or cols <= 0:
            raise MapError(f"costmap size must be positive, got {rows} x {cols}")
        return cls(np.full((rows, cols), value, np.uint8), resolution, origin_x, origin_y, value)

    # --- geometry ------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return int(self.data.shape[0]), int(self.data.shape[1])

    @property
    def height(self) -> int:
        return int(self.data.shape[0])

    @property
    def width(self) -> int:
        return int(self.data.shape[1])

    @property
    def origin(self) -> Pose2D:
        return Pose2D(self.origin_x, self.origin_y, 0.0)

    @property
    def size_m(self) -> tuple[float, float]:
        """(width, height) in metres."""
        return self.width * self.resolution, self.height * self.resolution

    def same_geometry(self, other: Costmap2D) -> bool:
        eps = 1e-6 * self.resolution
        return (
            self.shape == other.shape
            and abs(self.resolution - other.resolution) < 1e-9
            and abs(self.origin_x - other.origin_x) < eps
            and abs(self.origin_y - other.origin_y) < eps
        )

    def world_to_map(self, x, y):
        """Continuous map coordinates ``(col, row)`` in cells (vectorised)."""
        mx = (np.asarray(x, dtype=float) - self.origin_x) / self.resolution
        my = (np.asarray(y, dtype=float) - self.origin_y) / self.resolution
        return mx, my

    def world_to_cell(self, x, y):
        """``(row, col)`` of the cell under a world point (vectorised; may be out of bounds)."""
        mx, my = self.world_to_map(x, y)
        r = np.floor(my).astype(np.int64)
        c = np.floor(mx).astype(np.int64)
        if r.ndim == 0:
            return int(r), int(c)
        return r, c

    def cell_to_world(self, row, col):
        """World coordinates of cell centres (vectorised)."""
        x = self.origin_x + (np.asarray(col, dtype=float) + 0.5) * self.resolution
        y = self.origin_y + (np.asarray(row, dtype=float) + 0.5) * self.resolution
        if np.ndim(x) == 0:
            return float(x), float(y)
        return x, y

    def in_bounds(self, row, col):
        row = np.asarray(row)
        col = np.asarray(col)
        ok = (row >= 0) & (row < self.height) & (col >= 0) & (col < self.width)
        return bool(ok) if ok.ndim == 0 else ok

    def cost_at(self, x, y, outside: int = NO_INFORMATION):
        """Cost of the cell under world point(s) ``(x, y)``; ``outside`` off the grid."""
        r, c = self.world_to_cell(x, y)
        ok = self.in_bounds(r, c)
        if np.ndim(ok) == 0:
            return int(self.data[r, c]) if ok else int(outside)
        out = np.full(np.shape(ok), outside, np.uint8)
        out[ok] = self.data[r[ok], c[ok]]
        return out

    # --- mutation ------------------------------------------------------------------
    def reset(self, bounds: CellBounds | None = None) -> None:
        """Set the cells in ``bounds`` (all cells when ``None``) to the default value."""
        if bounds is None:
            self.data.fill(self.default_value)
        elif not bounds.is_empty:
            self.data[bounds.slices] = self.default_value

    def update_origin(self, new_origin_x: float, new_origin_y: float) -> tuple[int, int]:
        """Move the window so its origin is near ``(new_origin_x, new_origin_y)``, keeping the
        cells that stay inside and setting the new ones to the default (Nav2 ``updateOrigin``).

        The origin moves by a whole number of cells; returns the shift ``(d_rows, d_cols)``.
        """
        dc = _cell_shift((new_origin_x - self.origin_x) / self.resolution)
        dr = _cell_shift((new_origin_y - self.origin_y) / self.resolution)
        if dr == 0 and dc == 0:
            return 0, 0
        h, w = self.shape
        new = np.full((h, w), self.default_value, np.uint8)
        # cell (r, c) of the new window is cell (r + dr, c + dc) of the old one
        r0, r1 = max(0, -dr), min(h, h - dr)
        c0, c1 = max(0, -dc), min(w, w - dc)
        if r0 < r1 and c0 < c1:
            new[r0:r1, c0:c1] = self.data[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        self.data = new
        self.origin_x += dc * self.resolution
        self.origin_y += dr * self.resolution
        return dr, dc

    def copy(self) -> Costmap2D:
        return Costmap2D(
            self.data.copy(), self.resolution, self.origin_x, self.origin_y, self.default_value
        )

    def __repr__(self) -> str:
        return (
            f"Costmap2D({self.height}x{self.width}, resolution={self.resolution}, "
            f"origin=({self.origin_x}, {self.origin_y}))"
        )


@dataclass(frozen=True, slots=True, eq=False)
class ScanObservation:
    """A lidar scan and the pose of its sensor in the costmap's frame at the scan's time."""

    scan: LaserScan
    sensor_pose: Pose2D


@runtime_checkable
class Layer(Protocol):
    """One costmap layer (Nav2 ``Layer``): keeps its own state, writes into the master grid."""

    name: str
    enabled: bool

    def match_size(self, master: Costmap2D) -> None:
        """The master grid was created, resized or moved (rolling window)."""

    def update_bounds(
        self,
        master: Costmap2D,
        robot_pose: Pose2D | None,
        observations: Sequence[ScanObservation],
        bounds: CellBounds,
    ) -> CellBounds:
        """Take in new data and return ``bounds`` grown by the cells this layer changed."""

    def update_costs(self, master: Costmap2D, bounds: CellBounds) -> None:
        """Write this layer's costs into ``master`` inside ``bounds``."""

    def reset(self) -> None:
        """Forget everything learnt since construction."""


def _as_observation(obs) -> ScanObservation:
    if isinstance(obs, ScanObservation):
        return obs
    try:
        scan, pose = obs
    except (TypeError, ValueError):
        raise ConfigError(
            "costmap observations must be ScanObservation or (LaserScan, Pose2D) pairs"
        ) from None
    if not isinstance(scan, LaserScan) or not isinstance(pose, Pose2D):
        raise ConfigError("costmap observations must be (LaserScan, Pose2D) pairs")
    return ScanObservation(scan, pose)


class LayeredCostmap:
    """A master :class:`Costmap2D` filled by ordered layers (Nav2 ``LayeredCostmap``).

    Parameters
    ----------
    master
        The grid the layers write into; its ``default_value`` is what a cell holds before
        any layer writes (``NO_INFORMATION`` when unknown space is tracked).
    layers
        Applied in order on every update; names must be unique.
    rolling
        When true the window is re-centred on the robot pose before every update.
    recentre
        m: a rolling window moves only once the robot is further than this from its centre
        (along either axis); 0 re-centres on every cell. Every move rewrites the whole
        window, so a few decimetres save most of that work at the cost of a slightly
        shorter view ahead.
    """

    def __init__(self, master: Costmap2D, layers: Sequence[Layer], *, rolling: bool = False,
                 recentre: float = 0.0):
        names = [layer.name for layer in layers]
        if len(set(names)) != len(names):
            raise ConfigError(f"costmap layer names must be unique, got {names}")
        if not (math.isfinite(recentre) and recentre >= 0.0):
            raise ConfigError(f"costmap recentre must be a finite number >= 0, got {recentre}")
        self._master = master
        self._layers = tuple(layers)
        self.rolling = bool(rolling)
        self.recentre = float(recentre)
        self._needs_full = True
        for layer in self._layers:
            layer.match_size(master)

    @property
    def costmap(self) -> Costmap2D:
        """The master grid (updated in place; replaced only by :meth:`resize`)."""
        return self._master

    @property
    def layers(self) -> tuple[Layer, ...]:
        return self._layers

    def layer(self, name: str) -> Layer:
        for layer in self._layers:
            if layer.name == name:
                return layer
        raise ConfigError(f"no costmap layer named {name!r}; have {[x.name for x in self._layers]}")

    def update(self, robot_pose: Pose2D | None = None, *observations) -> CellBounds:
        """Feed the robot pose and scans (``ScanObservation`` or ``(LaserScan, sensor_pose)``)
        to every layer and refresh the master grid; returns the window that was rewritten."""
        obs = tuple(_as_observation(o) for o in observations)
        master = self._master
        if self.rolling:
            if robot_pose is None:
                raise ConfigError("a rolling costmap needs the robot pose on every update")
            w, h = master.size_m
            ox, oy = robot_pose.x - w / 2.0, robot_pose.y - h / 2.0
            if (abs(ox - master.origin_x) <= self.recentre
                    and abs(oy - master.origin_y) <= self.recentre and not self._needs_full):
                ox, oy = master.origin_x, master.origin_y
            dr, dc = master.update_origin(ox, oy)
            if dr or dc:
                for layer in self._layers:
                    layer.match_size(master)
                self._needs_full = True
        bounds = CellBounds.full(master.shape) if self._needs_full else CellBounds.empty()
        for layer in self._layers:
            if layer.enabled:
                bounds = layer.update_bounds(master, robot_pose, obs, bounds)
        bounds = bounds.clipped(master.shape)
        if bounds.is_empty:
            return bounds
        master.reset(bounds)
        for layer in self._layers:
            if layer.enabled:
                layer.update_costs(master, bounds)
        self._needs_full = False
        return bounds

    @property
    def dirty(self) -> bool:
        """Whether the next update rewrites every cell (after a move, resize or clear)."""
        return self._needs_full

    def resize(self, rows: int, cols: int, resolution: float, origin_x: float, origin_y: float):
        """Give the master a new geometry (e.g. a growing SLAM map); layers follow."""
        self._master = Costmap2D.filled(
            rows, cols, resolution, origin_x, origin_y, self._master.default_value
        )
        for layer in self._layers:
            layer.match_size(self._master)
        self._needs_full = True

    def clear(self, names: Iterable[str] | None = None) -> None:
        """Forget the sensed obstacles (recovery "clear costmap"): call ``clear()`` on every
        layer that has one (or only on the named layers); the next update rewrites all cells."""
        wanted = None if names is None else set(names)
        for layer in self._layers:
            if wanted is not None and layer.name not in wanted:
                continue
            clear = getattr(layer, "clear", None)
            if callable(clear):
                clear()
        self._needs_full = True

    def reset(self) -> None:
        for layer in self._layers:
            layer.reset()
        self._master.reset()
        self._needs_full = True

    def mark_dirty(self) -> None:
        """Rewrite every cell on the next update (after changing a layer from outside)."""
        self._needs_full = True


def footprint_radii(
    robot: RobotModel | None = None, inscribed_radius: float | None = None
) -> tuple[float, float]:
    """``(inscribed, circumscribed)`` radii of the robot's footprint (a round body: both are
    the body radius); an explicit ``inscribed_radius`` wins over the robot model."""
    if inscribed_radius is not None:
        r = float(inscribed_radius)
    elif robot is not None:
        r = float(robot.body_radius)
    else:
        raise ConfigError("a costmap needs a robot model or an explicit inscribed_radius")
    if not (math.isfinite(r) and r >= 0.0):
        raise ConfigError(f"inscribed radius must be a non-negative number, got {r}")
    return r, r


def global_costmap(
    grid: OccupancyGrid,
    *,
    robot: RobotModel | None = None,
    inscribed_radius: float | None = None,
    static: StaticLayerParams | None = None,
    obstacle: ObstacleLayerParams | None = None,
    inflation: InflationLayerParams | None = None,
    keepout: Iterable = (),
    with_obstacle_layer: bool = True,
) -> LayeredCostmap:
    """The global costmap over a map: static → obstacle → keepout → inflation layers.

    ``keepout`` holds zones (polygons or two-point virtual walls, see
    :class:`~cleanbot.maps.layers.keepout.KeepoutZone`); they are placed before the inflation
    layer so that the robot's body, not only its centre, stays out of them.
    """
    from cleanbot.maps.layers.inflation import InflationLayer, InflationLayerParams
    from cleanbot.maps.layers.keepout import KeepoutLayer
    from cleanbot.maps.layers.obstacle import ObstacleLayer, ObstacleLayerParams
    from cleanbot.maps.layers.static import StaticLayer, StaticLayerParams

    inscribed, circumscribed = footprint_radii(robot, inscribed_radius)
    if grid.origin.theta != 0.0:
        raise MapError("costmaps need an axis-aligned map (origin yaw 0)")
    static = static or StaticLayerParams()
    default = NO_INFORMATION if static.track_unknown_space else FREE_SPACE
    master = Costmap2D.filled(
        grid.height, grid.width, grid.resolution, grid.origin.x, grid.origin.y, default
    )
    layers: list[Layer] = [StaticLayer(grid, static)]
    if with_obstacle_layer:
        layers.append(ObstacleLayer(obstacle or ObstacleLayerParams(), circumscribed))
    layers.append(KeepoutLayer(keepout))
    layers.append(InflationLayer(inflation or InflationLayerParams(), inscribed))
    costmap = LayeredCostmap(master, layers)
    costmap.update(None)
    return costmap


def local_costmap(
    *,
    robot: RobotModel | None = None,
    inscribed_radius: float | None = None,
    width: float = 3.0,
    height: float = 3.0,
    resolution: float = 0.05,
    static_map: OccupancyGrid | None = None,
    static: StaticLayerParams | None = None,
    obstacle: ObstacleLayerParams | None = None,
    inflation: InflationLayerParams | None = None,
    keepout: Iterable = (),
    track_unknown_space: bool = False,
    recentre: float = 0.0,
) -> LayeredCostmap:
    """A rolling ``width x height`` m window that follows the robot (Nav2 local costmap):
    [static →] obstacle → keepout → inflation layers. Call ``update(robot_pose, scans...)``;
    ``recentre`` is :class:`LayeredCostmap`'s."""
    from cleanbot.maps.layers.inflation import InflationLayer, InflationLayerParams
    from cleanbot.maps.layers.keepout import KeepoutLayer
    from cleanbot.maps.layers.obstacle import ObstacleLayer, ObstacleLayerParams
    from cleanbot.maps.layers.static import StaticLayer, StaticLayerParams

    inscribed, circumscribed = footprint_radii(robot, inscribed_radius)
    if not (width > 0 and height > 0 and resolution > 0):
        raise ConfigError("local costmap width, height and resolution must be positive")
    cols = max(1, int(round(width / resolution)))
    rows = max(1, int(round(height / resolution)))
    default = NO_INFORMATION if track_unknown_space else FREE_SPACE
    master = Costmap2D.filled(rows, cols, resolution, -width / 2.0, -height / 2.0, default)
    layers: list[Layer] = []
    if static_map is not None:
        layers.append(StaticLayer(static_map, static or StaticLayerParams()))
    obstacle = obstacle or ObstacleLayerParams(track_unknown_space=track_unknown_space)
    layers.append(ObstacleLayer(obstacle, circumscribed))
    layers.append(KeepoutLayer(keepout))
    layers.append(InflationLayer(inflation or InflationLayerParams(), inscribed))
    return LayeredCostmap(master, layers, rolling=True, recentre=recentre)
