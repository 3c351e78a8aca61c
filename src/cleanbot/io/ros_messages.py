"""Pure conversions from the package's own types to standard ROS 2 messages.

Each function takes a core object (:class:`~cleanbot.core.types.LaserScan`,
:class:`~cleanbot.core.types.Odometry`, :class:`~cleanbot.maps.grid.OccupancyGrid`, …)
and a time stamp and returns the message object of the ``rosbags`` type store
(:func:`typestore`, ROS 2 Jazzy definitions), ready for ``typestore().serialize_cdr``.
Nothing here touches a file; :mod:`cleanbot.io.bag` writes the messages.

Conventions
-----------
- Time: seconds (float) become ``builtin_interfaces/Time`` through whole nanoseconds
  (:func:`to_nanoseconds`), so a stamp and the bag's log time agree exactly.
- Poses are planar: ``z = 0``, orientation a rotation about ``z`` (``qx = qy = 0``,
  ``qz = sin θ/2``, ``qw = cos θ/2`` with ``qw >= 0``).
- ``sensor_msgs/LaserScan`` (REP 117): a beam that saw nothing within ``range_max`` is
  ``+inf`` (as in the core type); a reading below ``range_min`` — ``nan`` in the core
  type — is written as ``-inf``, REP 117's "too close to measure". The core scan is one
  instantaneous sweep, so ``time_increment`` is 0; ``scan_time`` is the period of the
  lidar when known.
- ``nav_msgs/OccupancyGrid``: the grid's own row-major layout, row 0 at the origin —
  exactly the message's convention (cell ``(row, col)`` is ``data[row * width + col]``;
  the ROS PGM row flip belongs to map files, not to this message).
- ``cmd_vel``: Nav2 Jazzy publishes ``geometry_msgs/Twist`` by default
  (``enable_stamped_cmd_vel: false``); :func:`twist_stamped_msg` gives the stamped form
  (``frame_id`` ``base_link``) for stacks that enable it (the default from Kilted on).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from functools import lru_cache
from typing import Any

import numpy as np

from cleanbot.core.errors import ConfigError
from cleanbot.core.geometry import Pose2D
from cleanbot.core.types import LaserScan, Odometry, Path, Twist
from cleanbot.maps.grid import OccupancyGrid

__all__ = [
    "ROS_DISTRO",
    "typestore",
    "to_nanoseconds",
    "stamp_parts",
    "time_msg",
    "header_msg",
    "quaternion_from_yaw",
    "yaw_from_quaternion",
    "pose_msg",
    "check_transform_frames",
    "transform_msg",
    "tf_message",
    "laser_scan_msg",
    "odometry_msg",
    "occupancy_grid_msg",
    "path_msg",
    "twist_msg",
    "twist_stamped_msg",
]

#: The ROS 2 distribution whose message definitions are written.
ROS_DISTRO = "jazzy"


@lru_cache(maxsize=1)
def typestore():
    """The ``rosbags`` type store of ROS 2 Jazzy (built once, on first use)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _types() -> dict[str, Any]:
    return typestore().types


def to_nanoseconds(t: float) -> int:
    """Seconds → whole nanoseconds (rounded to nearest), refusing negative or non-finite.

    >>> to_nanoseconds(1.5), to_nanoseconds(0.1)
    (1500000000, 100000000)
    """
    t = float(t)
    if not math.isfinite(t) or t < 0.0:
        raise ConfigError(f"a ROS time stamp must be a finite time >= 0 s, got {t}")
    return int(round(t * 1e9))


def stamp_parts(stamp_ns: int) -> tuple[int, int]:
    """``(sec, nanosec)`` of a stamp in nanoseconds, refusing a negative one.

    >>> stamp_parts(1_500_000_001)
    (1, 500000001)
    """
    stamp_ns = int(stamp_ns)
    if stamp_ns < 0:
        raise ConfigError(f"a ROS time stamp must be >= 0 ns, got {stamp_ns}")
    return divmod(stamp_ns, 1_000_000_000)


