import math

import numpy as np
import pytest

from cleanbot.control.dwa import DWAController, DWAParams
from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import Pose2D
from cleanbot.core.types import Twist

RES = 0.05


def empty(n=80):
    return np.zeros((n, n), np.uint8)


def test_window_respects_acceleration_limits():
    p = DWAParams(acc_v=0.5, acc_w=2.0, control_dt=0.1)
    vs, ws = DWAController(p).window(Twist(0.1, 0.0))
    assert vs.min() >= 0.05 - 1e-12 and vs.max() <= 0.15 + 1e-12
    assert ws.min() >= -0.2 - 1e-12 and ws.max() <= 0.2 + 1e-12


def test_follows_straight_path_forward():
    ctl = DWAController(DWAParams())
    path = np.column_stack([np.linspace(0.5, 3.5, 31), np.full(31, 2.0)])
    res = ctl.compute(Pose2D(0.5, 2.0, 0.0), Twist(0.2, 0.0), path, empty(), RES, (0.0, 0.0))
    assert res.feasible
    assert res.twist.v > 0.2
    assert abs(res.twist.w) < 0.2


def test_turns_in_place_towards_path_behind():
    ctl = DWAController(DWAParams())
    path = np.column_stack([np.linspace(2.0, 0.5, 16), np.full(16, 2.0)])
    res = ctl.compute(Pose2D(2.0, 2.0, 0.0), Twist(), path, empty(), RES, (0.0, 0.0))
    assert abs(res.twist.v) < 1e-9
    assert abs(res.twist.w) > 0.3


def test_never_picks_an_arc_through_lethal_cells():
    costs = empty()
    costs[:, 30:34] = 254  # a wall across the path at x = 1.5 .. 1.7 m
    ctl = DWAController(DWAParams())
    path = np.column_stack([np.linspace(0.5, 3.5, 31), np.full(31, 2.0)])
    res = ctl.compute(Pose2D(1.2, 2.0, 0.0), Twist(0.3, 0.0), path, costs, RES, (0.0, 0.0))
    if res.feasible:
        cols = np.floor(res.best_arc[:, 0] / RES).astype(int)
        rows = np.floor(res.best_arc[:, 1] / RES).astype(int)
        assert np.all(costs[rows, cols] < 253)
        # and it is slowing down, not ploughing on
        assert res.twist.v < 0.3


def test_boxed_in_is_infeasible():
    costs = np.full((80, 80), 254, np.uint8)
    ctl = DWAController(DWAParams())
    path = np.array([[1.0, 2.0], [3.0, 2.0]])
    res = ctl.compute(Pose2D(1.0, 2.0, 0.0), Twist(0.2, 0.0), path, costs, RES, (0.0, 0.0))
    assert not res.feasible
    assert res.twist == Twist(0.0, 0.0)


def test_bad_params():
    with pytest.raises(ConfigError):
        DWAParams(max_v=0)
    with pytest.raises(ConfigError):
        DWAParams(sim_dt=5.0, sim_time=1.0)


def test_rotation_direction_matches_heading_error():
    ctl = DWAController(DWAParams())
    path = np.column_stack([np.full(16, 2.0), np.linspace(2.0, 3.5, 16)])  # path to the left
    res = ctl.compute(Pose2D(2.0, 2.0, 0.0), Twist(), path, empty(), RES, (0.0, 0.0))
    assert res.twist.w > 0
    res = ctl.compute(Pose2D(2.0, 2.0, math.pi), Twist(), path, empty(), RES, (0.0, 0.0))
    assert res.twist.w < 0


def test_footprint_check_is_exact_against_lethal_cell_squares():
    from cleanbot.control.dwa import footprint_clear

    costs = empty()
    costs[:, 40] = 254  # a wall whose face is the line x = 2.0 m
    xs = np.array([2.0 - 0.166, 2.0 - 0.164, 1.5])
    ok = footprint_clear(costs, RES, (0.0, 0.0), xs, np.full(3, 2.0), 0.165)
    assert ok.tolist() == [True, False, True]


