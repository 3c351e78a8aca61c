"""Where the robot's pose in the map frame comes from: ground truth, or AMCL on a map.

A pose source takes every observation of the robot (scans, wheel ticks) and returns the
pose of ``base_footprint`` in ``map`` at the observation's time. The navigator and the
mission only see this interface, so a localizer replaces the simulator's ground truth
without any change to them.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from cleanbot.core.geometry import Pose2D, wrap_angle

__all__ = ["PoseSource", "GroundTruthPose", "AmclPose", "WallAlignedPose", "interpolate_pose"]


class PoseSource(Protocol):
    """Where the navigator learns the robot's pose in the map frame."""

    def update(self, obs) -> Pose2D:
        """Take one observation of the robot; return the pose at ``obs.time``."""


class GroundTruthPose:
    """The simulator's true pose."""

    def update(self, obs) -> Pose2D:
        return obs.pose


class AmclPose:
    """AMCL on a known map, fed with the lidar scans and wheel-encoder odometry.

    The pose is ``map→odom ⊕ odom→base``: the filter's latest correction applied to the
    odometry of this instant, so it moves smoothly between the 5 Hz filter updates.

    Parameters
    ----------
    grid : the known map.
    robot : the robot model (lidar pose and range, wheel geometry for odometry).
    initial : initial pose estimate (rviz's "2D Pose Estimate"); ``None`` starts global
        localization over all free space.
    covariance : 3x3 covariance of ``initial`` (the filter's default when omitted).
    params : :class:`~cleanbot.localization.AmclParams`.
    seed : seeds the filter's random generator.
    """

    def __init__(self, grid, robot, *, initial: Pose2D | None = None, covariance=None,
                 params=None, seed: int = 0) -> None:
        from cleanbot.localization import Amcl
        from cleanbot.robot.odometry import OdometryIntegrator

        self.amcl = Amcl(grid, params, rng=np.random.default_rng(seed),
                         lidar_pose=robot.lidar.pose, z_max=robot.lidar.range_max)
        if initial is None:
            self.amcl.global_localization()
        else:
            self.amcl.set_initial_pose(initial, covariance)
        self._odometry = OdometryIntegrator(robot)
        self._initial = initial
        self._prev: tuple[float, Pose2D] | None = None
        self.estimate = None  # the latest LocalizationEstimate

    @property
    def status(self) -> str:
        return "uncertain" if self.estimate is None else self.estimate.status

    def update(self, obs) -> Pose2D:
        odom = self._odometry.update(obs.ticks).pose
        prev_t, prev_odom = self._prev if self._prev is not None else (obs.time, odom)
        for scan in obs.scans:
            o = interpolate_pose(prev_odom, odom, prev_t, obs.time, scan.stamp)
            self.estimate = self.amcl.update(scan, o, scan.stamp)
        self._prev = (obs.time, odom)
        if self.estimate is not None:
            return self.estimate.map_to_odom @ odom
        if self._initial is not None:
            return self._initial
        return odom


class WallAlignedPose:
    """A pose source whose estimate is corrected by the wall alignment of each new scan.

    ``inner`` gives the estimate (e.g. :class:`AmclPose`) on the map ``grid``. On each scan
    :class:`~cleanbot.localization.wall_align.WallAligner` (``params``: its
    :class:`~cleanbot.localization.wall_align.WallAlignParams`) first corrects heading and
    position on the walls of the whole room, then the position on the walls next to the
    robot; the correction (``shift``, ``turn``) is kept until the next scan. Other
    attributes are the inner source's.
    """

    def __init__(self, inner, grid, robot, params=None) -> None:
        from cleanbot.localization.wall_align import WallAligner

        self.inner = inner
        self.aligner = WallAligner(grid, params)
        self._lidar = robot.lidar.pose
        self._prev: tuple[float, Pose2D] | None = None
        self.shift = (0.0, 0.0)
        self.turn = 0.0

    def update(self, obs) -> Pose2D:
        pose = self.inner.update(obs)
        if obs.scans:
            scan = obs.scans[-1]
            t0, before = self._prev if self._prev is not None else (obs.time, pose)
            at = interpolate_pose(before, pose, t0, obs.time, scan.stamp)
            fixed, _ = self.aligner.correct(scan, at @ self._lidar, at)
            tx, ty, _ = self.aligner.shift(scan, fixed @ self._lidar, fixed)
            self.shift = (fixed.x - at.x + tx, fixed.y - at.y + ty)
            self.turn = wrap_angle(fixed.theta - at.theta)
        self._prev = (obs.time, pose)
        tx, ty = self.shift
        return Pose2D(pose.x + tx, pose.y + ty, wrap_angle(pose.theta + self.turn))

    def __getattr__(self, name):
        return getattr(self.inner, name)


def interpolate_pose(a: Pose2D | None, b: Pose2D, ta: float, tb: float, t: float) -> Pose2D:
    """Pose at time ``t`` between ``a`` (at ``ta``) and ``b`` (at ``tb``), clamped.

    >>> interpolate_pose(Pose2D(0, 0, 0), Pose2D(2, 0, 1), 0.0, 1.0, 0.25)
    Pose2D(x=0.5, y=0.0, theta=0.25)
    """
    if a is None or tb <= ta:
        return b
    s = min(1.0, max(0.0, (t - ta) / (tb - ta)))
    return Pose2D(a.x + s * (b.x - a.x), a.y + s * (b.y - a.y),
                  a.theta + s * wrap_angle(b.theta - a.theta))
