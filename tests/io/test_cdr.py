"""Direct CDR encoders: byte for byte the type store's ``serialize_cdr``, and a bag written
with them reads back through the ``rosbags`` reader."""

from __future__ import annotations

import math
import random
import string

import numpy as np
import pytest

from cleanbot.core.errors import ConfigError, LogFormatError
from cleanbot.core.geometry import Pose2D
from cleanbot.core.types import Odometry, Twist
from cleanbot.io import cdr
from cleanbot.io import ros_messages as rm
from cleanbot.io.bag import BagRecorder

SEEDS = range(8)


def _generic(msg, msgtype: str) -> bytes:
    return bytes(rm.typestore().serialize_cdr(msg, msgtype))


def _frame(rng: random.Random) -> str:
    # lengths 1..12 cover every padding after a string; now and then a multi-byte
    # character so the length is counted in UTF-8 bytes
    name = "".join(rng.choice(string.ascii_lowercase + "_") for _ in range(rng.randint(1, 12)))
    return name + "ö" if rng.random() < 0.2 else name


def _frames(rng: random.Random, n: int) -> list[str]:
    out: list[str] = []
    while len(out) < n:
        f = _frame(rng)
        if f not in out:
            out.append(f)
    return out


def _pose(rng: random.Random) -> Pose2D:
    return Pose2D(rng.uniform(-50.0, 50.0), rng.uniform(-50.0, 50.0), rng.uniform(-7.0, 7.0))


def _twist(rng: random.Random) -> Twist:
    return Twist(rng.uniform(-1.5, 1.5), rng.uniform(-3.0, 3.0))


def _stamp_ns(rng: random.Random) -> int:
    return rng.choice([0, 1, 999_999_999, rng.randrange(2**31 * 1_000_000_000)])


def _covariance(rng: random.Random, kind: str):
    if kind == "none":
        return None
    n = 3 if kind == "3x3" else 6
    a = np.array([[rng.gauss(0.0, 1.0) for _ in range(n)] for _ in range(n)])
    return a @ a.T


# ------------------------------------------------------------------ byte equality
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("cov", ["none", "3x3", "6x6"])
def test_odometry_bytes_match_serialize_cdr(seed, cov):
    rng = random.Random(seed)
    for _ in range(10):
        odom = Odometry(pose=_pose(rng), twist=_twist(rng), stamp=rng.uniform(0.0, 100.0))
        ns = _stamp_ns(rng)
        frame, child = _frames(rng, 2)
        kw = dict(frame_id=frame, child_frame_id=child,
                  pose_covariance=_covariance(rng, cov), twist_covariance=_covariance(rng, cov))
        expected = _generic(rm.odometry_msg(odom, ns, **kw), "nav_msgs/msg/Odometry")
        assert cdr.odometry_cdr(odom, ns, **kw) == expected


def test_odometry_bytes_default_frames_and_mixed_covariances():
    rng = random.Random(42)
    odom = Odometry(pose=_pose(rng), twist=_twist(rng))
    for pcov, tcov in [(None, np.eye(3)), (np.eye(6) * 0.5, None), (None, None)]:
        kw = dict(pose_covariance=pcov, twist_covariance=tcov)
        expected = _generic(rm.odometry_msg(odom, 12_345, **kw), "nav_msgs/msg/Odometry")
        assert cdr.odometry_cdr(odom, 12_345, **kw) == expected


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("count", [0, 1, 2, 3])
def test_tf_message_bytes_match_serialize_cdr(seed, count):
    rng = random.Random(seed)
    for _ in range(10):
        ns = _stamp_ns(rng)
        names = _frames(rng, count + 1)
        rows = [(names[k], names[k + 1], _pose(rng), rng.choice([0.0, rng.uniform(-2.0, 2.0)]))
                for k in range(count)]
        msg = rm.tf_message([rm.transform_msg(p, c, pose, ns, z=z) for p, c, pose, z in rows])
        assert cdr.tf_message_cdr(rows, ns) == _generic(msg, "tf2_msgs/msg/TFMessage")


def test_tf_message_bytes_of_the_recorder_frames():
    rng = random.Random(7)
    rows = [("map", "odom", _pose(rng), 0.0), ("odom", "base_footprint", _pose(rng), 0.0)]
    for tfs in (rows, rows[1:]):
        msg = rm.tf_message([rm.transform_msg(p, c, pose, 5, z=z) for p, c, pose, z in tfs])
        assert cdr.tf_message_cdr(tfs, 5) == _generic(msg, "tf2_msgs/msg/TFMessage")