def test_tracker_stops_at_a_lane_end_and_turns_on_the_spot():
    p = DWAParams(tracking=True, body_radius=0.165, footprint_margin=0.002, lookahead=0.15)
    ctl = DWAController(p)
    # a lane along y = 2 to x = 3, then a 0.27 m link up, then back
    path = np.array([[1.0, 2.0], [3.0, 2.0], [3.0, 2.27], [1.0, 2.27]])
    from cleanbot.mission.navigator import densify

    path = densify(path, 0.05)
    # mid-lane: straight ahead at speed
    r = ctl.compute(Pose2D(2.0, 2.0, 0.0), Twist(0.3, 0.0), path, empty(), RES, (0.0, 0.0),
                    search=40)
    assert r.twist.v > 0.25 and abs(r.twist.w) < 0.05
    # 5 cm before the corner: braking
    r = ctl.compute(Pose2D(2.95, 2.0, 0.0), Twist(0.3, 0.0), path, empty(), RES, (0.0, 0.0),
                    search=40)
    assert r.twist.v < 0.25
    # on the corner: turn left on the spot
    r = ctl.compute(Pose2D(2.995, 2.0, 0.0), Twist(0.0, 0.0), path, empty(), RES,
                    (0.0, 0.0), search=40)
    assert r.twist.v == 0.0 and r.twist.w > 0.3
    # a wall 0.16 m beside the lane: the tracker's arc is refused, the window decides
    costs = empty()
    costs[44:, :] = 254  # face at y = 2.2
    r = ctl.compute(Pose2D(2.0, 2.04, 0.0), Twist(0.3, 0.0), path, costs, RES, (0.0, 0.0),
                    search=40)
    if r.feasible and len(r.best_arc) > 1:
        from cleanbot.control.dwa import footprint_clear

        assert footprint_clear(costs, RES, (0.0, 0.0), r.best_arc[:, 0], r.best_arc[:, 1],
                               0.165).all() or r.n_valid > 1


def test_tracker_turns_short_of_a_corner_it_cannot_drive_up_to():
    p = DWAParams(tracking=True, body_radius=0.165, footprint_margin=0.004, lookahead=0.15)
    ctl = DWAController(p)
    from cleanbot.mission.navigator import densify

    # east to x = 2.05, then north: a wall face at x = 2.0 + 0.165 + 0.03 m stops the
    # body 2 cm before the corner
    path = densify(np.array([[1.5, 2.0], [2.05, 2.0], [2.05, 3.0]]), 0.05)
    costs = empty()
    costs[:, 44:] = 254  # face at x = 2.2
    x0 = 2.2 - 0.165 - 0.03
    r = ctl.compute(Pose2D(x0, 2.0, 0.0), Twist(0.0, 0.0), path, costs, RES, (0.0, 0.0),
                    search=40)
    # turns left there, on the tracker's own command (not the sampled window's)
    assert r.feasible and r.twist.v == 0.0 and r.twist.w > 0.1 and r.n_valid == 1
    # far from the corner the same wall does not make it turn early
    r = ctl.compute(Pose2D(1.6, 2.0, 0.0), Twist(0.0, 0.0), path, empty(), RES, (0.0, 0.0),
                    search=40)
    assert r.twist.v > 0.0 and abs(r.twist.w) < 0.05


