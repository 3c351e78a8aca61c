"""Obstacle layer: marking and raytrace clearing pinned on a tiny grid (Nav2 semantics)."""

import math

import numpy as np
import pytest

from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import Pose2D
from cleanbot.core.types import LaserScan
from cleanbot.maps.costmap import CellBounds, Costmap2D, LayeredCostmap, ScanObservation
from cleanbot.maps.layers.obstacle import ObstacleLayer, ObstacleLayerParams, raytrace_line

U, F, L = 255, 0, 254


def _costmap(**kw):
    master = Costmap2D.filled(6, 8, 0.1)  # 0.8 m x 0.6 m, unknown everywhere
    layer = ObstacleLayer(ObstacleLayerParams(**kw), footprint_radius=0.0)
    return LayeredCostmap(master, [layer]), layer


def _scan(ranges, angle_min=0.0, inc=math.pi / 2, range_max=0.6):
    return LaserScan(np.asarray(ranges, float), angle_min, inc, 0.05, range_max)


SENSOR = Pose2D(0.05, 0.25)  # centre of cell (row 2, col 0)


def test_hit_marks_and_beam_clears_pinned():
    cm, _ = _costmap()
    # beam 0 along +x hits at 0.5 m; beam 1 (+y) sees nothing (inf) within 0.6 m;
    # beam 2 (-x) is below range_min (nan): ignored; beam 3 (-y) hits at 0.2 m
    cm.update(None, ScanObservation(_scan([0.5, np.inf, np.nan, 0.2]), SENSOR))
    assert cm.costmap.data.tolist() == [
        [L, U, U, U, U, U, U, U],
        [F, U, U, U, U, U, U, U],
        [F, F, F, F, F, L, U, U],
        [F, U, U, U, U, U, U, U],
        [F, U, U, U, U, U, U, U],
        [F, U, U, U, U, U, U, U],
    ]


def test_marks_persist_until_a_beam_clears_them():
    cm, layer = _costmap()
    cm.update(None, (_scan([0.5]), SENSOR))
    assert cm.costmap.data[2].tolist() == [F, F, F, F, F, L, U, U]
    cm.update(None, (_scan([np.inf], angle_min=math.pi / 2), SENSOR))  # looks elsewhere
    assert cm.costmap.data[2].tolist() == [F, F, F, F, F, L, U, U]
    cm.update(None, (_scan([0.7], range_max=1.0), SENSOR))  # the obstacle moved away
    assert cm.costmap.data[2].tolist() == [F, F, F, F, F, F, F, L]
    cm.clear()
    cm.update(None)
    assert np.all(cm.costmap.data == U)
    assert layer.grid is not None and np.all(layer.grid.data == U)


def test_ranges_limit_marking_and_clearing():
    cm, _ = _costmap(obstacle_max_range=0.4, raytrace_max_range=0.3)
    cm.update(None, (_scan([0.5]), SENSOR))
    # too far to mark; cleared only ceil(0.3 / 0.1) = 3 cells beyond the sensor's cell
    assert cm.costmap.data[2].tolist() == [F, F, F, F, U, U, U, U]
    cm2, _ = _costmap(obstacle_min_range=0.3)
    cm2.update(None, (_scan([0.2, 0.5], inc=0.0), SENSOR))
    assert cm2.costmap.data[2].tolist() == [F, F, F, F, F, L, U, U]


def test_clearing_is_clipped_to_the_grid_and_outside_hits_ignored():
    cm, _ = _costmap()
    cm.update(None, (_scan([2.0], range_max=3.0), SENSOR))  # hit 1.2 m beyond the right edge
    assert cm.costmap.data[2].tolist() == [F] * 8
    assert int((cm.costmap.data == L).sum()) == 0
    # a sensor outside the grid: no clearing, but hits inside still mark
    cm2, _ = _costmap()
    cm2.update(None, (_scan([0.4]), Pose2D(-0.2, 0.25)))
    assert cm2.costmap.data[2].tolist() == [U, U, L, U, U, U, U, U]