@pytest.mark.parametrize("seed", SEEDS)
def test_twist_bytes_match_serialize_cdr(seed):
    rng = random.Random(seed)
    for _ in range(10):
        tw = _twist(rng)
        assert cdr.twist_cdr(tw) == _generic(rm.twist_msg(tw), "geometry_msgs/msg/Twist")
        ns = _stamp_ns(rng)
        frame = _frame(rng)
        expected = _generic(rm.twist_stamped_msg(tw, ns, frame_id=frame),
                            "geometry_msgs/msg/TwistStamped")
        assert cdr.twist_stamped_cdr(tw, ns, frame_id=frame) == expected
    expected = _generic(rm.twist_stamped_msg(Twist(0.1, 0.2), 3), "geometry_msgs/msg/TwistStamped")
    assert cdr.twist_stamped_cdr(Twist(0.1, 0.2), 3) == expected


@pytest.mark.parametrize("seed", SEEDS)
def test_laser_scan_bytes_match_serialize_cdr(seed):
    from cleanbot.core.types import LaserScan

    rng = random.Random(seed)
    nrng = np.random.default_rng(seed)
    for _ in range(6):
        n = rng.randint(1, 400)
        ranges = nrng.uniform(0.0, 4.0, n)
        ranges[nrng.random(n) < 0.1] = np.inf
        ranges[nrng.random(n) < 0.1] = np.nan
        scan = LaserScan(ranges, rng.uniform(-3.2, 0.0), rng.uniform(1e-3, 0.05), 0.12, 3.5,
                         stamp=rng.uniform(0.0, 1e4), frame_id=_frame(rng))
        ns, period = _stamp_ns(rng), rng.choice([0.0, 0.2])
        expected = _generic(rm.laser_scan_msg(scan, ns, scan_time=period),
                            "sensor_msgs/msg/LaserScan")
        assert cdr.laser_scan_cdr(scan, ns, scan_time=period) == expected


def test_special_values_keep_their_bits():
    tw = Twist(-0.0, math.inf)
    assert cdr.twist_cdr(tw) == _generic(rm.twist_msg(tw), "geometry_msgs/msg/Twist")
    odom = Odometry(pose=Pose2D(-0.0, 1e300, math.pi), twist=Twist(math.nan, -math.inf))
    cov = np.full((3, 3), np.nan)
    expected = _generic(rm.odometry_msg(odom, 1, pose_covariance=cov), "nav_msgs/msg/Odometry")
    assert cdr.odometry_cdr(odom, 1, pose_covariance=cov) == expected


def test_encoders_refuse_what_the_messages_refuse():
    with pytest.raises(ConfigError):
        cdr.odometry_cdr(Odometry(pose=Pose2D()), -1)
    with pytest.raises(ConfigError):
        cdr.odometry_cdr(Odometry(pose=Pose2D()), 0, twist_covariance=np.eye(2))
    with pytest.raises(ConfigError):
        cdr.twist_stamped_cdr(Twist(), -5)
    with pytest.raises(ConfigError):
        cdr.tf_message_cdr([("odom", "odom", Pose2D(), 0.0)], 0)
    with pytest.raises(ConfigError):
        cdr.tf_message_cdr([("", "odom", Pose2D(), 0.0)], 0)
    with pytest.raises(ConfigError):
        cdr.tf_message_cdr([("map", "odom", Pose2D(), 0.0)], -1)
    from cleanbot.core.types import LaserScan

    scan = LaserScan(np.ones(3), 0.0, 0.1, 0.1, 3.5)
    with pytest.raises(ConfigError):
        cdr.laser_scan_cdr(scan, -1)
    with pytest.raises(ConfigError):
        cdr.laser_scan_cdr(scan, 0, scan_time=-0.2)