def test_tracker_beside_the_path_next_to_a_wall_drives_parallel_to_it():
    from cleanbot.control.dwa import footprint_clear
    from cleanbot.mission.navigator import densify

    # the path runs 0.17 m from a wall face at y = 2.2; the robot is 2 cm off it, wall
    # side away: pursuit would swing it towards the path (and the wall). Without the
    # drift allowance the whole arc must keep clear: the robot drives parallel
    p = DWAParams(tracking=True, body_radius=0.165, footprint_margin=0.004, lookahead=0.15,
                  drift_curvature=0.0)
    path = densify(np.array([[1.0, 2.03], [3.0, 2.03]]), 0.05)
    costs = empty()
    costs[44:, :] = 254
    pose = Pose2D(1.5, 2.01, 0.0)
    r = DWAController(p).compute(pose, Twist(0.1, 0.0), path, costs, RES, (0.0, 0.0),
                                 search=40)
    assert r.feasible and r.twist.v > 0.0
    assert footprint_clear(costs, RES, (0.0, 0.0), r.best_arc[:, 0], r.best_arc[:, 1],
                           0.169).all()
    # with it, the robot steers back, on an arc clear for as far as it needs to stop
    p = DWAParams(tracking=True, body_radius=0.165, footprint_margin=0.004, lookahead=0.15)
    r = DWAController(p).compute(pose, Twist(0.1, 0.0), path, costs, RES, (0.0, 0.0),
                                 search=40)
    assert r.feasible and r.twist.v > 0.0 and r.twist.w > 0.0
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(r.best_arc, axis=0).T))])
    brake = r.best_arc[s <= 0.05]
    assert footprint_clear(costs, RES, (0.0, 0.0), brake[:, 0], brake[:, 1], 0.169).all()


def test_tracker_steers_back_onto_a_wall_hugging_path_it_drifted_off():
    p = DWAParams(tracking=True, body_radius=0.165, footprint_margin=0.004, lookahead=0.15,
                  sim_time=0.8)
    ctl = DWAController(p)
    from cleanbot.control.dwa import _arc_points, footprint_clear
    from cleanbot.mission.navigator import densify

    # the path runs 3 mm beyond the margin from a wall face at y = 2.2; the robot has
    # drifted 6 mm off it, away from the wall, at full speed. Held for the whole check
    # length the pursuit arc would cut into the margin (the pursuit bends it back long
    # before): it is checked only as far as the robot needs to stop, and the robot turns
    # back towards the path instead of on parallel to it
    path = densify(np.array([[1.0, 2.028], [3.0, 2.028]]), 0.05)
    costs = empty()
    costs[44:, :] = 254
    pose = Pose2D(1.5, 2.022, 0.0)
    r = ctl.compute(pose, Twist(0.3, 0.0), path, costs, RES, (0.0, 0.0), search=40)
    assert r.feasible and r.n_valid == 1 and r.twist.v > 0.2 and r.twist.w > 0.05
    whole = _arc_points(pose, r.twist.v, r.twist.w, p.sim_time, p.sim_dt)
    assert not footprint_clear(costs, RES, (0.0, 0.0), whole[:, 0], whole[:, 1], 0.169).all()
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(whole, axis=0).T))])
    brake = whole[s <= 0.075]
    assert footprint_clear(costs, RES, (0.0, 0.0), brake[:, 0], brake[:, 1], 0.169).all()
    # with a corner within the check length the whole arc is checked: on parallel
    short = densify(np.array([[1.0, 2.028], [1.70, 2.028], [1.70, 1.0]]), 0.05)
    r = ctl.compute(pose, Twist(0.3, 0.0), short, costs, RES, (0.0, 0.0), search=40)
    assert abs(r.twist.w) <= 0.05
    # nor is an arc sharper than drift_curvature (here 0.1 1/m: the pursuit asks 0.5)
    ctl = DWAController(DWAParams(tracking=True, body_radius=0.165, footprint_margin=0.004,
                                  lookahead=0.15, sim_time=0.8, drift_curvature=0.1))
    r = ctl.compute(pose, Twist(0.3, 0.0), path, costs, RES, (0.0, 0.0), search=40)
    assert abs(r.twist.w) <= 0.05


