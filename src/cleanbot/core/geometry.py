"""SE(2) geometry: poses, composition, and vectorised point transforms.

Conventions follow REP 103: x forward, y left, angles in radians, counter-clockwise
positive, wrapped to [-pi, pi).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Pose2D", "wrap_angle", "transform_points", "compose_arrays", "relative_arrays"]


def wrap_angle(a):
    """Wrap an angle (scalar or array) to [-pi, pi).

    >>> round(wrap_angle(3 * math.pi / 2), 6)
    -1.570796
    """
    if isinstance(a, np.ndarray):
        inside = (a >= -np.pi) & (a < np.pi)
        return np.where(inside, a, (a + np.pi) % (2.0 * np.pi) - np.pi)
    a = float(a)
    if -math.pi <= a < math.pi:  # leave in-range angles bit-exact
        return a
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True, slots=True)
class Pose2D:
    """A planar pose (x, y, theta): a rigid transform from a child frame to a parent frame.

    ``a @ b`` composes (``a ⊕ b``): the pose ``b`` expressed in ``a``'s frame, seen from
    ``a``'s parent. ``a.inverse() @ b`` is ``b`` relative to ``a`` (``a ⊖ b``).

    >>> p = Pose2D(1.0, 0.0, math.pi / 2) @ Pose2D(1.0, 0.0, 0.0)
    >>> round(p.x, 9), round(p.y, 9), round(p.theta, 9)
    (1.0, 1.0, 1.570796327)
    """

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "x", float(self.x))
        object.__setattr__(self, "y", float(self.y))
        t = float(self.theta)
        if not -math.pi <= t < math.pi:  # as wrap_angle, inline: poses are made by the million
            t = (t + math.pi) % (2.0 * math.pi) - math.pi
        object.__setattr__(self, "theta", t)

    def __matmul__(self, other: Pose2D) -> Pose2D:
        c, s = math.cos(self.theta), math.sin(self.theta)
        return Pose2D(
            self.x + c * other.x - s * other.y,
            self.y + s * other.x + c * other.y,
            self.theta + other.theta,
        )

    def inverse(self) -> Pose2D:
        c, s = math.cos(self.theta), math.sin(self.theta)
        return Pose2D(-c * self.x - s * self.y, s * self.x - c * self.y, -self.theta)

    def relative_to(self, base: Pose2D) -> Pose2D:
        """This pose expressed in ``base``'s frame: ``base⁻¹ ⊕ self``."""
        return base.inverse() @ self

    def transform_point(self, px: float, py: float) -> tuple[float, float]:
        c, s = math.cos(self.theta), math.sin(self.theta)
        return self.x + c * px - s * py, self.y + s * px + c * py

    def distance_to(self, other: Pose2D) -> float:
        return math.hypot(other.x - self.x, other.y - self.y)

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.theta])

    @classmethod
    def from_array(cls, a) -> Pose2D:
        return cls(float(a[0]), float(a[1]), float(a[2]))

    def matrix(self) -> np.ndarray:
        """3x3 homogeneous matrix."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        return np.array([[c, -s, self.x], [s, c, self.y], [0.0, 0.0, 1.0]])


def transform_points(pose, pts: np.ndarray) -> np.ndarray:
    """Apply ``pose`` (a :class:`Pose2D` or an ``(x, y, theta)`` array) to an (N, 2) array
    of points in its child frame.

    >>> transform_points(np.array([1.0, 0.0, math.pi / 2]), [[1.0, 0.0]]).round(6).tolist()
    [[1.0, 1.0]]
    """
    if isinstance(pose, Pose2D):
        x, y, th = pose.x, pose.y, pose.theta
    else:
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
    c, s = math.cos(th), math.sin(th)
    pts = np.asarray(pts, dtype=float)
    out = np.empty_like(pts)
    out[:, 0] = x + c * pts[:, 0] - s * pts[:, 1]
    out[:, 1] = y + s * pts[:, 0] + c * pts[:, 1]
    return out


def compose_arrays(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise ``a ⊕ b`` for (N, 3) arrays of poses (broadcasts a (3,) operand)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    out[..., 1] = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    out[..., 2] = wrap_angle(a[..., 2] + b[..., 2])
    return out


def relative_arrays(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise ``a⁻¹ ⊕ b`` (b expressed in a's frame) for (N, 3) arrays of poses."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    dx = b[..., 0] - a[..., 0]
    dy = b[..., 1] - a[..., 1]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = c * dx + s * dy
    out[..., 1] = -s * dx + c * dy
    out[..., 2] = wrap_angle(b[..., 2] - a[..., 2])
    return out
