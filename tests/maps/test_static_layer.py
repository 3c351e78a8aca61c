"""Static layer: map values to costs, aligned copy and resampling into a rolling window."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import Pose2D
from cleanbot.core.types import LaserScan
from cleanbot.maps.costmap import (
    CellBounds,
    Costmap2D,
    LayeredCostmap,
    ScanObservation,
    global_costmap,
)
from cleanbot.maps.grid import OccupancyGrid
from cleanbot.maps.layers.static import StaticLayer, StaticLayerParams


def _grid():
    data = np.array([[0, 100, -1], [50, 0, 0]], np.int8)
    return OccupancyGrid(data, 0.5, Pose2D(1.0, 2.0))


def test_aligned_copy():
    master = Costmap2D.filled(2, 3, 0.5, 1.0, 2.0)
    cm = LayeredCostmap(master, [StaticLayer(_grid())])
    cm.update(None)
    assert cm.costmap.data.tolist() == [[0, 254, 255], [0, 0, 0]]


def test_non_trinary_and_untracked_unknown():
    master = Costmap2D.filled(2, 3, 0.5, 1.0, 2.0)
    p = StaticLayerParams(trinary_costmap=False, track_unknown_space=False)
    cm = LayeredCostmap(master, [StaticLayer(_grid(), p)])
    cm.update(None)
    assert cm.costmap.data.tolist() == [[0, 254, 0], [127, 0, 0]]


def test_resampled_into_an_offset_window():
    # a 4x4 window at 0.25 m whose lower-left corner is 0.5 m left of the map
    master = Costmap2D.filled(4, 4, 0.25, 0.5, 2.0)
    cm = LayeredCostmap(master, [StaticLayer(_grid())])
    cm.update(None)
    assert cm.costmap.data.tolist() == [
        [255, 255, 0, 0],
        [255, 255, 0, 0],
        [255, 255, 0, 0],
        [255, 255, 0, 0],
    ]


def test_set_map_rewrites_on_next_update():
    master = Costmap2D.filled(2, 3, 0.5, 1.0, 2.0)
    layer = StaticLayer(_grid())
    cm = LayeredCostmap(master, [layer])
    cm.update(None)
    assert cm.update(None).is_empty
    new = _grid()
    new.data[0, 0] = 100
    layer.set_map(new)
    assert cm.update(None) == CellBounds(0, 1, 0, 1)  # only the changed cell is rewritten
    assert cm.costmap.data[0, 0] == 254
    moved = OccupancyGrid(new.data.copy(), 0.5, Pose2D(1.5, 2.0))  # another geometry
    layer.set_map(moved)
    assert cm.update(None) == CellBounds.full((2, 3))


def _room(rng):
    data = np.zeros((40, 50), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    data[rng.random(data.shape) < 0.05] = 100
    data[rng.random(data.shape) < 0.05] = -1
    return OccupancyGrid(data, 0.05, Pose2D(-0.3, 0.2))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), updates=st.lists(st.integers(1, 3), min_size=1,
                                                     max_size=3),
       radius=st.sampled_from([0.0, 0.55]))
def test_a_redrawn_map_costs_the_same_as_a_fresh_costmap(seed, updates, radius):
    # (inflation radius 0: the rewritten box is exactly the changed cells' box)
    from cleanbot.maps.layers.inflation import InflationLayerParams

    rng = np.random.default_rng(seed)
    grid = _room(rng)
    infl = InflationLayerParams(inflation_radius=radius)
    cm = global_costmap(grid, inscribed_radius=0.1, inflation=infl)
    scan = LaserScan(np.full(90, 0.4), -np.pi, 2 * np.pi / 90, 0.05, 3.5)
    at = Pose2D(0.4, 0.8)
    cm.update(at, ScanObservation(scan, at))
    for n in updates:  # patches of the map change, as SLAM redraws it, n times an update
        for _ in range(n):
            new = grid.data.copy()
            r, c = rng.integers(1, 36), rng.integers(1, 46)
            new[r:r + 3, c:c + 3] = rng.choice(np.array([0, 100, -1], np.int8), (3, 3))
            grid = OccupancyGrid(new, grid.resolution, grid.origin)
            cm.layer("static").set_map(grid)
        cm.update(at)
    fresh = global_costmap(grid, inscribed_radius=0.1, inflation=infl)
    fresh.update(at, ScanObservation(scan, at))
    np.testing.assert_array_equal(cm.costmap.data, fresh.costmap.data)


def test_param_validation():
    with pytest.raises(ConfigError):
        StaticLayerParams(lethal_cost_threshold=101)