def test_push_clear_moves_points_out_of_a_legs_reach_and_leaves_the_rest():
    from cleanbot.control.dwa import push_clear

    costs = np.zeros((20, 20), np.uint8)
    costs[10, 10] = 254  # a leg: the square 0.5 .. 0.55 m
    pts = np.array([[0.525, 0.62], [0.40, 0.40], [0.525, 0.9]])
    out = push_clear(costs, 0.05, (0.0, 0.0), pts, 0.2)
    assert out[0] == pytest.approx([0.525, 0.75], abs=1e-5)  # straight up, 0.2 m off the square
    corner = 0.5 - 0.2 / math.sqrt(2.0)  # away from the square's corner, diagonally
    assert out[1] == pytest.approx([corner, corner], abs=1e-5)
    assert out[2] == pytest.approx(pts[2])  # far enough already
    inside = push_clear(costs, 0.05, (0.0, 0.0), [[0.52, 0.52]], 0.2)
    assert inside[0] == pytest.approx([0.52, 0.52])  # inside the cell: left where it is


def _drive(ctl, pose, cur, path, costs, steps, **kw):
    """Follow ``path`` for ``steps`` control cycles of 0.1 s, moving the robot exactly as
    commanded; yields the pose after each cycle."""
    for _ in range(steps):
        cur = ctl.compute(pose, cur, path, costs, RES, (0.0, 0.0), **kw).twist
        th = pose.theta + cur.w * 0.1
        pose = Pose2D(pose.x + cur.v * 0.1 * math.cos(th), pose.y + cur.v * 0.1 *
                      math.sin(th), th)
        yield pose


def _inflated(data, res=RES, inscribed=0.165):
    from cleanbot.maps.costmap import CellBounds, Costmap2D
    from cleanbot.maps.layers.inflation import InflationLayer

    cm = Costmap2D(np.array(data, np.uint8), res)
    layer = InflationLayer(None, inscribed)
    layer.match_size(cm)
    layer.update_costs(cm, CellBounds.full(cm.shape))
    return cm.data, layer


def test_robot_params_keep_the_body_off_a_small_obstacle_beside_the_path():
    # a pet's rim (one lethal cell) reaches 1.5 cm into the body's sweep while its cell
    # centre stays outside the inscribed radius: the inscribed-cost test alone grazes it
    class Body:
        body_radius = 0.165
        max_linear_speed = 0.3
        max_angular_speed = 1.5
        max_linear_accel = 1.0
        max_angular_accel = 7.0
        wheel_separation = 0.26
        wheel_accel_limit = 1.0
        max_wheel_speed = 0.35

    data = empty()
    data[36, 40] = 254  # square y 1.80..1.85: its top edge 0.15 m below the path
    costs, layer = _inflated(data)
    path = np.column_stack([np.linspace(1.0, 3.5, 51), np.full(51, 2.0)])
    start = Pose2D(1.0, 2.0, 0.0)
    plain = DWAController(DWAParams(body_radius=0.165))
    p = DWAParams.from_robot(Body())
    assert p.clearance_radius == pytest.approx(0.175)
    exact = DWAController(p)
    sure = layer.sure_clear_below(p.clearance_radius)
    assert sure > 0
    ends = []
    for ctl, kw in ((plain, {}), (exact, {}), (exact, {"sure_clear": sure})):
        closest = np.inf
        for pose in _drive(ctl, start, Twist(0.2, 0.0), path, costs, 60, **kw):
            dy = max(0.0, 1.80 - pose.y, pose.y - 1.85)
            dx = max(0.0, 2.00 - pose.x, pose.x - 2.05)
            closest = min(closest, math.hypot(dx, dy))
        assert pose.x > 2.5  # got past it
        ends.append(pose.as_array())
        if ctl is plain:
            assert closest < 0.165  # the body overlapped the pet's cell
        else:
            assert closest >= 0.165  # never touched
    assert np.array_equal(ends[1], ends[2])  # skipping the disc where it is sure changes nothing


def test_a_robot_already_too_near_a_wall_never_creeps_into_it():
    # 0.7 mm from a wall (inside its 4 mm margin), a path that leans into the wall: the
    # relaxed radius may let arcs run along the wall, but not ratchet on to touching it
    costs = empty()
    costs[:20, :] = 254  # the wall's face at y = 1.0
    p = DWAParams(body_radius=0.165, footprint_margin=0.004)
    ctl = DWAController(p)
    start, cur = Pose2D(1.0, 1.0 + 0.1657, -0.1), Twist(0.1, 0.0)  # heading into it
    path = np.column_stack([np.linspace(1.0, 3.5, 51), np.full(51, 1.15)])
    gaps = []
    for pose in _drive(ctl, start, cur, path, costs, 40):
        gaps.append(pose.y - 1.0 - 0.165)
    assert min(gaps) > 0.0
    assert pose.theta > -0.05  # it turns away instead


