"""Record a run as a ROS 2 bag (rosbag2, MCAP storage) of standard message types.

:class:`BagRecorder` writes what a run produced to the topics a ROS 2 navigation stack
publishes, so that Foxglove, ``ros2 bag play`` or any rosbag2 reader opens the log:

==============  ===============================  ====================================
topic           type                             frames
==============  ===============================  ====================================
``/map``        ``nav_msgs/msg/OccupancyGrid``   ``map``
``/scan``       ``sensor_msgs/msg/LaserScan``    the lidar's (``hokuyo_link``)
``/odom``       ``nav_msgs/msg/Odometry``        ``odom`` → ``base_footprint``
``/tf``         ``tf2_msgs/msg/TFMessage``       ``map → odom``, ``odom → base_footprint``
``/tf_static``  ``tf2_msgs/msg/TFMessage``       ``base_footprint → base_link → hokuyo_link``
``/plan``       ``nav_msgs/msg/Path``            ``map``
``/cmd_vel``    ``geometry_msgs/msg/Twist``      (``TwistStamped``, ``base_link``, on request)
==============  ===============================  ====================================

``/cmd_vel`` is ``geometry_msgs/Twist``, what Nav2 Jazzy's controller server and velocity
smoother publish by default (``enable_stamped_cmd_vel: false``); ``stamped_cmd_vel=True``
writes ``geometry_msgs/TwistStamped`` instead (Nav2 with ``enable_stamped_cmd_vel:
true``, the default from Kilted on). ``/map`` and ``/tf_static`` are offered with
transient-local durability (latched, as map_server and the static broadcaster publish
them), so ``ros2 bag play`` re-publishes them to late subscribers.

Time: every message is stamped — and logged — at ``start_time + stamp`` in whole
nanoseconds, where ``stamp`` is the simulator's clock (s). The default ``start_time`` 0
keeps pure sim time (play back with ``ros2 bag play --clock`` and ``use_sim_time``).

The bag (rosbag2 format version 8, written by ROS 2 Jazzy) is built in a hidden
temporary directory beside the destination and moved into place when the recorder is
closed; an exception inside the ``with`` block discards it. A reader therefore finds
either a complete bag under the final name or none — never a half-written one.
Message definitions come from the ROS 2 Jazzy type store of ``rosbags``
(:mod:`cleanbot.io.ros_messages`); MCAP chunks are zstd-compressed unless
``compress=False``. The high-rate topics ``/odom``, ``/tf`` and ``/cmd_vel`` are encoded
straight to CDR by :mod:`cleanbot.io.cdr` (the same bytes as the type store's
serializer); the others go through ``serialize_cdr``.

>>> import tempfile, pathlib
>>> from cleanbot.core.types import Twist
>>> with tempfile.TemporaryDirectory() as d:
...     with BagRecorder(pathlib.Path(d) / "run") as bag:
...         bag.write_cmd_vel(Twist(0.2, 0.1), 0.5)
...     sorted(p.name for p in (pathlib.Path(d) / "run").iterdir())
['metadata.yaml', 'run.mcap']
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path as FsPath
from typing import Any

from cleanbot.core.errors import ConfigError, LogFormatError
from cleanbot.core.geometry import Pose2D
from cleanbot.core.types import LaserScan, Odometry, Path, Twist
from cleanbot.io import cdr
from cleanbot.io import ros_messages as rm
from cleanbot.maps.grid import OccupancyGrid

__all__ = [
    "TOPICS",
    "BAG_VERSION",
    "BagRecorder",
    "static_transforms",
    "read_bag_messages",
    "bag_topic_counts",
]

#: rosbag2 metadata version written (that of ROS 2 Jazzy).
BAG_VERSION = 8

#: Topic → message type written by :class:`BagRecorder` (``/cmd_vel`` unstamped).
TOPICS: dict[str, str] = {
    "/map": "nav_msgs/msg/OccupancyGrid",
    "/scan": "sensor_msgs/msg/LaserScan",
    "/odom": "nav_msgs/msg/Odometry",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/plan": "nav_msgs/msg/Path",
    "/cmd_vel": "geometry_msgs/msg/Twist",
}
_LATCHED = ("/map", "/tf_static")


def static_transforms(
    robot, *, base_frame: str = "base_footprint"
) -> list[tuple[str, str, Pose2D, float]]:
    """The fixed frames of ``robot`` as ``(parent, child, pose, z)``.

    ``base_footprint → base_link`` and ``base_link → <lidar frame>`` from the model's
    ``frames`` (link poses in ``base_footprint``); the lidar sits ``lidar.height`` above
    the floor.

    >>> from cleanbot.robot.description import load_robot_model
    >>> [(p, c) for p, c, _, _ in static_transforms(load_robot_model())]
    [('base_footprint', 'base_link'), ('base_link', 'hokuyo_link')]
    """
    frames = robot.frames
    lidar = robot.lidar.frame
    for name in ("base_link", lidar):
        if name not in frames:
            raise ConfigError(f"robot model has no frame {name!r} (frames: {sorted(frames)})")
    base_link = frames["base_link"]
    return [
        (base_frame, "base_link", base_link, 0.0),
        ("base_link", lidar, base_link.inverse() @ frames[lidar], float(robot.lidar.height)),
    ]


class BagRecorder:
    """Write a run to a rosbag2 directory with MCAP storage (see the module docs).

    Parameters
    ----------
    path : the bag directory to create (``<path>/<name>.mcap`` + ``metadata.yaml``).
    start_time : time (s) that sim time 0 is written as (0: pure sim time).
    robot : a :class:`~cleanbot.robot.model.RobotModel`; when given, ``/tf_static`` is
        written at once (:meth:`write_static_tf`) and ``scan_time`` is the lidar's period.
    stamped_cmd_vel : write ``/cmd_vel`` as ``geometry_msgs/TwistStamped``.
    compress : zstd-compress the MCAP chunks.
    overwrite : replace an existing bag at ``path`` when closing (otherwise refuse).

    Attributes
    ----------
    counts : messages written so far, per topic.
    """

    map_frame = "map"
    odom_frame = "odom"
    base_frame = "base_footprint"

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        start_time: float = 0.0,
        robot=None,
        stamped_cmd_vel: bool = False,
        compress: bool = True,
        overwrite: bool = True,
    ) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

        self.path = FsPath(path)
        self._offset_ns = rm.to_nanoseconds(start_time)
        self.overwrite = bool(overwrite)
        self._check_destination()
        self.stamped_cmd_vel = bool(stamped_cmd_vel)
        self.scan_time = 1.0 / robot.lidar.rate_hz if robot is not None else 0.0
        self.counts: dict[str, int] = {}
        self._types = dict(TOPICS)
        if self.stamped_cmd_vel:
            self._types["/cmd_vel"] = "geometry_msgs/msg/TwistStamped"
        self._ts = rm.typestore()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stage = FsPath(
            tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".part", dir=self.path.parent)
        )
        self._writer = Writer(
            self._stage / self.path.name, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP
        )
        if compress:
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._connections: dict[str, Any] = {}
        self._closed = False
        try:
            self._writer.open()
            if robot is not None:
                self.write_static_tf(robot)
        except BaseException:
            self.abort()
            raise

    # ------------------------------------------------------------------ plumbing
    def _check_destination(self) -> None:
        p = self.path
        if not p.exists() and not p.is_symlink():
            return
        if not self.overwrite:
            raise ConfigError(f"bag {p} exists already; not overwriting")
        if not p.is_dir() or p.is_symlink() or not (
            (p / "metadata.yaml").is_file() or not any(p.iterdir())
        ):
            raise ConfigError(f"{p} exists and is not a rosbag2 directory; not replacing it")

    def _connection(self, topic: str):
        conn = self._connections.get(topic)
        if conn is None:
            qos = _latched_qos() if topic in _LATCHED else ()
            conn = self._writer.add_connection(
                topic, self._types[topic], typestore=self._ts, offered_qos_profiles=qos
            )
            self._connections[topic] = conn
            self.counts[topic] = 0
        return conn

    def stamp_ns(self, stamp: float) -> int:
        """Bag time (ns) of a sim time ``stamp`` (s)."""
        return self._offset_ns + rm.to_nanoseconds(stamp)

    def _write(self, topic: str, msg, stamp_ns: int) -> None:
        self._write_cdr(topic, self._ts.serialize_cdr(msg, self._types[topic]), stamp_ns)

    def _write_cdr(self, topic: str, data: bytes | memoryview, stamp_ns: int) -> None:
        """Write a message already serialized (CDR, with its encapsulation header)."""
        if self._closed:
            raise LogFormatError(f"bag {self.path} is closed; cannot write {topic}")
        conn = self._connection(topic)
        self._writer.write(conn, stamp_ns, data)
        self.counts[topic] += 1

    # ------------------------------------------------------------------ topics
    def write_scan(self, scan: LaserScan, stamp: float | None = None) -> None:
        """``/scan`` (``stamp`` defaults to the scan's own)."""
        ns = self.stamp_ns(scan.stamp if stamp is None else stamp)
        self._write_cdr("/scan", cdr.laser_scan_cdr(scan, ns, scan_time=self.scan_time), ns)

    def write_odom(
        self,
        odom: Odometry | Pose2D,
        stamp: float | None = None,
        *,
        twist: Twist | None = None,
        pose_covariance=None,
        twist_covariance=None,
    ) -> None:
        """``/odom``: an :class:`Odometry` (its stamp unless ``stamp`` is given), or a pose
        with an optional ``twist``."""
        if isinstance(odom, Pose2D):
            if stamp is None:
                raise ConfigError("write_odom with a bare pose needs a stamp")
            odom = Odometry(pose=odom, twist=twist or Twist(), stamp=stamp)
        elif twist is not None:
            odom = Odometry(pose=odom.pose, twist=twist, stamp=odom.stamp)
        ns = self.stamp_ns(odom.stamp if stamp is None else stamp)
        data = cdr.odometry_cdr(
            odom, ns, frame_id=self.odom_frame, child_frame_id=self.base_frame,
            pose_covariance=pose_covariance, twist_covariance=twist_covariance,
        )
        self._write_cdr("/odom", data, ns)

    def write_tf(self, map_to_odom: Pose2D | None, odom_to_base: Pose2D, stamp: float) -> None:
        """``/tf``: ``map → odom`` (skipped when ``None``) and ``odom → base_footprint``."""
        ns = self.stamp_ns(stamp)
        odom_base = (self.odom_frame, self.base_frame, odom_to_base, 0.0)
        if map_to_odom is None:
            rows = (odom_base,)
        else:
            rows = ((self.map_frame, self.odom_frame, map_to_odom, 0.0), odom_base)
        self._write_cdr("/tf", cdr.tf_message_cdr(rows, ns), ns)

    def write_static_tf(
        self,
        robot=None,
        stamp: float = 0.0,
        *,
        transforms: Iterable[tuple[str, str, Pose2D, float]] | None = None,
    ) -> None:
        """``/tf_static``: :func:`static_transforms` of ``robot`` (or the given
        ``(parent, child, pose, z)`` rows) in one latched message."""
        if transforms is None:
            if robot is None:
                raise ConfigError("write_static_tf needs a robot model or transforms")
            transforms = static_transforms(robot, base_frame=self.base_frame)
        ns = self.stamp_ns(stamp)
        msgs = [rm.transform_msg(p, c, pose, ns, z=z) for p, c, pose, z in transforms]
        if not msgs:
            raise ConfigError("write_static_tf needs at least one transform")
        self._write("/tf_static", rm.tf_message(msgs), ns)

    def write_map(self, grid: OccupancyGrid, stamp: float) -> None:
        """``/map`` in the ``map`` frame."""
        ns = self.stamp_ns(stamp)
        self._write("/map", rm.occupancy_grid_msg(grid, ns, frame_id=self.map_frame), ns)

    def write_plan(self, path: Path, stamp: float) -> None:
        """``/plan`` (in the path's own frame, ``map`` for the planners' paths)."""
        ns = self.stamp_ns(stamp)
        self._write("/plan", rm.path_msg(path, ns), ns)

    def write_cmd_vel(self, twist: Twist, stamp: float) -> None:
        """``/cmd_vel``: ``Twist``, or ``TwistStamped`` in ``base_link`` when stamped."""
        ns = self.stamp_ns(stamp)
        if self.stamped_cmd_vel:
            data = cdr.twist_stamped_cdr(twist, ns, frame_id="base_link")
        else:
            data = cdr.twist_cdr(twist)
        self._write_cdr("/cmd_vel", data, ns)

    # ------------------------------------------------------------------ life cycle
    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> FsPath:
        """Finish the bag and move it to ``path`` (replacing an older bag there);
        returns ``path``. Closing twice does nothing."""
        if self._closed:
            return self.path
        try:
            self._writer.close()
            built = self._stage / self.path.name
            _fsync_tree(built)
            self._check_destination()
            if self.path.exists():
                old = self._stage / ".replaced"
                os.replace(self.path, old)
            os.replace(built, self.path)
            _fsync_dir(self.path.parent)
        except BaseException:
            self.abort()
            raise
        self._closed = True
        shutil.rmtree(self._stage, ignore_errors=True)
        return self.path

    def abort(self) -> None:
        """Discard the bag being written; ``path`` is left as it was."""
        if self._closed:
            return
        self._closed = True
        with contextlib.suppress(Exception):
            self._writer.abort()
        shutil.rmtree(self._stage, ignore_errors=True)

    def __enter__(self) -> BagRecorder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def _latched_qos():
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    zero = QosTime(0, 0)
    return [Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
                zero, zero, QosLiveliness.AUTOMATIC, zero, False)]


