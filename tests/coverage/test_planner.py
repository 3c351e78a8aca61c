"""Coverage planning on small hand-made maps."""

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from cleanbot.core.geometry import Pose2D
from cleanbot.coverage.planner import CoverageParams, grid_sweep, plan_coverage, plan_figures
from cleanbot.coverage.zone import CoverageError, Zone, ZoneError, parse_zone
from cleanbot.maps.grid import OccupancyGrid
from cleanbot.mission.navigator import densify
from cleanbot.robot.description import load_robot_model

ROBOT = load_robot_model()
RES = 0.05


def room_grid(w_m: float, h_m: float, blocks=()) -> OccupancyGrid:
    """A walled room of w_m x h_m free metres (origin at the outer corner, 0.1 m walls)
    with extra blocked boxes (x0, y0, x1, y1) in metres."""
    nx = int(round(w_m / RES)) + 4
    ny = int(round(h_m / RES)) + 4
    occ = np.zeros((ny, nx), bool)
    occ[:2, :] = occ[-2:, :] = True
    occ[:, :2] = occ[:, -2:] = True
    for x0, y0, x1, y1 in blocks:
        occ[int(round(y0 / RES)):int(round(y1 / RES)), int(round(x0 / RES)):int(round(x1 / RES))] \
            = True
    return OccupancyGrid.from_masks(occ, RES, Pose2D(0.0, 0.0))


def whole(grid):
    x0, x1, y0, y1 = grid.extent()
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])


def test_self_intersecting_zone_is_refused():
    grid = room_grid(3.0, 2.0)
    with pytest.raises(ZoneError, match="intersects itself"):
        plan_coverage(grid, "0.5,0.5 2.5,1.5 2.5,0.5 0.5,1.5", ROBOT)


@pytest.mark.parametrize("text, what", [
    ("0,0 1,1", "at least three"),
    ("0,0 1,0 2,0", "degenerate"),
    ("0,0 1,x 2,2", "X,Y numbers"),
    ("0,0 1,0 0,0", "at least three"),
])
def test_malformed_zones_are_clear_errors(text, what):
    with pytest.raises(ZoneError, match=what):
        parse_zone(text)


def test_zone_outside_the_map_is_refused_and_a_wall_zone_has_nothing_to_clean():
    grid = room_grid(3.0, 2.0)
    with pytest.raises(ZoneError, match="outside the map"):
        plan_coverage(grid, "10,10 12,10 12,12", ROBOT)
    with pytest.raises(CoverageError):
        plan_coverage(grid, "0,0 3.2,0 3.2,0.1 0,0.1", ROBOT)  # the south wall only


def _lane_offsets(plan):
    a = plan.angle
    n = np.array([-math.sin(a), math.cos(a)])
    return np.array([lane.mean(axis=0) @ n for lane in plan.lanes()])


@settings(max_examples=12, deadline=None, derandomize=True)
@given(w=st.floats(1.5, 4.0), h=st.floats(1.2, 3.0), angle=st.sampled_from([0.0, 0.4, 1.2]))
def test_lanes_are_one_cleaning_width_apart_and_inside_the_zone(w, h, angle):
    grid = room_grid(w, h)
    params = CoverageParams(edge_pass=False, angles=(angle,))
    plan = plan_coverage(grid, whole(grid), ROBOT, params=params, start=Pose2D(0.5, 0.5))
    spacing = ROBOT.cleaning_width - params.overlap
    offs = np.sort(np.unique(np.round(_lane_offsets(plan), 6)))
    gaps = np.diff(offs)
    assert len(offs) >= 2
    # neighbouring lanes at most one (cleaning width - overlap) apart, never much closer
    assert gaps.max() <= spacing + RES + 1e-9
    assert gaps.min() >= 0.5 * spacing
    # every lane direction is the sweep direction
    for lane in plan.lanes():
        d = lane[-1] - lane[0]
        if np.hypot(*d) > 0.1:
            assert abs(math.sin(math.atan2(d[1], d[0]) - plan.angle)) < 0.05
    # every route point is inside the zone, with the body clear of the walls
    route = densify(plan.route, 0.02)
    assert shapely.Polygon(whole(grid)).buffer(1e-9).contains(shapely.MultiPoint(route))
    r, c = grid.world_to_cell(route[:, 0], route[:, 1])
    win = plan.regions.window
    clearance = plan.regions.clearance[r - win.r0, c - win.c0]
    assert clearance.min() >= ROBOT.body_radius + params.clearance_margin - 1e-9


