"""Inflation values pinned on tiny maps (Nav2 computeCost, cellDistance and combine rules)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cleanbot.core.errors import ConfigError
from cleanbot.maps.costmap import CellBounds, Costmap2D
from cleanbot.maps.layers.inflation import (
    InflationLayer,
    InflationLayerParams,
    cell_distance,
    inflation_cost,
)

# cost by squared cell distance for resolution 0.05, inscribed 0.1, scaling 10
PINNED = {0: 254, 1: 253, 2: 253, 4: 253, 5: 223, 8: 166, 9: 152, 10: 140, 13: 112, 16: 92}


def _inflate(data, radius=0.2, inscribed=0.1, **kw):
    cm = Costmap2D(np.array(data, np.uint8), 0.05)
    layer = InflationLayer(InflationLayerParams(inflation_radius=radius, **kw), inscribed)
    layer.match_size(cm)
    layer.update_costs(cm, CellBounds.full(cm.shape))
    return cm.data, layer


def test_single_obstacle_pinned():
    data = np.zeros((11, 11), np.uint8)
    data[5, 5] = 254
    out, layer = _inflate(data)
    assert layer.cell_inflation_radius == 4
    assert out[5].tolist() == [0, 92, 152, 253, 253, 254, 253, 253, 152, 92, 0]
    assert out[3].tolist() == [0, 0, 112, 166, 223, 253, 223, 166, 112, 0, 0]
    for r in range(11):
        for c in range(11):
            d2 = (r - 5) ** 2 + (c - 5) ** 2
            assert out[r, c] == PINNED.get(d2, 0), (r, c)


def test_cell_radius_uses_ceil_like_nav2():
    assert cell_distance(0.55, 0.05) == 11
    assert cell_distance(0.15, 0.05) == 3
    assert cell_distance(0.151, 0.05) == 4
    assert cell_distance(-1.0, 0.05) == 0


def test_default_parameters_are_nav2s():
    p = InflationLayerParams()
    assert (p.inflation_radius, p.cost_scaling_factor) == (0.55, 10.0)
    assert not p.inflate_unknown and not p.inflate_around_unknown
    with pytest.raises(ConfigError):
        InflationLayerParams(inflation_radius=-0.1)


def test_unknown_cells_only_take_inscribed_costs():
    data = np.full((1, 7), 255, np.uint8)
    data[0, 0] = 254
    out, _ = _inflate(data)
    assert out.tolist() == [[254, 253, 253, 255, 255, 255, 255]]
    out, _ = _inflate(data, inflate_unknown=True)
    assert out.tolist() == [[254, 253, 253, 152, 92, 255, 255]]


def test_inflate_around_unknown_uses_unknown_as_source():
    data = np.zeros((1, 6), np.uint8)
    data[0, 0] = 255
    out, _ = _inflate(data, inflate_around_unknown=True)
    # as in Nav2 the unknown source itself becomes lethal (cost 254 >= inscribed)
    assert out.tolist() == [[254, 253, 253, 152, 92, 0]]
    out, _ = _inflate(data)
    assert out.tolist() == [[255, 0, 0, 0, 0, 0]]


def test_existing_costs_keep_the_maximum():
    data = np.array([[254, 0, 0, 200, 0]], np.uint8)
    out, _ = _inflate(data)
    assert out.tolist() == [[254, 253, 253, 200, 92]]


def test_partial_window_matches_full_inflation():
    rng = np.random.default_rng(3)
    data = np.where(rng.random((60, 70)) < 0.03, 254, 0).astype(np.uint8)
    full, layer = _inflate(data)
    cm = Costmap2D(full.copy(), 0.05)
    b = CellBounds(20, 35, 10, 50)
    cm.data[b.slices] = data[b.slices]  # "reset" the window to raw costs
    layer.update_costs(cm, b)
    assert np.array_equal(cm.data, full)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    d=st.floats(0.0, 30.0),
    res=st.sampled_from([0.025, 0.05, 0.1]),
    inscribed=st.floats(0.0, 0.5),
    k=st.floats(0.0, 20.0),
)
def test_cost_formula_properties(d, res, inscribed, k):
    c = inflation_cost(d, res, inscribed, k)
    assert 0 <= c <= 254
    if d == 0:
        assert c == 254
    elif d * res <= inscribed:
        assert c == 253
    else:
        assert c == int(252 * math.exp(-k * (d * res - inscribed)))
        assert c <= 252


def test_edge_distances_pinned():
    # one lethal cell; distances from each cell centre to the lethal cell's edge
    data = np.zeros((11, 11), np.uint8)
    data[5, 5] = 254
    out, _ = _inflate(data, measure_to_edge=True)
    # along the row: 0.025 (253), 0.075 (253), 0.125 -> int(252 e^-0.25) = 196, 0.175 -> 119
    assert out[5].tolist() == [0, 119, 196, 253, 253, 254, 253, 253, 196, 119, 0]
    # on the diagonal: offset (1, 1) is hypot(0.025, 0.025) = 0.035 (253), offset (2, 2)
    # hypot(0.075, 0.075) = 0.106 -> 237; offset (3, 3) lies beyond the 4-cell radius
    assert out[4, 4] == 253
    assert out[3, 3] == int(252 * math.exp(-10 * (0.075 * math.sqrt(2) - 0.1))) == 237
    assert out[2, 2] == 0
    # never cheaper than Nav2's centre distances would make it
    nav2, _ = _inflate(data)
    assert np.all(out >= nav2)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    radius=st.floats(0.0, 0.25),
    edge=st.booleans(),
)
def test_sure_clear_cost_means_the_disc_is_clear(seed, radius, edge):
    # wherever the cost is below sure_clear_below(r), a disc of r around any point of
    # that cell stays off every lethal cell's square (what lets the controller skip it)
    from cleanbot.control.dwa import _disc_hits_lethal

    rng = np.random.default_rng(seed)
    data = np.where(rng.random((24, 24)) < 0.03, 254, 0).astype(np.uint8)
    out, layer = _inflate(data, radius=0.55, inscribed=0.165, measure_to_edge=edge)
    thr = layer.sure_clear_below(radius)
    assert 0 <= thr <= 253
    rows, cols = np.nonzero(out < thr)
    for r, c in zip(rows[:60], cols[:60], strict=False):
        for fx, fy in rng.random((4, 2)):
            x, y = (c + fx) * 0.05, (r + fy) * 0.05
            assert not _disc_hits_lethal(out, 0.05, 0.0, 0.0, x, y, radius), (r, c, x, y)


def test_sure_clear_is_zero_beyond_the_inflation():
    _, layer = _inflate(np.zeros((5, 5), np.uint8), radius=0.2)
    assert layer.sure_clear_below(0.19) == 0  # 0.19 + 0.07 reaches past the 0.2 m radius
    assert layer.sure_clear_below(0.05) > 0


@settings(max_examples=30, derandomize=True, deadline=None)
@given(st.integers(0, 2**31), st.floats(0.005, 0.08))
def test_window_edge_costs_are_the_edge_inflation_cost_of_each_cell(seed, density):
    from scipy import ndimage

    from cleanbot.maps.layers.inflation import FREE_SPACE, _edge_costs, edge_inflation_cost

    rng = np.random.default_rng(seed)
    src = rng.random((40, 36)) < density
    src[0, 0] = True
    d, (ir, ic) = ndimage.distance_transform_edt(~src, return_indices=True)
    r0, r1, c0, c1 = 3, 37, 5, 30
    rr, cc = np.mgrid[r0:r1, c0:c1]
    de = np.hypot(np.maximum(np.abs(ir[r0:r1, c0:c1] - rr) - 0.5, 0.0),
                  np.maximum(np.abs(ic[r0:r1, c0:c1] - cc) - 0.5, 0.0)) * 0.05
    de[d[r0:r1, c0:c1] == 0] = np.nan
    want = edge_inflation_cost(de, 0.165, 10.0)
    want[d[r0:r1, c0:c1] > 11] = FREE_SPACE
    got = _edge_costs(d, ir, ic, r0, r1, c0, c1, 0.05, 0.165, 10.0, 11.0)
    assert np.array_equal(got, want)