def test_a_turn_on_the_spot_while_still_rolling_does_not_curve_into_a_wall():
    # rolling north at 0.2 m/s, 3 mm beyond the margin from a wall on its right: a hard
    # right turn while braking sweeps the body into the wall, braking straight does not
    from cleanbot.control.dwa import _arc_free

    costs = empty()
    costs[:, 60:] = 254  # a wall face at x = 3.0
    p = DWAParams(body_radius=0.165, footprint_margin=0.004, tracking=True)
    ctl = DWAController(p)
    pose = Pose2D(3.0 - 0.169 - 0.003, 2.0, math.pi / 2)
    current = Twist(0.2, -0.8)
    args = (costs, RES, 0.0, 0.0, 0.169, 0)
    brake = 0.2**2 / (2 * p.acc_v) + 0.2 * p.control_dt
    assert not _arc_free(costs, RES, 0.0, 0.0, pose.x, pose.y, pose.theta, 0.1, -0.75, brake,
                         0.1, 253, False, 0.169, 0)
    w = ctl._braking_turn(pose, current, -1.5, *args)
    assert w > -0.2  # braking about straight instead
    assert _arc_free(costs, RES, 0.0, 0.0, pose.x, pose.y, pose.theta, 0.1, 0.5 * w, brake,
                     0.1, 253, False, 0.169, 0)
    # with room to spare, or standing still, the turn is as asked
    far = Pose2D(2.0, 2.0, math.pi / 2)
    assert ctl._braking_turn(far, current, -1.5, *args) == -1.5
    assert ctl._braking_turn(pose, Twist(0.0, 0.0), -1.5, *args) == -1.5


def test_a_robot_believed_inside_its_margin_gets_out_before_driving_on():
    # the estimate jumped: the robot believes its body 3 mm into a wall it runs along; the
    # path goes on along the wall. Rolling on parallel to it (what the slack alone allows)
    # is refused: every rolling arc must end farther from the wall than it starts
    costs = empty()
    costs[:20, :] = 254  # the wall's face at y = 1.0
    p = DWAParams(body_radius=0.165, footprint_margin=0.016)
    ctl = DWAController(p)
    y0 = 1.0 + 0.162
    start, cur = Pose2D(1.0, y0, 0.0), Twist(0.3, 0.0)
    path = np.column_stack([np.linspace(1.0, 3.5, 51), np.full(51, y0)])
    # driven on, it never comes nearer and works its way out
    gaps = []
    for pose in _drive(ctl, start, cur, path, costs, 60):
        gaps.append(pose.y - 1.0)
    assert min(gaps) >= 0.162 - 1e-3
    assert gaps[-1] >= 0.162 + 0.005  # working its way out
    assert pose.x > 1.5  # while still going on along the path


def _base_path(v0, w0, v, w, seconds, sep=0.26, acc=1.0, vmax=0.35, dt=0.005):
    """Pose after ``seconds`` of a base that ramps its wheels from (v0, w0) to the command
    (v, w) at the limits, integrated in ``dt`` steps (the simulator's physics)."""
    from cleanbot.robot.kinematics import integrate_pose, limit_wheel_speeds

    left, right = v0 - 0.5 * w0 * sep, v0 + 0.5 * w0 * sep
    x = y = th = 0.0
    for _ in range(round(seconds / dt)):
        left, right = limit_wheel_speeds(v - 0.5 * w * sep, v + 0.5 * w * sep, left, right, dt,
                                         max_speed=vmax, max_accel=acc)
        x, y, th = integrate_pose(x, y, th, left, right, dt, sep)
    return Pose2D(x, y, th)