def time_msg(stamp_ns: int):
    """``builtin_interfaces/Time`` of a stamp in nanoseconds."""
    sec, nanosec = stamp_parts(stamp_ns)
    return _types()["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def header_msg(stamp_ns: int, frame_id: str):
    """``std_msgs/Header``."""
    return _types()["std_msgs/msg/Header"](stamp=time_msg(stamp_ns), frame_id=str(frame_id))


def quaternion_from_yaw(theta: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of a rotation by ``theta`` about ``z``, with ``w >= 0``.

    >>> [round(v, 6) for v in quaternion_from_yaw(math.pi / 2)]
    [0.0, 0.0, 0.707107, 0.707107]
    """
    half = 0.5 * math.remainder(float(theta), 2.0 * math.pi)  # |half| <= pi/2: w >= 0
    return 0.0, 0.0, math.sin(half), math.cos(half)


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rad, in ``[-π, π]``) of a quaternion (its rotation about ``z``)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _quaternion(theta: float):
    x, y, z, w = quaternion_from_yaw(theta)
    return _types()["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)


def pose_msg(pose: Pose2D):
    """``geometry_msgs/Pose`` of a planar pose (``z = 0``)."""
    t = _types()
    return t["geometry_msgs/msg/Pose"](
        position=t["geometry_msgs/msg/Point"](x=pose.x, y=pose.y, z=0.0),
        orientation=_quaternion(pose.theta),
    )


def check_transform_frames(parent: str, child: str) -> None:
    """Refuse a transform without two different, non-empty frame ids."""
    if not parent or not child or parent == child:
        raise ConfigError(f"a transform needs two different frame ids, got {parent!r}, {child!r}")


def transform_msg(parent: str, child: str, pose: Pose2D, stamp_ns: int, *, z: float = 0.0):
    """``geometry_msgs/TransformStamped``: ``child``'s pose in ``parent`` (height ``z``)."""
    check_transform_frames(parent, child)
    t = _types()
    return t["geometry_msgs/msg/TransformStamped"](
        header=header_msg(stamp_ns, parent),
        child_frame_id=str(child),
        transform=t["geometry_msgs/msg/Transform"](
            translation=t["geometry_msgs/msg/Vector3"](x=pose.x, y=pose.y, z=float(z)),
            rotation=_quaternion(pose.theta),
        ),
    )


def tf_message(transforms: Iterable[Any]):
    """``tf2_msgs/TFMessage`` holding ``transforms`` (``TransformStamped`` messages)."""
    return _types()["tf2_msgs/msg/TFMessage"](transforms=list(transforms))


def scan_ranges32(scan: LaserScan, scan_time: float = 0.0) -> np.ndarray:
    """The ranges of ``/scan`` (little-endian float32, ``nan`` written as ``-inf``), after
    checking the scan and ``scan_time``."""
    ranges = np.asarray(scan.ranges, dtype=np.float64)
    if ranges.ndim != 1 or ranges.size == 0:
        raise ConfigError(f"a laser scan needs a non-empty 1-D range array, got {ranges.shape}")
    if not (math.isfinite(scan_time) and scan_time >= 0.0):
        raise ConfigError(f"scan_time must be a finite time >= 0 s, got {scan_time}")
    out = ranges.astype("<f4")
    out[np.isnan(ranges)] = -np.inf
    return out


def laser_scan_msg(scan: LaserScan, stamp_ns: int, *, scan_time: float = 0.0):
    """``sensor_msgs/LaserScan`` of a core scan (see the module notes on REP 117).

    ``angle_max`` is the angle of the last beam, ``angle_min + (n - 1) angle_increment``.
    """
    out = scan_ranges32(scan, scan_time)
    n = out.size
    return _types()["sensor_msgs/msg/LaserScan"](
        header=header_msg(stamp_ns, scan.frame_id),
        angle_min=float(scan.angle_min),
        angle_max=float(scan.angle_min + (n - 1) * scan.angle_increment),
        angle_increment=float(scan.angle_increment),
        time_increment=0.0,
        scan_time=float(scan_time),
        range_min=float(scan.range_min),
        range_max=float(scan.range_max),
        ranges=out,
        intensities=np.zeros(0, dtype=np.float32),
    )


def _covariance(cov, what: str) -> np.ndarray:
    if cov is None:
        return np.zeros(36, dtype=np.float64)
    c = np.asarray(cov, dtype=np.float64)
    if c.shape == (3, 3):  # planar (x, y, yaw) → the 6x6 (x, y, z, roll, pitch, yaw) layout
        full = np.zeros((6, 6))
        idx = np.array([0, 1, 5])
        full[np.ix_(idx, idx)] = c
        c = full
    if c.size != 36:
        raise ConfigError(f"{what} covariance must be 3x3 (x, y, yaw) or 6x6, got {c.shape}")
    return np.ascontiguousarray(c.reshape(36))


def odometry_msg(
    odom: Odometry,
    stamp_ns: int,
    *,
    frame_id: str = "odom",
    child_frame_id: str = "base_footprint",
    pose_covariance=None,
    twist_covariance=None,
):
    """``nav_msgs/Odometry``: the pose in ``frame_id`` and the body twist in ``child_frame_id``.

    Covariances are 3x3 over ``(x, y, yaw)`` (placed into the 6x6 layout) or 6x6; zero
    (unknown) when omitted.
    """
    t = _types()
    tw = odom.twist
    twist = t["geometry_msgs/msg/Twist"](
        linear=t["geometry_msgs/msg/Vector3"](x=float(tw.v), y=0.0, z=0.0),
        angular=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=float(tw.w)),
    )
    return t["nav_msgs/msg/Odometry"](
        header=header_msg(stamp_ns, frame_id),
        child_frame_id=str(child_frame_id),
        pose=t["geometry_msgs/msg/PoseWithCovariance"](
            pose=pose_msg(odom.pose), covariance=_covariance(pose_covariance, "pose")
        ),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](
            twist=twist, covariance=_covariance(twist_covariance, "twist")
        ),
    )


