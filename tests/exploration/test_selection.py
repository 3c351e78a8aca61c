"""Frontier selection: wavefront path costs, goals on reachable free cells, turn-back
penalty, and the explore_lite-like baseline."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from cleanbot.core.errors import NoPathFound
from cleanbot.core.geometry import Pose2D
from cleanbot.exploration import (
    ExploreLiteSelector,
    FrontierParams,
    PathCostSelector,
    SelectionContext,
    detect_frontiers,
)
from cleanbot.exploration.selection import (
    SelectionParams,
    goal_regions,
    pairwise_costs,
    visible_unknown,
    wavefront,
)
from cleanbot.maps.costmap import global_costmap
from cleanbot.maps.grid import OccupancyGrid
from cleanbot.planning.astar import AStarParams, astar_grid, cell_weights


@settings(max_examples=25, derandomize=True, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_wavefront_cost_is_the_optimal_astar_cost(seed):
    rng = np.random.default_rng(seed)
    cost = rng.choice(np.array([0, 0, 0, 40, 120, 254], np.uint8), size=(9, 11))
    cost[0, 0] = cost[8, 10] = 0
    params = AStarParams(cost_weight=2.0)
    dist, parent = wavefront(cost, (0, 0), cell_weights(params), 1.0)
    try:
        a = astar_grid(cost, (0, 0), (8, 10), params)
    except NoPathFound:
        assert math.isinf(dist[8, 10])
        return
    assert abs(dist[8, 10] - a.cost) < 1e-9
    # following the parents leads back to the start
    i, steps = 8 * 11 + 10, 0
    while parent[i] != i:
        i = parent[i]
        steps += 1
    assert i == 0 and steps >= 10


def hall(res=0.1):
    """A 4 m x 1 m hall, both short ends open onto unknown space."""
    d = np.full((14, 44), -1, np.int8)
    d[2:12, 2:42] = 0
    d[1, 1:43] = d[12, 1:43] = 100
    return OccupancyGrid(d, res, Pose2D())


def context(grid, pose):
    cm = global_costmap(grid, inscribed_radius=0.15).costmap
    params = FrontierParams(min_length=0.3)
    return SelectionContext(grid=grid, costmap=cm, pose=pose,
                            weights=cell_weights(AStarParams()), lidar_range=3.5,
                            frontier_params=params), params


def test_goals_are_reachable_free_cells_and_turning_back_costs():
    g = hall()
    for heading, expect_east in ((0.0, True), (math.pi, False)):
        pose = Pose2D(2.2, 0.7, heading)  # a little east of the middle
        ctx, fp = context(g, pose)
        found = detect_frontiers(g, (pose.x, pose.y), fp).frontiers
        assert len(found) == 2
        sel = PathCostSelector().select(found, ctx)
        assert len(sel.ranked) == 2 and not sel.unreachable
        for cand in sel.ranked:
            r, c = g.world_to_cell(cand.goal.x, cand.goal.y)
            assert g.data[r, c] == 0 and ctx.costmap.data[r, c] < 253
            fx = cand.frontier.xy[:, 0].mean()
            assert abs(cand.goal.x - fx) <= 0.5 + 1e-9
        best = sel.best
        # facing west, the west frontier wins although the east one is a little closer
        assert (best.goal.x > 2.2) == expect_east
        assert best.turn < 0.5


def test_frontier_behind_a_gap_narrower_than_the_robot_is_unreachable():
    g = hall()
    g.data[2:12, 20] = 100
    g.data[6:8, 20] = 0  # a 0.2 m gap: the 0.3 m robot cannot pass
    pose = Pose2D(1.0, 0.7, 0.0)
    ctx, fp = context(g, pose)
    found = detect_frontiers(g, (pose.x, pose.y), fp).frontiers
    assert len(found) == 2  # the map sees through the gap
    sel = PathCostSelector().select(found, ctx)
    assert len(sel.ranked) == 1 and sel.ranked[0].goal.x < 2.0
    assert len(sel.unreachable) == 1 and sel.unreachable[0].xy[:, 0].mean() > 4.0


def test_goal_regions_do_not_leak_through_walls():
    s = np.zeros((5, 5), np.int8)
    s[:, 2] = 1
    s[4, 2] = 0
    from cleanbot.exploration.frontiers import Frontier

    f = Frontier(np.array([[0, 0]]), np.zeros((1, 2)), 1.0)
    d, lab = goal_regions(s, [f], 3.0)
    assert math.isinf(d[0, 3])  # straight across the wall: out of reach
    assert lab[0, 1] == 0 and d[0, 1] == 1.0


def test_visible_unknown_stops_at_walls():
    s = np.full((21, 21), -1, np.int8)
    s[10, 10] = 0
    s[:, 12] = 1
    n = visible_unknown(s, (10, 10), 5.0, 360)
    wall_free = visible_unknown(np.where(s == 1, -1, s).astype(np.int8), (10, 10), 5.0, 360)
    assert 0 < n < wall_free


def test_baseline_ranks_by_size_and_distance_and_aims_at_centroids():
    g = hall()
    g.data[12, 10:20] = 0  # a 1 m opening in the north wall: a longer frontier there
    g.data[13, 10:20] = -1
    pose = Pose2D(0.6, 0.7, 0.0)
    ctx, fp = context(g, pose)
    found = detect_frontiers(g, (pose.x, pose.y), fp).frontiers
    sel = ExploreLiteSelector().select(found, ctx)
    best = sel.best
    assert best.frontier.size == max(f.size for f in found)
    assert (best.goal.x, best.goal.y) == best.frontier.centroid


def corridor_with_pocket(res=0.1):
    """A 12 m x 1 m corridor open onto unknown space at its east end, with a 0.4 m hole
    half-way along its north wall onto a small walled pocket of unknown cells."""
    d = np.full((60, 170), -1, np.int8)
    d[2:12, 2:122] = 0
    d[1, 1:123] = d[12, 1:123] = 100
    d[1:13, 1] = 100
    d[12, 60:64] = -1  # the hole
    d[13:18, 59] = d[13:18, 64] = 100
    d[17, 59:65] = 100
    return OccupancyGrid(d, res, Pose2D())


def pocket_candidates(sel):
    return [c for c in sel.ranked if c.frontier.xy[:, 1].mean() > 1.0]


def test_a_small_pocket_waits_while_there_is_more_to_see_but_is_taken_nearby_or_last():
    g = corridor_with_pocket()
    strict = PathCostSelector(SelectionParams(trip_gain=0.05))
    for x, far in ((0.6, True), (5.6, False)):
        pose = Pose2D(x, 0.7, 0.0)
        ctx, fp = context(g, pose)
        found = detect_frontiers(g, (pose.x, pose.y), fp).frontiers
        assert len(found) == 2
        (pocket,) = pocket_candidates(PathCostSelector(SelectionParams(trip_gain=0.0))
                                      .select(found, ctx))
        assert 0.1 < pocket.gain < 0.3
        sel = strict.select(found, ctx)
        # the open end, with much to see, is worth the drive from anywhere
        assert any(c.frontier.xy[:, 0].mean() > 11.5 for c in sel.ranked)
        assert not sel.unreachable
        assert len(pocket_candidates(sel)) == 1  # never dropped
        if far:
            assert pocket.path_cost > 5.0
            assert sel.ranked[-1].frontier.xy[:, 1].mean() > 1.0  # ranks after the open end
            assert sel.best.frontier.xy[:, 0].mean() > 11.5
        else:
            assert pocket.path_cost < 1.5
    # with the open end closed, the pocket is what is left: it is taken, however far
    g.data[2:12, 121] = 100
    pose = Pose2D(0.6, 0.7, 0.0)
    ctx, fp = context(g, pose)
    found = detect_frontiers(g, (pose.x, pose.y), fp).frontiers
    sel = strict.select(found, ctx)
    assert sel.best is not None and sel.best.frontier.xy[:, 1].mean() > 1.0


@settings(max_examples=20, derandomize=True, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_pairwise_costs_are_the_wavefront_costs(seed):
    rng = np.random.default_rng(seed)
    cost = rng.choice(np.array([0, 0, 0, 40, 120, 254], np.uint8), size=(9, 11))
    cells = [(int(r), int(c)) for r, c in zip(rng.integers(0, 9, 4), rng.integers(0, 11, 4),
                                               strict=True)]
    w = cell_weights(AStarParams(cost_weight=2.0))
    got = pairwise_costs(cost, cells, w, 0.05)
    for i, a in enumerate(cells):
        dist, _ = wavefront(cost, a, w, 0.05)
        for j, b in enumerate(cells):
            assert got[i, j] == dist[b] or (math.isinf(got[i, j]) and math.isinf(dist[b]))


def test_the_tour_sends_the_robot_to_the_far_side_first_when_the_run_ends_near():
    # west of the middle of the hall, facing north: the west frontier is nearer
    g = hall()
    pose = Pose2D(1.6, 0.7, math.pi / 2)
    ctx, fp = context(g, pose)
    found = detect_frontiers(g, (pose.x, pose.y), fp).frontiers
    greedy = PathCostSelector(SelectionParams(tour_candidates=0)).select(found, ctx)
    assert greedy.best.goal.x < 2.0
    tour = PathCostSelector(SelectionParams(tour_candidates=6))
    # the tour alone (ending at its last goal) agrees: one crossing either way
    assert tour.select(found, ctx).best.goal.x < 2.0
    # but when the run ends at the west end, going east first saves a crossing back
    from dataclasses import replace

    home = replace(ctx, home=Pose2D(0.5, 0.7))
    assert tour.select(found, home).best.goal.x > 2.0
    nohome = PathCostSelector(SelectionParams(tour_candidates=6, tour_home=False))
    assert nohome.select(found, home).best.goal.x < 2.0


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(0, 60), k=st.integers(1, 8),
       spacing=st.sampled_from([0.0, 1.0, 2.5, 6.0]))
def test_goal_samples_are_spread_greedily_best_first(seed, n, k, spacing):
    from cleanbot.exploration.selection import _spread

    rng = np.random.default_rng(seed)
    rr, cc = rng.integers(0, 20, n), rng.integers(0, 20, n)
    order = rng.permutation(n)
    picked: list[int] = []  # the rule, one candidate at a time
    for i in order:
        if all((rr[i] - rr[j]) ** 2 + (cc[i] - cc[j]) ** 2 >= spacing**2 for j in picked):
            picked.append(int(i))
            if len(picked) >= k:
                break
    assert _spread(order, rr, cc, k, spacing).tolist() == picked