# ------------------------------------------------------------------ bag round trip
def test_fast_topics_read_back_with_the_rosbags_reader(tmp_path):
    from rosbags.rosbag2 import Reader

    rng = random.Random(3)
    rows = []
    path = tmp_path / "fast"
    with BagRecorder(path, start_time=10.0) as bag:
        for k in range(20):
            t = 0.1 * k
            odom = Odometry(pose=_pose(rng), twist=_twist(rng), stamp=t)
            m2o = _pose(rng) if k % 2 else None
            cmd = _twist(rng)
            pcov = np.diag([0.1, 0.2, 0.3]) if k % 3 == 0 else None
            bag.write_odom(odom, pose_covariance=pcov)
            bag.write_tf(m2o, odom.pose, t)
            bag.write_cmd_vel(cmd, t)
            rows.append((bag.stamp_ns(t), odom, m2o, cmd, pcov))

    ts = rm.typestore()
    got: dict[str, list] = {}
    with Reader(path) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, t_ns, raw in reader.messages():
            got.setdefault(conn.topic, []).append((t_ns, bytes(raw),
                                                   ts.deserialize_cdr(raw, conn.msgtype)))
    assert types == {"/odom": "nav_msgs/msg/Odometry", "/tf": "tf2_msgs/msg/TFMessage",
                     "/cmd_vel": "geometry_msgs/msg/Twist"}
    assert [len(got[t]) for t in ("/odom", "/tf", "/cmd_vel")] == [20, 20, 20]

    for (ns, odom, m2o, cmd, pcov), o, tf, c in zip(
        rows, got["/odom"], got["/tf"], got["/cmd_vel"], strict=True
    ):
        sec, nanosec = divmod(ns, 1_000_000_000)
        # /odom
        t_ns, raw, msg = o
        assert t_ns == ns
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (sec, nanosec)
        assert (msg.header.frame_id, msg.child_frame_id) == ("odom", "base_footprint")
        p = msg.pose.pose
        assert (p.position.x, p.position.y, p.position.z) == (odom.pose.x, odom.pose.y, 0.0)
        q = p.orientation
        assert (q.x, q.y, q.z, q.w) == rm.quaternion_from_yaw(odom.pose.theta)
        assert (msg.twist.twist.linear.x, msg.twist.twist.angular.z) == (odom.twist.v,
                                                                         odom.twist.w)
        np.testing.assert_array_equal(msg.pose.covariance, rm._covariance(pcov, "pose"))
        assert not msg.twist.covariance.any()
        assert raw == _generic(rm.odometry_msg(odom, ns, pose_covariance=pcov),
                               "nav_msgs/msg/Odometry")
        # /tf
        t_ns, raw, msg = tf
        assert t_ns == ns
        expected = [("odom", "base_footprint", odom.pose)]
        if m2o is not None:
            expected.insert(0, ("map", "odom", m2o))
        assert len(msg.transforms) == len(expected)
        for x, (parent, child, pose) in zip(msg.transforms, expected, strict=True):
            assert (x.header.frame_id, x.child_frame_id) == (parent, child)
            assert (x.header.stamp.sec, x.header.stamp.nanosec) == (sec, nanosec)
            tr, r = x.transform.translation, x.transform.rotation
            assert (tr.x, tr.y, tr.z) == (pose.x, pose.y, 0.0)
            assert (r.x, r.y, r.z, r.w) == rm.quaternion_from_yaw(pose.theta)
        # /cmd_vel
        t_ns, raw, msg = c
        assert t_ns == ns
        assert (msg.linear.x, msg.linear.y, msg.linear.z) == (cmd.v, 0.0, 0.0)
        assert (msg.angular.x, msg.angular.y, msg.angular.z) == (0.0, 0.0, cmd.w)


def test_stamped_cmd_vel_reads_back(tmp_path):
    from rosbags.rosbag2 import Reader

    rng = random.Random(5)
    cmds = [_twist(rng) for _ in range(5)]
    with BagRecorder(tmp_path / "b", stamped_cmd_vel=True) as bag:
        for k, tw in enumerate(cmds):
            bag.write_cmd_vel(tw, 0.05 * k + 0.001)
    ts = rm.typestore()
    with Reader(tmp_path / "b") as reader:
        out = [(t, ts.deserialize_cdr(raw, conn.msgtype)) for conn, t, raw in reader.messages()]
    assert len(out) == len(cmds)
    for k, ((t_ns, msg), tw) in enumerate(zip(out, cmds, strict=True)):
        assert t_ns == rm.to_nanoseconds(0.05 * k + 0.001)
        assert msg.header.frame_id == "base_link"
        assert msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec == t_ns
        assert (msg.twist.linear.x, msg.twist.angular.z) == (tw.v, tw.w)


def test_fast_path_after_close_refuses(tmp_path):
    bag = BagRecorder(tmp_path / "b")
    bag.write_tf(None, Pose2D(), 0.1)
    bag.close()
    for write in (lambda: bag.write_tf(None, Pose2D(), 0.2),
                  lambda: bag.write_odom(Pose2D(), 0.2),
                  lambda: bag.write_cmd_vel(Twist(), 0.2)):
        with pytest.raises(LogFormatError):
            write()
