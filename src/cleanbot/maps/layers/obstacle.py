"""The obstacle layer (Nav2 ``ObstacleLayer``): lidar hits marked, free space raytraced clear.

Per update, every beam of every scan first clears the cells from the sensor to its end
point (Bresenham line between cell indices, end cell included, at most
``raytrace_max_range`` long, the part nearer than ``raytrace_min_range`` skipped); then every
hit nearer than ``obstacle_max_range`` (and not nearer than ``obstacle_min_range``) marks
its cell lethal. A beam that saw nothing (``inf``, or a reading at ``range_max``) clears up
to ``range_max`` and marks nothing; readings below ``range_min`` (``nan``) are ignored.
Marks stay until a later beam clears them or :meth:`ObstacleLayer.clear` is called. With
``footprint_clearing_enabled`` the cells under the robot are set free after marking.

With :meth:`ObstacleLayer.ignore_hits_near` given the static map, beams whose end point
lies within a tolerance of an occupied map cell's centre mark nothing (they still clear
the cells they crossed): a wall face on a cell border is hit a centimetre in front of it
or behind it at random (range noise), and without this the free cell in front of every
wall keeps being marked, pushing the robot a cell further from every wall than the map
requires. A mark left in front of a wall all the same (by a pose error, or a person who
walked on) is wiped by the next beams that cross it to the wall. People, pets and moved
chairs go through unchanged.

The layer combines into the master with Nav2's "maximum" rule: unknown layer cells leave
the master alone, known ones replace an unknown master cell or raise it.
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
from cleanbot.maps.costs import FREE_SPACE, LETHAL_OBSTACLE, NO_INFORMATION
from cleanbot.maps.grid import copy_overlap
from cleanbot.maps.layers.inflation import cell_distance

__all__ = ["ObstacleLayerParams", "ObstacleLayer", "raytrace_line"]


@dataclass(frozen=True, kw_only=True)
class ObstacleLayerParams:
    """Nav2 obstacle-layer parameters (same names and defaults)."""

    obstacle_max_range: float = 2.5
    obstacle_min_range: float = 0.0
    raytrace_max_range: float = 3.0
    raytrace_min_range: float = 0.0
    track_unknown_space: bool = True
    footprint_clearing_enabled: bool = True

    def __post_init__(self) -> None:
        for name in (
            "obstacle_max_range", "obstacle_min_range", "raytrace_max_range", "raytrace_min_range"
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ConfigError(f"{name} must be a finite number >= 0, got {v}")
        if self.obstacle_min_range > self.obstacle_max_range:
            raise ConfigError("obstacle_min_range must not exceed obstacle_max_range")
        if self.raytrace_min_range > self.raytrace_max_range:
            raise ConfigError("raytrace_min_range must not exceed raytrace_max_range")


@njit(cache=True)
def _bresenham(grid, x0, y0, x1, y1, max_length, min_length, value, box):
    """Nav2 ``raytraceLine`` + ``bresenham2D`` between cells (x0, y0) and (x1, y1) (col, row)."""
    dx_full = x1 - x0
    dy_full = y1 - y0
    dist = math.sqrt(dx_full * dx_full + dy_full * dy_full)
    if dist < min_length:
        return
    if dist > 0.0:
        x = int(x0 + dx_full / dist * min_length)
        y = int(y0 + dy_full / dist * min_length)
    else:
        x = x0
        y = y0
    dx = x1 - x
    dy = y1 - y
    adx = abs(dx)
    ady = abs(dy)
    sx = 1 if dx > 0 else -1
    sy = 1 if dy > 0 else -1
    scale = 1.0 if dist == 0.0 else min(1.0, max_length / dist)
    if adx >= ady:
        end = min(int(scale * adx), adx)
        err = adx // 2
        for _ in range(end):
            _put(grid, box, y, x, value)
            x += sx
            err += ady
            if err >= adx:
                y += sy
                err -= adx
    else:
        end = min(int(scale * ady), ady)
        err = ady // 2
        for _ in range(end):
            _put(grid, box, y, x, value)
            y += sy
            err += adx
            if err >= ady:
                x += sx
                err -= ady
    _put(grid, box, y, x, value)


@njit(cache=True)
def _put(grid, box, r, c, value):
    """Set one cell; ``box`` grows only over cells whose value changed, so that the
    costmap recomputes (and re-inflates) only where the layer really changed."""
    if grid[r, c] != value:
        grid[r, c] = value
        _touch(box, r, c)


@njit(cache=True)
def _touch(box, r, c):
    if r < box[0]:
        box[0] = r
    if r > box[1]:
        box[1] = r
    if c < box[2]:
        box[2] = c
    if c > box[3]:
        box[3] = c


@njit(cache=True)
def _clear_rays(grid, ox, oy, ex, ey, max_length, min_length, free_value, box):
    """Raytrace free space from (ox, oy) to every (ex[i], ey[i]) (continuous cell coords)."""
    h, w = grid.shape
    if not (0.0 <= ox < w and 0.0 <= oy < h):
        return
    x0 = int(ox)
    y0 = int(oy)
    eps = 1e-6
    for i in range(ex.shape[0]):
        wx = ex[i]
        wy = ey[i]
        a = wx - ox
        b = wy - oy
        # clip the end point to the grid (Nav2 raytraceFreespace)
        if wx < 0.0:
            t = (0.0 - ox) / a
            wx = 0.0
            wy = oy + b * t
        if wy < 0.0:
            t = (0.0 - oy) / b
            wx = ox + a * t
            wy = 0.0
        if wx > w:
            t = (w - ox) / a
            wx = w - eps
            wy = oy + b * t
        if wy > h:
            t = (h - oy) / b
            wx = ox + a * t
            wy = h - eps
        if not (0.0 <= wx < w and 0.0 <= wy < h):
            continue
        _bresenham(grid, x0, y0, int(wx), int(wy), max_length, min_length, free_value, box)


@njit(cache=True)
def _mark(grid, ex, ey, value, box):
    h, w = grid.shape
    for i in range(ex.shape[0]):
        if 0.0 <= ex[i] < w and 0.0 <= ey[i] < h:
            _put(grid, box, int(ey[i]), int(ex[i]), value)


@njit(cache=True)
def _clear_disc(grid, ox, oy, res, px, py, rad, r0, r1, c0, c1, value):
    """Set ``value`` on the cells of rows ``r0 .. r1 - 1`` and columns ``c0 .. c1 - 1`` whose
    centre lies within ``rad`` of ``(px, py)``; true when any cell changed."""
    changed = False
    rad2 = rad * rad
    for r in range(r0, r1):
        y = oy + (r + 0.5) * res
        for c in range(c0, c1):
            x = ox + (c + 0.5) * res
            if (x - px) ** 2 + (y - py) ** 2 <= rad2 and grid[r, c] != value:
                grid[r, c] = value
                changed = True
    return changed


@njit(cache=True)
def _mask_at(mask, mx, my):
    """``mask`` at the cells under the continuous map coordinates ``(mx, my)`` (false
    outside the grid)."""
    h, w = mask.shape
    out = np.zeros(mx.shape[0], np.bool_)
    for i in range(mx.shape[0]):
        if not (math.isfinite(mx[i]) and math.isfinite(my[i])):
            continue
        c = math.floor(mx[i])
        r = math.floor(my[i])
        if 0 <= r < h and 0 <= c < w:
            out[i] = mask[int(r), int(c)]
    return out


def raytrace_line(
    grid: np.ndarray,
    start_rc: tuple[int, int],
    end_rc: tuple[int, int],
    value: int,
    max_length: float = 1e18,
    min_length: float = 0.0,
) -> None:
    """Set ``value`` on the Bresenham line of cells from ``start_rc`` to ``end_rc`` (inclusive),
    at most ``max_length`` cells long (Nav2 ``raytraceLine``); ``grid`` is changed in place.

    >>> g = np.zeros((3, 5), np.uint8); raytrace_line(g, (0, 0), (2, 4), 1); g.tolist()
    [[1, 0, 0, 0, 0], [0, 1, 1, 0, 0], [0, 0, 0, 1, 1]]
    """
    box = np.array([1 << 62, -(1 << 62), 1 << 62, -(1 << 62)], np.int64)
    _bresenham(
        grid, int(start_rc[1]), int(start_rc[0]), int(end_rc[1]), int(end_rc[0]),
        float(max_length), float(min_length), value, box,
    )


class ObstacleLayer:
    """Lidar obstacles with marking and raytrace clearing, kept in the layer's own grid.

    Parameters
    ----------
    params
        Ranges and unknown-space handling.
    footprint_radius
        Radius of the robot's footprint (its circumscribed radius) for footprint clearing.
    """

    def __init__(
        self,
        params: ObstacleLayerParams | None = None,
        footprint_radius: float = 0.0,
        *,
        name: str = "obstacles",
    ):
        self.name = name
        self.enabled = True
        self.params = params or ObstacleLayerParams()
        self.footprint_radius = float(footprint_radius)
        self._default = NO_INFORMATION if self.params.track_unknown_space else FREE_SPACE
        self.grid: Costmap2D | None = None
        self._static = None  # (grid, cells within the tolerance of an occupied centre)

    def ignore_hits_near(self, static_map, tolerance: float | None = None) -> None:
        """Let beams ending within ``tolerance`` m (default 1.2 cells) of the centre of an
        occupied cell of ``static_map`` (an :class:`~cleanbot.maps.grid.OccupancyGrid`, in
        the costmap's frame) mark nothing; they still clear the cells they crossed.
        ``None`` as the map switches the filter off."""
        if static_map is None:
            self._static = None
            return
        from scipy import ndimage

        occ = static_map.occupied_mask()
        dist = (ndimage.distance_transform_edt(~occ) * static_map.resolution if occ.any()
                else np.full(occ.shape, np.inf))
        tol = 1.2 * static_map.resolution if tolerance is None else float(tolerance)
        if not (math.isfinite(tol) and tol >= 0.0):
            raise ConfigError(f"static hit tolerance must be >= 0, got {tol}")
        self._static = (static_map, np.ascontiguousarray(dist <= tol))

    def _near_static(self, wx: np.ndarray, wy: np.ndarray) -> np.ndarray:
        grid, near = self._static
        mx, my = grid.world_to_map(wx, wy)
        return _mask_at(near, np.ascontiguousarray(mx, dtype=np.float64),
                        np.ascontiguousarray(my, dtype=np.float64))

    # --- geometry ---------------------------------------------------------------------
    def match_size(self, master: Costmap2D) -> None:
        g = self.grid
        if g is not None and g.shape == master.shape and g.resolution == master.resolution:
            g.update_origin(master.origin_x, master.origin_y)
            g.origin_x, g.origin_y = master.origin_x, master.origin_y
            return
        new = Costmap2D.filled(
            master.height, master.width, master.resolution,
            master.origin_x, master.origin_y, self._default,
        )
        if g is not None and abs(g.resolution - master.resolution) < 1e-12:
            copy_overlap(g.data, (g.origin_x, g.origin_y), new.data,
                         (new.origin_x, new.origin_y), new.resolution)
        self.grid = new

    # --- data -------------------------------------------------------------------------
    def _beams(self, obs: ScanObservation, grid: Costmap2D):
        scan = obs.scan
        r = np.asarray(scan.ranges, dtype=float)
        a = scan.angle_min + scan.angle_increment * np.arange(len(r))
        with np.errstate(invalid="ignore"):
            hit = np.isfinite(r) & (r >= scan.range_min) & (r < scan.range_max)
            no_hit = np.isposinf(r) | (np.isfinite(r) & (r >= scan.range_max))
        p = self.params
        mark = hit & (r < p.obstacle_max_range) & (r >= p.obstacle_min_range)
        clear = hit | no_hit
        rr = np.where(hit, r, scan.range_max)
        pose = obs.sensor_pose
        th = pose.theta + a
        wx = pose.x + rr * np.cos(th)
        wy = pose.y + rr * np.sin(th)
        if self._static is not None and hit.any():
            # the map's own walls seen again mark nothing, but they still clear the cells
            # their beams crossed: a stale mark in front of a wall (left by a pose error
            # or a person who walked on) is wiped by the next beams that pass through it
            mark &= ~(hit & self._near_static(wx, wy))
        mx, my = grid.world_to_map(wx, wy)
        ox, oy = grid.world_to_map(pose.x, pose.y)
        return float(ox), float(oy), mx, my, clear, mark

    def update_bounds(
        self,
        master: Costmap2D,
        robot_pose: Pose2D | None,
        observations: Sequence[ScanObservation],
        bounds: CellBounds,
    ) -> CellBounds:
        grid = self.grid
        if grid is None:
            self.match_size(master)
            grid = self.grid
        p = self.params
        res = grid.resolution
        box = np.array([1 << 62, -(1 << 62), 1 << 62, -(1 << 62)], np.int64)
        beams = [self._beams(o, grid) for o in observations]
        max_len = float(cell_distance(p.raytrace_max_range, res))
        min_len = float(cell_distance(p.raytrace_min_range, res))
        for ox, oy, mx, my, clear, _ in beams:
            _clear_rays(
                grid.data, ox, oy, np.ascontiguousarray(mx[clear]),
                np.ascontiguousarray(my[clear]), max_len, min_len, FREE_SPACE, box,
            )
        for _, _, mx, my, _, mark in beams:
            _mark(
                grid.data, np.ascontiguousarray(mx[mark]), np.ascontiguousarray(my[mark]),
                LETHAL_OBSTACLE, box,
            )
        if box[0] <= box[1]:
            bounds = bounds.include(box[0], box[1], box[2], box[3])
        if robot_pose is not None and p.footprint_clearing_enabled and self.footprint_radius > 0:
            bounds = bounds.union(self._clear_footprint(grid, robot_pose))
        return bounds

    def _clear_footprint(self, grid: Costmap2D, pose: Pose2D) -> CellBounds:
        rad = self.footprint_radius
        r0, c0 = grid.world_to_cell(pose.x - rad, pose.y - rad)
        r1, c1 = grid.world_to_cell(pose.x + rad, pose.y + rad)
        b = CellBounds(r0, r1 + 1, c0, c1 + 1).clipped(grid.shape)
        if b.is_empty:
            return b
        if not _clear_disc(grid.data, grid.origin_x, grid.origin_y, grid.resolution, pose.x,
                           pose.y, rad, b.r0, b.r1, b.c0, b.c1, FREE_SPACE):
            return CellBounds.empty()  # nothing under the robot to clear: nothing changed
        return b

    def update_costs(self, master: Costmap2D, bounds: CellBounds) -> None:
        if bounds.is_empty or self.grid is None:
            return
        layer = self.grid.data[bounds.slices]
        window = master.data[bounds.slices]
        take = (layer != NO_INFORMATION) & ((window == NO_INFORMATION) | (window < layer))
        window[take] = layer[take]

    def clear(self) -> None:
        """Forget every mark and every cleared cell (recovery "clear costmap")."""
        if self.grid is not None:
            self.grid.reset()

    def reset(self) -> None:
        self.clear()