def test_table_in_the_middle_is_covered_all_round():
    # 4 m x 3 m room, a 1 m x 0.6 m table block in the middle
    grid = room_grid(4.0, 3.0, blocks=[(1.6, 1.3, 2.6, 1.9)])
    plan = plan_coverage(grid, whole(grid), ROBOT, start=Pose2D(0.5, 0.5))
    reg = plan.regions
    f = plan_figures(plan, grid, ROBOT.cleaning_width)
    assert f["coverage"] >= 0.9
    from cleanbot.coverage.tracker import path_coverage

    _, cleaned = path_coverage(plan.route, grid, reg.window, reg.A, ROBOT.cleaning_width)
    # all round the table (0.1 .. 0.5 m from it) every reachable cell is cleaned
    rr, cc = np.indices(reg.A.shape)
    x, y = grid.cell_to_world(rr + reg.window.r0, cc + reg.window.c0)
    dx = np.maximum(np.maximum(1.6 - x, x - 2.6), 0.0)
    dy = np.maximum(np.maximum(1.3 - y, y - 1.9), 0.0)
    ring = reg.A & (np.hypot(dx, dy) > 0.1) & (np.hypot(dx, dy) < 0.5)
    assert ring.sum() > 100
    assert np.all(cleaned[ring])
    # and the route never comes near the table's inside
    route = densify(plan.route, 0.02)
    dx = np.maximum(np.maximum(1.6 - route[:, 0], route[:, 0] - 2.6), 0.0)
    dy = np.maximum(np.maximum(1.3 - route[:, 1], route[:, 1] - 1.9), 0.0)
    assert np.hypot(dx, dy).min() >= ROBOT.body_radius


def test_narrow_space_is_reported_and_not_entered():
    # 3 m x 2 m room; a cupboard 0.25 m from the east wall leaves a slot narrower than
    # the robot (as by the wardrobe of the home world)
    grid = room_grid(3.0, 2.0, blocks=[(2.1, 1.3, 2.85, 2.1)])
    plan = plan_coverage(grid, whole(grid), ROBOT, start=Pose2D(0.5, 0.5))
    slot = [s for s in plan.skipped if 2.85 <= s.x <= 3.1 and s.y > 1.3]
    assert len(slot) == 1, plan.skipped
    assert slot[0].reason == "narrow"
    assert slot[0].width == pytest.approx(0.25, abs=0.051)
    assert slot[0].area > 0.1
    route = densify(plan.route, 0.02)
    inside = (route[:, 0] > 2.85) & (route[:, 1] > 1.3)
    assert not inside.any()


def test_start_is_the_corner_nearest_the_robot():
    grid = room_grid(3.0, 2.0)
    for sx, sy in ((0.4, 0.4), (2.7, 1.7), (2.7, 0.4)):
        plan = plan_coverage(grid, whole(grid), ROBOT, start=Pose2D(sx, sy),
                             params=CoverageParams(angles=(0.0,)))
        lanes = np.vstack(plan.lanes())
        d_start = math.hypot(plan.start.x - sx, plan.start.y - sy)
        assert d_start <= np.min(np.hypot(lanes[:, 0] - sx, lanes[:, 1] - sy)) + 1e-9


def test_empty_room_pins():
    grid = room_grid(2.0, 1.0)
    plan = plan_coverage(grid, whole(grid), ROBOT, start=Pose2D(0.4, 0.4),
                         params=CoverageParams(angles=(0.0,)))
    f = plan_figures(plan, grid, ROBOT.cleaning_width)
    assert plan.n_cells == 1
    assert plan.n_lanes == 2
    assert [k for k, _ in plan.segments] == ["lane", "link", "lane", "transit", "edge"]
    assert f["area_A"] == pytest.approx(1.95)  # 800 free cells less 5 per corner
    # the edge pass runs 0.008 m beyond the body radius from the walls: its strip reaches
    # the first free cell along every wall, so all of A is cleaned
    assert f["coverage"] == pytest.approx(1.0)