def occupancy_grid_msg(grid: OccupancyGrid, stamp_ns: int, *, frame_id: str = "map"):
    """``nav_msgs/OccupancyGrid``: ``data[row * width + col]``, row 0 at the origin."""
    t = _types()
    data = np.ascontiguousarray(grid.data, dtype=np.int8).reshape(-1)
    info = t["nav_msgs/msg/MapMetaData"](
        map_load_time=time_msg(stamp_ns),
        resolution=float(grid.resolution),
        width=grid.width,
        height=grid.height,
        origin=pose_msg(grid.origin),
    )
    return t["nav_msgs/msg/OccupancyGrid"](
        header=header_msg(stamp_ns, frame_id), info=info, data=data.copy()
    )


def _path_yaw(path: Path) -> np.ndarray:
    xy = np.asarray(path.xy, dtype=float).reshape(-1, 2)
    if path.yaw is not None:
        yaw = np.asarray(path.yaw, dtype=float).reshape(-1)
        if yaw.shape[0] != xy.shape[0]:
            raise ConfigError(f"path has {xy.shape[0]} points but {yaw.shape[0]} headings")
        return yaw
    # no headings: face along the path (the last pose keeps the last segment's heading)
    if len(xy) < 2:
        return np.zeros(len(xy))
    d = np.diff(xy, axis=0)
    seg = np.arctan2(d[:, 1], d[:, 0])
    return np.concatenate([seg, seg[-1:]])


def path_msg(path: Path, stamp_ns: int, *, frame_id: str | None = None):
    """``nav_msgs/Path``: one ``PoseStamped`` per point, all stamped ``stamp_ns``.

    Headings come from ``path.yaw``; without them each pose faces the next point (as
    Nav2's planners orient their paths).
    """
    t = _types()
    frame = path.frame_id if frame_id is None else frame_id
    xy = np.asarray(path.xy, dtype=float).reshape(-1, 2)
    yaw = _path_yaw(path)
    poses = [
        t["geometry_msgs/msg/PoseStamped"](
            header=header_msg(stamp_ns, frame), pose=pose_msg(Pose2D(x, y, th))
        )
        for (x, y), th in zip(xy, yaw, strict=True)
    ]
    return t["nav_msgs/msg/Path"](header=header_msg(stamp_ns, frame), poses=poses)


def twist_msg(twist: Twist):
    """``geometry_msgs/Twist`` of a body twist: ``linear.x = v``, ``angular.z = w``."""
    t = _types()
    return t["geometry_msgs/msg/Twist"](
        linear=t["geometry_msgs/msg/Vector3"](x=float(twist.v), y=0.0, z=0.0),
        angular=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=float(twist.w)),
    )


def twist_stamped_msg(twist: Twist, stamp_ns: int, *, frame_id: str = "base_link"):
    """``geometry_msgs/TwistStamped`` (Nav2 with ``enable_stamped_cmd_vel: true``)."""
    return _types()["geometry_msgs/msg/TwistStamped"](
        header=header_msg(stamp_ns, frame_id), twist=twist_msg(twist)
    )