DRIVE = dict(wheel_separation=0.26, wheel_accel=1.0, max_wheel_speed=0.35)


@pytest.mark.parametrize("v0,w0,v,w", [(0.25, 0.3, 0.15, 1.06), (0.3, 0.0, 0.2, 0.7),
                                       (0.15, 1.0, 0.05, 0.3), (0.0, 0.0, 0.3, 1.5),
                                       (0.2, -0.5, -0.05, 0.0)])
def test_rollouts_follow_the_wheels_ramp_to_the_command(v0, w0, v, w):
    # with the base's wheel limits, a rollout ends where the base really gets to (within
    # 2 mm and 0.01 rad after 0.8 s); the constant-twist arc is up to 1.5 cm off
    from cleanbot.control.dwa import rollout_scores

    costs = np.zeros((200, 200), np.uint8)
    args = (costs, RES, -5.0, -5.0, 0.0, 0.0, 0.0, np.array([v]), np.array([w]),
            np.array([[0.0, 0.0], [1.0, 0.0]]), 1.0, 0.0, 0.8, 0.1, 253, False,
            1.0, 1.0, 1.0, 1.0, 1.0, 0.3)
    want = _base_path(v0, w0, v, w, 0.8)
    _, ends = rollout_scores(*args, 0.0, 0, v0, w0, *DRIVE.values())
    assert math.hypot(ends[0, 0] - want.x, ends[0, 1] - want.y) < 0.002
    assert abs(ends[0, 2] - want.theta) < 0.01
    _, plain = rollout_scores(*args)  # no wheel limits: the commanded arc at once
    if (v0, w0) != (v, w):
        assert math.hypot(plain[0, 0] - want.x, plain[0, 1] - want.y) > 0.004


def test_a_slow_sharp_turn_is_checked_on_the_path_the_robot_rolls_on():
    # at 0.25 m/s towards a wall 6.5 cm beyond the margin, a command to crawl and turn
    # hard looks free as a constant-twist arc, but the base needs 0.2 s to slow down and
    # rolls on into the wall; with the wheel limits the check sees that
    from cleanbot.control.dwa import _arc_free

    costs = empty()
    costs[:, 60:] = 254  # a wall face at x = 3.0
    pose = Pose2D(3.0 - 0.169 - 0.065, 2.0, 0.0)
    args = (costs, RES, 0.0, 0.0, pose.x, pose.y, pose.theta, 0.05, 1.5, 0.1, 0.1, 253,
            False, 0.169, 0)  # 10 cm of it
    assert _arc_free(*args)
    assert not _arc_free(*args, 0.25, 0.0, *DRIVE.values())
    # and turning on the spot from there: the braking path runs into the wall too
    turn = args[:7] + (0.0, 1.5, 0.0) + args[10:]
    assert _arc_free(*turn)
    assert not _arc_free(*turn, 0.3, 0.0, *DRIVE.values())
    assert _arc_free(*turn, 0.0, 0.5, *DRIVE.values())  # already turning on the spot


def test_the_slack_next_to_a_mark_inside_the_margin_is_not_lent_to_a_wall():
    # a pet's marks along the robot's left already reach 3.7 cm into the body (the pet has
    # walked on); the path leans into the wall on its right. The slack the marks get (arcs
    # may run along them) is not lent to the wall: the body keeps its full clearance
    # from it (lending it, the robot drove 1.1 cm into the wall)
    p = DWAParams(body_radius=0.165, footprint_margin=0.004)
    start = Pose2D(2.0, 1.0 + 0.172, 0.0)
    path = np.column_stack([np.linspace(2.0, 3.5, 31), np.full(31, 1.05)])
    costs = empty()
    costs[:20, :] = 254  # a wall face at y = 1.0
    costs[26, 38:52] = 254  # the marks: y 1.30 .. 1.35, x 1.9 .. 2.6
    poses = list(_drive(DWAController(p), start, Twist(0.1, 0.0), path, costs, 30))
    assert min(q.y - 1.0 for q in poses) >= p.clearance_radius - 1e-9
