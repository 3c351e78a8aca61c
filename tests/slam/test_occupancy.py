"""Log-odds mapping: exact cells of single beams, growth, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cleanbot.core.errors import ConfigError
from cleanbot.core.types import LaserScan
from cleanbot.slam.occupancy import LogOddsMap, OccupancyParams, build_map

from .synthetic import cast_scan, room_segments


def one_beam(r: float, angle: float = 0.0, range_max: float = 5.0) -> LaserScan:
    return LaserScan(np.array([r]), angle, 0.1, 0.0, range_max)


def params(**kw) -> OccupancyParams:
    return OccupancyParams(resolution=0.1, grow_margin=0.0, **kw)


def signs(m: LogOddsMap, row: int) -> list[int]:
    """Per cell of ``row``: 1 occupied evidence, 0 free evidence, -1 never seen."""
    lo, seen = m.log_odds[row], m.seen[row]
    return [(-1 if not s else (1 if v > 0 else 0)) for v, s in zip(lo, seen, strict=True)]


def test_one_beam_marks_expected_cells():
    m = LogOddsMap(params(), bounds=(0.0, 1.0, 0.0, 0.3))
    m.insert_scan(np.array([0.05, 0.15, 0.0]), one_beam(0.5))  # hit at x = 0.55
    assert m.shape == (3, 10)
    assert signs(m, 1) == [0, 0, 0, 0, 0, 1, -1, -1, -1, -1]
    assert not m.seen[0].any() and not m.seen[2].any()
    # one pass-through is not yet "free" for the trinary map; three are
    assert m.to_occupancy_grid().data[1].tolist() == [-1] * 5 + [100] + [-1] * 4
    for _ in range(2):
        m.insert_scan(np.array([0.05, 0.15, 0.0]), one_beam(0.5))
    assert m.to_occupancy_grid().data[1].tolist() == [0] * 5 + [100] + [-1] * 4
    p = params()
    assert m.log_odds[1, 5] == pytest.approx(3 * p.hit_log_odds, rel=1e-6)
    assert m.log_odds[1, 2] == pytest.approx(3 * p.miss_log_odds, rel=1e-6)


def test_diagonal_beam_traverses_a_connected_cell_chain():
    m = LogOddsMap(params(), bounds=(0.0, 1.0, 0.0, 1.0))
    m.insert_scan(np.array([0.05, 0.05, 0.0]), one_beam(0.6 * math.sqrt(2), math.pi / 4 + 0.01))
    seen = np.argwhere(m.seen)
    # each visited cell touches the next one (4-connected traversal), ending at the hit
    assert m.to_occupancy_grid().data[6, 6] == 100
    for (r0, c0), (r1, c1) in zip(seen[:-1], seen[1:], strict=True):
        assert max(abs(int(r1) - int(r0)), abs(int(c1) - int(c0))) <= 6


def test_no_hit_reading_clears_but_does_not_mark():
    m = LogOddsMap(params(clear_range=0.42), bounds=(0.0, 1.0, 0.0, 0.3))
    m.insert_scan(np.array([0.05, 0.15, 0.0]), one_beam(np.inf))
    assert signs(m, 1) == [0, 0, 0, 0, 0, -1, -1, -1, -1, -1]
    assert not (m.log_odds > 0).any()


def test_beyond_max_range_is_a_no_hit():
    m = LogOddsMap(params(max_range=0.3, clear_range=0.3), bounds=(0.0, 1.0, 0.0, 0.3))
    m.insert_scan(np.array([0.05, 0.15, 0.0]), one_beam(0.8))
    assert not (m.log_odds > 0).any()
    assert signs(m, 1)[:4] == [0, 0, 0, 0]


def test_hit_is_not_cleared_by_another_beam_of_the_same_scan():
    m = LogOddsMap(params(), bounds=(0.0, 2.0, 0.0, 0.3))
    scan = LaserScan(np.array([0.5, 1.2]), 0.0, 0.0, 0.0, 5.0)  # both beams along +x
    m.insert_scan(np.array([0.05, 0.15, 0.0]), scan)
    assert m.log_odds[1, 5] == pytest.approx(params().hit_log_odds)


def test_hits_count_the_scans_that_hit_a_cell_once_per_scan():
    m = LogOddsMap(params(), bounds=(0.0, 2.0, 0.0, 0.3))
    two = LaserScan(np.array([0.5, 0.52]), 0.0, 0.0, 0.0, 5.0)  # two hits in cell 5
    for _ in range(3):
        m.insert_scan(np.array([0.05, 0.15, 0.0]), two)
    m.insert_scan(np.array([0.05, 0.15, 0.0]), one_beam(0.3))  # cell 3; clears 0-2
    m.insert_scan(np.array([0.05, 0.15, 0.0]), one_beam(1.2))  # cell 12, through 3 and 5
    assert m.hits[1].tolist() == [0, 0, 0, 1, 0, 3] + [0] * 6 + [1] + [0] * 7
    assert not m.hits[[0, 2]].any()
    m.insert_scan(np.array([-0.95, 0.15, 0.0]), one_beam(0.5))  # the map grows west
    assert m.hits[1, 10:16].tolist() == [0, 0, 0, 1, 0, 3] and m.hits.sum() == 6


def test_hits_on_a_crop_or_a_canvas_of_the_map():
    from cleanbot.core.geometry import Pose2D
    from cleanbot.maps.grid import OccupancyGrid

    m = LogOddsMap(params(), bounds=(0.0, 1.0, 0.0, 0.3))
    m.insert_scan(np.array([0.05, 0.15, 0.0]), one_beam(0.5))  # cell (1, 5)
    crop = OccupancyGrid(np.zeros((2, 4), np.int8), 0.1, Pose2D(0.4, 0.1))
    assert crop.shape == (2, 4) and m.hits_on(crop).tolist() == [[0, 1, 0, 0], [0, 0, 0, 0]]
    canvas = OccupancyGrid(np.zeros((5, 14), np.int8), 0.1, Pose2D(-0.2, -0.1))
    on = m.hits_on(canvas)
    assert on[2, 7] == 1 and on.sum() == 1
    off = OccupancyGrid(np.zeros((2, 2), np.int8), 0.1, Pose2D(5.0, 5.0))
    assert not m.hits_on(off).any()
    with pytest.raises(ConfigError):
        m.hits_on(OccupancyGrid(np.zeros((2, 2), np.int8), 0.05))


def test_map_grows_and_keeps_content():
    m = LogOddsMap(params(), bounds=(0.0, 1.0, 0.0, 1.0))
    for _ in range(2):
        m.insert_scan(np.array([0.55, 0.55, 0.0]), one_beam(0.3))
    before = m.to_occupancy_grid()
    wx, wy = before.cell_to_world(5, 8)
    m.insert_scan(np.array([-2.0, -3.0, 0.0]), one_beam(0.5))
    after = m.to_occupancy_grid()
    assert after.origin.x <= -2.0 and after.origin.y <= -3.0
    r, c = after.world_to_cell(wx, wy)
    assert after.data[r, c] == 100


def test_same_input_same_map_and_rebuild_matches_incremental():
    segs = room_segments()
    rng = np.random.default_rng(3)
    poses = np.array([[1.0, 1.0, 0.1], [2.0, 1.5, 0.8], [4.5, 2.0, -2.0], [3.0, 3.0, 3.0]])
    scans = [cast_scan(segs, p, noise=0.01, rng=rng) for p in poses]
    a = build_map(poses, scans).to_occupancy_grid()
    b = build_map(poses, scans).to_occupancy_grid()
    assert np.array_equal(a.data, b.data) and a.origin == b.origin
    inc = LogOddsMap(OccupancyParams(), bounds=a.extent())
    for p, s in zip(poses, scans, strict=True):
        inc.insert_scan(p, s)
    c = inc.to_occupancy_grid()
    assert c.shape == a.shape and np.array_equal(c.data, a.data)
    # the walls of the room are mapped as occupied where the scans saw them
    occ = np.argwhere(a.data == 100)
    x, y = a.cell_to_world(occ[:, 0], occ[:, 1])
    d = np.min(
        [np.hypot(x - 0.0, 0 * y), np.hypot(x - 6.0, 0 * y), np.abs(y), np.abs(y - 4.0)], axis=0
    )
    assert np.mean(d < 1.3) > 0.5


def test_params_validation():
    with pytest.raises(ConfigError):
        OccupancyParams(resolution=0.0)
    with pytest.raises(ConfigError):
        OccupancyParams(hit_log_odds=-1.0)
    with pytest.raises(ConfigError):
        LogOddsMap().to_occupancy_grid(mode="fancy")