def test_obstacle_layer_never_lowers_static_costs_and_reveals_unknown():
    from cleanbot.maps.grid import OccupancyGrid
    from cleanbot.maps.layers.static import StaticLayer

    data = np.full((6, 8), -1, np.int8)
    data[2, 3] = 100  # a wall the lidar does not see (e.g. glass)
    master = Costmap2D.filled(6, 8, 0.1)
    cm = LayeredCostmap(
        master,
        [StaticLayer(OccupancyGrid(data, 0.1)), ObstacleLayer(ObstacleLayerParams(), 0.0)],
    )
    cm.update(None, (_scan([0.5]), SENSOR))
    assert cm.costmap.data[2].tolist() == [F, F, F, L, F, L, U, U]


def test_footprint_clearing_frees_the_robot_cells():
    master = Costmap2D.filled(6, 8, 0.1)
    layer = ObstacleLayer(ObstacleLayerParams(), footprint_radius=0.12)
    cm = LayeredCostmap(master, [layer])
    robot = Pose2D(0.45, 0.35)
    cm.update(None, (_scan([0.4]), SENSOR))  # marks cell (2, 4) under the robot
    assert cm.costmap.data[2, 4] == L
    cm.update(robot)
    assert cm.costmap.data[2, 4] == F
    assert cm.costmap.data[3, 4] == F and cm.costmap.data[3, 3] == F


def test_bresenham_matches_nav2_and_respects_max_length():
    g = np.zeros((1, 8), np.uint8)
    raytrace_line(g, (0, 0), (0, 7), 1, max_length=3)
    assert g.tolist() == [[1, 1, 1, 1, 0, 0, 0, 0]]
    g = np.zeros((4, 4), np.uint8)
    raytrace_line(g, (3, 0), (0, 3), 1)
    assert g.tolist() == [[0, 0, 0, 1], [0, 0, 1, 0], [0, 1, 0, 0], [1, 0, 0, 0]]


def test_params_are_validated():
    with pytest.raises(ConfigError):
        ObstacleLayerParams(obstacle_max_range=-1.0)
    with pytest.raises(ConfigError):
        ObstacleLayerParams(raytrace_min_range=4.0, raytrace_max_range=3.0)
    p = ObstacleLayerParams()
    assert (p.obstacle_max_range, p.raytrace_max_range) == (2.5, 3.0)


def _layer_before_a_wall():
    """An obstacle layer (and its master) that ignores hits on the static map's wall, the
    cells from x = 0.45 m to 0.5 m."""
    from cleanbot.maps.grid import OccupancyGrid

    occ = np.zeros((12, 12), bool)
    occ[:, 9] = True
    static = OccupancyGrid.from_masks(occ, 0.05, Pose2D(0.0, 0.0))
    layer = ObstacleLayer(ObstacleLayerParams(), 0.0)
    cm = Costmap2D.filled(12, 12, 0.05, 0.0, 0.0, 255)
    layer.match_size(cm)
    layer.ignore_hits_near(static)
    return layer, cm


def test_hits_on_the_static_map_walls_can_be_ignored():
    layer, cm = _layer_before_a_wall()
    # one beam hits 1 cm in front of the wall (noise), one hits a person at x = 0.2 m
    scan = _scan([0.43 - 0.1, 0.1], angle_min=0.0, inc=math.pi / 2, range_max=2.0)
    obs = ScanObservation(scan, Pose2D(0.1, 0.325, 0.0))
    layer.update_bounds(cm, None, [obs], CellBounds.empty())
    g = layer.grid.data
    assert g[6, 8] != 254  # the wall's own hit marks nothing ...
    assert g[6, 5] == 0  # ... but clears the cells its beam crossed
    assert g[8, 2] == 254  # the person's hit is marked


def test_a_stale_mark_in_front_of_a_wall_is_wiped_by_the_beams_that_cross_it():
    layer, cm = _layer_before_a_wall()
    # a beam that ended 8 cm in front of the wall (a pose error) marked the cell at x 0.35
    stale = ScanObservation(_scan([0.27], angle_min=0.0, inc=1.0, range_max=2.0),
                            Pose2D(0.1, 0.325, 0.0))
    layer.update_bounds(cm, None, [stale], CellBounds.empty())
    assert layer.grid.data[6, 7] == 254
    # the next beam along the same line reaches the wall (its hit is the map's own)
    wall = ScanObservation(_scan([0.345], angle_min=0.0, inc=1.0, range_max=2.0),
                           Pose2D(0.1, 0.325, 0.0))
    layer.update_bounds(cm, None, [wall], CellBounds.empty())
    assert layer.grid.data[6, 7] == 0
    assert layer.grid.data[6, 9] != 254