def test_grid_sweep_baseline_covers_the_plan_region_row_by_row():
    grid = room_grid(3.0, 2.0, blocks=[(1.2, 0.8, 1.8, 1.2)])
    base = grid_sweep(grid, whole(grid), ROBOT, start=Pose2D(0.4, 0.4))
    assert all(k != "edge" for k, _ in base.segments)
    offs = _lane_offsets(base)
    # rows in boustrophedon order: offsets never go back
    assert np.all(np.diff(offs) >= -1e-6) or np.all(np.diff(offs) <= 1e-6)
    assert plan_figures(base, grid, ROBOT.cleaning_width)["coverage"] > 0.7


def test_zone_object_and_mask_give_the_same_plan():
    grid = room_grid(2.5, 1.5)
    z = Zone(whole(grid))
    from cleanbot.coverage.zone import zone_mask

    a = plan_coverage(grid, z, ROBOT, start=Pose2D(0.4, 0.4))
    b = plan_coverage(grid, zone_mask(z, grid), ROBOT, start=Pose2D(0.4, 0.4))
    assert np.allclose(a.route, b.route)


def test_a_lone_leg_is_driven_round_but_a_dense_cluster_of_legs_is_swept_round_as_a_cell():
    leg = [(1.95, 1.45, 2.05, 1.55)]
    # 4 x 3 legs 0.25 m apart: the robot cannot pass between them
    cluster = [(1.6 + 0.25 * i, 1.1 + 0.25 * j, 1.7 + 0.25 * i, 1.2 + 0.25 * j)
               for i in range(4) for j in range(3)]
    for blocks, cells in ((leg, 1), (cluster, 4)):
        grid = room_grid(4.0, 3.0, blocks)
        plan = plan_coverage(grid, whole(grid), ROBOT)
        assert plan.n_cells == cells
        assert plan_figures(plan, grid, ROBOT.cleaning_width)["coverage"] >= 0.97


def test_a_lane_cut_by_a_leg_hugs_its_outline_and_the_edge_pass_skips_it():
    # a 0.1 m leg in the middle of a 4 m x 3 m room, lanes along x
    x0, y0, x1, y1 = 1.95, 1.45, 2.05, 1.55
    grid = room_grid(4.0, 3.0, [(x0, y0, x1, y1)])
    params = CoverageParams(angles=(0.0,))
    plan = plan_coverage(grid, whole(grid), ROBOT, params=params)

    def gap(xy):  # distance from the leg's box
        dx = np.maximum(np.maximum(x0 - xy[:, 0], xy[:, 0] - x1), 0.0)
        dy = np.maximum(np.maximum(y0 - xy[:, 1], xy[:, 1] - y1), 0.0)
        return np.hypot(dx, dy)

    lanes = plan.lanes()
    cut = [i for i, (kind, xy) in enumerate(plan.segments)
           if kind == "link" and 0 < i < len(plan.segments) - 1
           and plan.segments[i - 1][0] == "lane" and plan.segments[i + 1][0] == "lane"
           and abs(plan.segments[i - 1][1][-1, 1] - plan.segments[i + 1][1][0, 1]) < 1e-9]
    assert cut, "some lane is cut by the leg"
    clearance = ROBOT.body_radius + params.clearance_margin
    for i in cut:
        hug = densify(plan.segments[i][1], 0.02)
        d = gap(hug)
        assert d.min() >= ROBOT.body_radius  # never into the leg
        assert np.median(d) <= clearance + 0.03  # round it at its outline, not wide
    # the band round the leg is cleaned by the detours: no edge pass goes round it
    for kind, xy in plan.segments:
        if kind == "edge":
            assert gap(densify(xy, 0.02)).min() > clearance + 0.1
    assert len(lanes) >= 2
    assert plan_figures(plan, grid, ROBOT.cleaning_width)["coverage"] >= 0.98