def _fsync_tree(root: FsPath) -> None:
    for p in root.iterdir():
        if p.is_file():
            with open(p, "rb") as fh:
                os.fsync(fh.fileno())
    _fsync_dir(root)


def _fsync_dir(path: FsPath) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


# ---------------------------------------------------------------------------- reading
def read_bag_messages(
    path: str | os.PathLike[str], topics: Iterable[str] | None = None
) -> Iterator[tuple[str, int, Any]]:
    """Yield ``(topic, log time ns, message)`` from a rosbag2 bag in log-time order,
    deserialised with the ROS 2 Jazzy message definitions."""
    from rosbags.rosbag2 import Reader

    p = FsPath(path)
    if not p.exists():
        raise LogFormatError(f"bag {p} does not exist")
    ts = rm.typestore()
    wanted = None if topics is None else set(topics)
    try:
        reader = Reader(p)
        reader.open()
    except Exception as e:  # rosbags raises its own error types
        raise LogFormatError(f"cannot open bag {p}: {e}") from e
    try:
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        for c in conns:
            if c.msgtype not in ts.types:
                raise LogFormatError(f"bag {p}: unknown message type {c.msgtype} on {c.topic}")
        for conn, t_ns, raw in reader.messages(connections=conns):
            yield conn.topic, int(t_ns), ts.deserialize_cdr(raw, conn.msgtype)
    finally:
        reader.close()


def bag_topic_counts(path: str | os.PathLike[str]) -> dict[str, tuple[str, int]]:
    """``topic → (message type, message count)`` from a bag's metadata."""
    from rosbags.rosbag2 import Reader

    p = FsPath(path)
    try:
        with Reader(p) as reader:
            return {c.topic: (c.msgtype, int(c.msgcount)) for c in reader.connections}
    except FileNotFoundError as e:
        raise LogFormatError(f"bag {p} does not exist") from e
    except Exception as e:
        raise LogFormatError(f"cannot open bag {p}: {e}") from e
