"""Direct CDR encoding of the bag's high-rate messages.

:mod:`cleanbot.io.bag` writes ``/odom``, ``/tf`` and ``/cmd_vel`` at the control rate and
``/scan`` at the lidar's;
building a ``rosbags`` message object for each and running the type store's generic
``serialize_cdr`` dominates the cost of recording. The encoders here go straight from the
core objects to the serialized bytes with one precompiled :class:`struct.Struct` per
message layout:

=============================  =============================================
function                       bytes of ``typestore().serialize_cdr`` of
=============================  =============================================
:func:`odometry_cdr`           :func:`~cleanbot.io.ros_messages.odometry_msg`
:func:`tf_message_cdr`         :func:`~cleanbot.io.ros_messages.tf_message` of
                               :func:`~cleanbot.io.ros_messages.transform_msg`
:func:`twist_cdr`              :func:`~cleanbot.io.ros_messages.twist_msg`
:func:`twist_stamped_cdr`      :func:`~cleanbot.io.ros_messages.twist_stamped_msg`
:func:`laser_scan_cdr`         :func:`~cleanbot.io.ros_messages.laser_scan_msg`
=============================  =============================================

Each returns exactly the bytes of the generic path on a little-endian host (the
encapsulation header ``00 01 00 00``, CDR_LE, then the message).

Layout rules (CDR, as ``rosbags`` writes it): offsets count from the end of the 4-byte
encapsulation header; a primitive of size ``n`` starts at a multiple of ``n`` (zero
padding before it); a string is a ``uint32`` length (UTF-8 bytes + the NUL) followed by
the bytes and a NUL, and is aligned as its length (4). The frame-id strings — with the
padding around them, which depends on where in the message they fall — are encoded once
per frame set and offset and packed as one fixed ``s`` field.

>>> from cleanbot.core.types import Twist
>>> twist_cdr(Twist(1.0, 0.0))[:12].hex()
'00010000000000000000f03f'
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from functools import lru_cache

from cleanbot.core.geometry import Pose2D
from cleanbot.core.types import LaserScan, Odometry, Twist
from cleanbot.io.ros_messages import (
    _covariance,
    check_transform_frames,
    quaternion_from_yaw,
    scan_ranges32,
    stamp_parts,
)

__all__ = [
    "CDR_LE_HEADER",
    "laser_scan_cdr",
    "odometry_cdr",
    "tf_message_cdr",
    "twist_cdr",
    "twist_stamped_cdr",
]

#: The CDR encapsulation header of little-endian plain CDR (``CDR_LE``).
CDR_LE_HEADER = b"\x00\x01\x00\x00"

_ZERO_COVARIANCE = bytes(36 * 8)

#: ``geometry_msgs/Twist``: the header and six float64 (linear x y z, angular x y z).
_TWIST = struct.Struct("<4s6d")


def _pad(pos: int, align: int) -> int:
    """Zero bytes needed at ``pos`` to reach a multiple of ``align``."""
    return -pos % align


@lru_cache(maxsize=256)
def _strings_block(pos: int, strings: tuple[str, ...], align: int = 8) -> tuple[bytes, int]:
    """``strings`` encoded from offset ``pos`` (each aligned to 4), padded to a multiple
    of ``align`` for the numbers that follow (8: float64); returns the block and the
    offset after it."""
    out = bytearray()
    for s in strings:
        out += bytes(_pad(pos + len(out), 4))
        data = s.encode() + b"\x00"
        out += struct.pack("<I", len(data)) + data
    out += bytes(_pad(pos + len(out), align))
    return bytes(out), pos + len(out)


#: The twist of ``nav_msgs/Odometry`` (six float64), between the two covariances.
_ODOM_TWIST = struct.Struct("<6d")


@lru_cache(maxsize=64)
def _odometry_layout(frame_id: str, child_frame_id: str) -> tuple[struct.Struct, bytes]:
    # header.stamp (int32 sec, uint32 nanosec) at 0, the two frame ids from 8, then the
    # pose (7 float64); its covariance, the twist and the twist's covariance follow
    block, _ = _strings_block(8, (frame_id, child_frame_id))
    return struct.Struct(f"<4siI{len(block)}s7d"), block


def odometry_cdr(
    odom: Odometry,
    stamp_ns: int,
    *,
    frame_id: str = "odom",
    child_frame_id: str = "base_footprint",
    pose_covariance=None,
    twist_covariance=None,
) -> bytes:
    """CDR of ``nav_msgs/Odometry``: the bytes of ``serialize_cdr`` of
    :func:`~cleanbot.io.ros_messages.odometry_msg` with the same arguments.

    Parameters
    ----------
    odom : pose, body twist (its stamp is not used: ``stamp_ns`` is).
    stamp_ns : header stamp (ns, >= 0).
    frame_id, child_frame_id : the pose's frame and the twist's (body) frame.
    pose_covariance, twist_covariance : 3x3 over ``(x, y, yaw)`` or 6x6; zero when omitted.

    Returns
    -------
    bytes
        The serialized message with its encapsulation header.
    """
    sec, nanosec = stamp_parts(stamp_ns)
    head, block = _odometry_layout(str(frame_id), str(child_frame_id))
    pose = odom.pose
    qx, qy, qz, qw = quaternion_from_yaw(pose.theta)
    tw = odom.twist
    pcov = (
        _ZERO_COVARIANCE if pose_covariance is None
        else _covariance(pose_covariance, "pose").tobytes()
    )
    tcov = (
        _ZERO_COVARIANCE if twist_covariance is None
        else _covariance(twist_covariance, "twist").tobytes()
    )
    return b"".join((
        head.pack(CDR_LE_HEADER, sec, nanosec, block, pose.x, pose.y, 0.0, qx, qy, qz, qw),
        pcov,
        _ODOM_TWIST.pack(float(tw.v), 0.0, 0.0, 0.0, 0.0, float(tw.w)),
        tcov,
    ))


@lru_cache(maxsize=64)
def _tf_layout(frames: tuple[tuple[str, str], ...]) -> tuple[struct.Struct, tuple[bytes, ...]]:
    # uint32 count at 0; each TransformStamped: stamp (aligned 4), frame_id, child_frame_id,
    # then translation (3 float64) and rotation (4 float64), aligned 8
    fmt = ["<4sI"]
    blocks = []
    pos = 4
    for parent, child in frames:
        check_transform_frames(parent, child)
        pos += _pad(pos, 4) + 8
        block, pos = _strings_block(pos, (parent, child))
        pos += 7 * 8
        blocks.append(block)
        fmt.append(f"iI{len(block)}s7d")
    return struct.Struct("".join(fmt)), tuple(blocks)


def tf_message_cdr(transforms: Sequence[tuple[str, str, Pose2D, float]], stamp_ns: int) -> bytes:
    """CDR of ``tf2_msgs/TFMessage``: the bytes of ``serialize_cdr`` of
    ``tf_message([transform_msg(parent, child, pose, stamp_ns, z=z), ...])``.

    Parameters
    ----------
    transforms : ``(parent, child, pose, z)`` rows, the child's pose in the parent.
    stamp_ns : header stamp of every transform (ns, >= 0).

    Returns
    -------
    bytes
        The serialized message with its encapsulation header.
    """
    sec, nanosec = stamp_parts(stamp_ns)
    frames = []
    values: list = [CDR_LE_HEADER, 0]
    for parent, child, pose, z in transforms:
        frames.append((str(parent), str(child)))
        qx, qy, qz, qw = quaternion_from_yaw(pose.theta)
        values += (sec, nanosec, b"", pose.x, pose.y, float(z), qx, qy, qz, qw)
    layout, blocks = _tf_layout(tuple(frames))
    values[1] = len(blocks)
    values[4::10] = blocks  # each transform's frame-id block (10 values per transform)
    return layout.pack(*values)


def twist_cdr(twist: Twist) -> bytes:
    """CDR of ``geometry_msgs/Twist`` (``linear.x = v``, ``angular.z = w``): the bytes of
    ``serialize_cdr`` of :func:`~cleanbot.io.ros_messages.twist_msg`."""
    return _TWIST.pack(CDR_LE_HEADER, float(twist.v), 0.0, 0.0, 0.0, 0.0, float(twist.w))


@lru_cache(maxsize=64)
def _twist_stamped_layout(frame_id: str) -> tuple[struct.Struct, bytes]:
    block, _ = _strings_block(8, (frame_id,))
    return struct.Struct(f"<4siI{len(block)}s6d"), block


def twist_stamped_cdr(twist: Twist, stamp_ns: int, *, frame_id: str = "base_link") -> bytes:
    """CDR of ``geometry_msgs/TwistStamped``: the bytes of ``serialize_cdr`` of
    :func:`~cleanbot.io.ros_messages.twist_stamped_msg` with the same arguments."""
    sec, nanosec = stamp_parts(stamp_ns)
    layout, block = _twist_stamped_layout(str(frame_id))
    return layout.pack(
        CDR_LE_HEADER, sec, nanosec, block, float(twist.v), 0.0, 0.0, 0.0, 0.0, float(twist.w)
    )


@lru_cache(maxsize=64)
def _laser_scan_layout(frame_id: str) -> tuple[struct.Struct, bytes]:
    # header.stamp at 0, frame_id from 8; seven float32 (angle_min, angle_max,
    # angle_increment, time_increment, scan_time, range_min, range_max) aligned 4, then
    # the ranges' uint32 count; the float32 ranges and an empty intensities sequence follow
    block, _ = _strings_block(8, (frame_id,), 4)
    return struct.Struct(f"<4siI{len(block)}s7fI"), block


_NO_INTENSITIES = struct.pack("<I", 0)


def laser_scan_cdr(scan: LaserScan, stamp_ns: int, *, scan_time: float = 0.0) -> bytes:
    """CDR of ``sensor_msgs/LaserScan``: the bytes of ``serialize_cdr`` of
    :func:`~cleanbot.io.ros_messages.laser_scan_msg` with the same arguments (ranges
    below ``range_min``, ``nan`` in the core scan, written as ``-inf``)."""
    out = scan_ranges32(scan, scan_time)
    n = out.size
    sec, nanosec = stamp_parts(stamp_ns)
    head, block = _laser_scan_layout(str(scan.frame_id))
    return b"".join((
        head.pack(CDR_LE_HEADER, sec, nanosec, block, float(scan.angle_min),
                  float(scan.angle_min + (n - 1) * scan.angle_increment),
                  float(scan.angle_increment), 0.0, float(scan_time), float(scan.range_min),
                  float(scan.range_max), n),
        out.tobytes(),
        _NO_INTENSITIES,
    ))
