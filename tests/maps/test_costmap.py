"""Costmap2D geometry, the layered update cycle, global and rolling local costmaps."""

import math

import numpy as np
import pytest

from cleanbot.core.errors import ConfigError, MapError
from cleanbot.core.geometry import Pose2D
from cleanbot.core.types import LaserScan
from cleanbot.maps.costmap import (
    CellBounds,
    Costmap2D,
    LayeredCostmap,
    footprint_radii,
    global_costmap,
    local_costmap,
)
from cleanbot.maps.grid import OccupancyGrid


def test_world_cell_round_trip_and_cost_at():
    cm = Costmap2D(np.arange(12, dtype=np.uint8).reshape(3, 4), 0.5, origin_x=-1.0, origin_y=2.0)
    assert cm.world_to_cell(-1.0, 2.0) == (0, 0)
    assert cm.world_to_cell(0.99, 3.49) == (2, 3)
    assert cm.cell_to_world(2, 3) == (0.75, 3.25)
    assert cm.cost_at(0.75, 3.25) == 11
    assert cm.cost_at(-1.01, 2.0) == 255
    assert cm.cost_at(np.array([-0.9, 5.0]), np.array([2.1, 2.1]), outside=7).tolist() == [0, 7]
    assert cm.size_m == (2.0, 1.5)


def test_bad_costmaps_raise_map_error():
    with pytest.raises(MapError):
        Costmap2D(np.zeros((0, 3), np.uint8), 0.05)
    with pytest.raises(MapError):
        Costmap2D(np.zeros((2, 2), np.uint8), 0.0)
    with pytest.raises(MapError):
        Costmap2D(np.full((2, 2), 300), 0.05)


def test_update_origin_keeps_overlap():
    cm = Costmap2D(np.arange(16, dtype=np.uint8).reshape(4, 4), 1.0, default_value=200)
    assert cm.update_origin(1.2, -1.0) == (-1, 1)  # int() truncation as in Nav2
    assert (cm.origin_x, cm.origin_y) == (1.0, -1.0)
    assert cm.data.tolist() == [
        [200, 200, 200, 200],
        [1, 2, 3, 200],
        [5, 6, 7, 200],
        [9, 10, 11, 200],
    ]


def test_cell_bounds_algebra():
    b = CellBounds.empty().include(2, 3, 4, 4)
    assert (b.r0, b.r1, b.c0, b.c1) == (2, 4, 4, 5)
    assert b.expanded(3).clipped((5, 6)) == CellBounds(0, 5, 1, 6)
    assert CellBounds.empty().is_empty and CellBounds.empty().expanded(3).is_empty
    assert CellBounds(0, 2, 0, 2).clipped((5, 5)).union(CellBounds(4, 5, 4, 5)) == CellBounds(
        0, 5, 0, 5
    )


def test_footprint_radii_need_a_source():
    assert footprint_radii(inscribed_radius=0.2) == (0.2, 0.2)
    with pytest.raises(ConfigError):
        footprint_radii()


def test_global_costmap_pinned():
    """Static + inflation on a 7x7 map: one wall cell, one unknown row (exact values)."""
    data = np.zeros((7, 7), np.int8)
    data[3, 3] = 100
    data[6, :] = -1
    cm = global_costmap(
        OccupancyGrid(data, 0.05), inscribed_radius=0.1, with_obstacle_layer=False
    ).costmap
    assert cm.data.tolist() == [
        [82, 112, 140, 152, 140, 112, 82],
        [112, 166, 223, 253, 223, 166, 112],
        [140, 223, 253, 253, 253, 223, 140],
        [152, 253, 253, 254, 253, 253, 152],
        [140, 223, 253, 253, 253, 223, 140],
        [112, 166, 223, 253, 223, 166, 112],
        [255, 255, 255, 255, 255, 255, 255],
    ]


def test_layer_names_must_be_unique():
    from cleanbot.maps.layers import KeepoutLayer

    master = Costmap2D.filled(3, 3, 0.1)
    with pytest.raises(ConfigError):
        LayeredCostmap(master, [KeepoutLayer(name="a"), KeepoutLayer(name="a")])


def _ring_scan(n=90, r=0.5):
    return LaserScan(np.full(n, r), 0.0, 2 * math.pi / n, 0.12, 3.5)


def test_rolling_local_costmap_follows_robot_and_keeps_marks():
    lc = local_costmap(inscribed_radius=0.1, width=2.0, height=2.0, resolution=0.05)
    pose = Pose2D(5.0, 5.0)
    lc.update(pose, (_ring_scan(), pose))
    cm = lc.costmap
    assert cm.shape == (40, 40)
    assert (cm.origin_x, cm.origin_y) == pytest.approx((4.0, 4.0))
    assert cm.cost_at(5.5, 5.0) == 254  # a hit of the ring
    assert lc.layer("obstacles").grid.cost_at(5.2, 5.0) == 0  # raytraced free
    assert 0 < cm.cost_at(5.2, 5.0) < 253  # inflated by the ring, not blocked
    # move 0.3 m right without new scans: the marks stay where they were in the world
    lc.update(Pose2D(5.3, 5.0))
    assert (cm.origin_x, cm.origin_y) == pytest.approx((4.3, 4.0))
    assert cm.cost_at(5.5, 5.0) == 254
    assert cm.cost_at(4.5, 5.0) == 254
    lc.clear()
    lc.update(Pose2D(5.3, 5.0))
    assert int(cm.data.max()) == 0


def test_rolling_window_moves_only_past_its_recentre_distance():
    lc = local_costmap(inscribed_radius=0.1, width=2.0, height=2.0, resolution=0.05,
                       recentre=0.25)
    cm = lc.costmap
    lc.update(Pose2D(5.0, 5.0))
    assert (cm.origin_x, cm.origin_y) == pytest.approx((4.0, 4.0))
    for x, y, origin in ((5.2, 4.8, (4.0, 4.0)), (5.3, 4.8, (4.3, 3.8)),
                         (5.1, 4.8, (4.3, 3.8)), (5.0, 5.1, (4.0, 4.1))):
        lc.update(Pose2D(x, y))
        assert (cm.origin_x, cm.origin_y) == pytest.approx(origin)
    with pytest.raises(ConfigError):
        local_costmap(inscribed_radius=0.1, recentre=-0.1)


def test_rolling_costmap_needs_pose():
    lc = local_costmap(inscribed_radius=0.1)
    with pytest.raises(ConfigError):
        lc.update(None)


def test_bad_observation_rejected():
    cm = global_costmap(OccupancyGrid(np.zeros((4, 4), np.int8), 0.05), inscribed_radius=0.1)
    with pytest.raises(ConfigError):
        cm.update(Pose2D(), "not a scan")


def test_global_costmap_update_only_rewrites_dirty_window():
    data = np.zeros((200, 200), np.int8)
    cm = global_costmap(OccupancyGrid(data, 0.05), inscribed_radius=0.165)
    pose = Pose2D(5.0, 5.0)
    bounds = cm.update(pose, (LaserScan(np.array([0.5]), 0.0, 0.1, 0.12, 3.5), pose))
    assert not bounds.is_empty
    assert bounds.r1 - bounds.r0 < 60 and bounds.c1 - bounds.c0 < 60
    assert cm.costmap.cost_at(5.5, 5.0) == 254
    assert cm.update(None).is_empty  # nothing new: nothing rewritten
    again = cm.update(pose)  # only the footprint clearing and its inflation
    assert again.r1 - again.r0 <= 2 * (4 + 11) + 1
