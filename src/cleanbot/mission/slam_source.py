"""SLAM as the pose source: the mapper fed with the lidar scans and wheel odometry.

:class:`SlamPose` owns a :class:`~cleanbot.slam.mapper.Mapper` and an
:class:`~cleanbot.robot.odometry.OdometryIntegrator`. Every observation advances the
odometry; every scan in it goes to the mapper with the odometry interpolated to the scan's
stamp. The pose returned is ``map→odom ⊕ odom→base``: the mapper's latest correction
applied to this instant's odometry, so it moves smoothly between the 5 Hz scans.

The map frame is fixed by ``initial``: the odometry starts there, so the mapper's first
node (and with it the map frame) is the pose the robot was put down at — ``Pose2D()``
for a robot that knows nothing, the world's start pose to compare with a simulator's
ground truth.
"""

from __future__ import annotations

from cleanbot.core.geometry import Pose2D
from cleanbot.mission.pose_sources import interpolate_pose

__all__ = ["SlamPose"]


class SlamPose:
    """Online SLAM as a :class:`~cleanbot.mission.pose_sources.PoseSource`.

    Parameters
    ----------
    robot : the robot model (wheel geometry for odometry, lidar pose and range).
    params : :class:`~cleanbot.slam.mapper.MapperParams`; default
        ``MapperParams.for_lidar(robot.lidar)``.
    initial : the pose in the map frame the odometry starts from.
    """

    def __init__(self, robot, *, params=None, initial: Pose2D | None = None) -> None:
        from cleanbot.robot.odometry import OdometryIntegrator
        from cleanbot.slam.mapper import Mapper, MapperParams

        self.mapper = Mapper(params or MapperParams.for_lidar(robot.lidar))
        self.initial = initial or Pose2D()
        self._odometry = OdometryIntegrator(robot, pose=self.initial)
        self._prev: tuple[float, Pose2D] | None = None
        self.result = None  # the latest MapperResult
        self.scans = 0

    @property
    def has_map(self) -> bool:
        """Whether at least one scan made it into the map."""
        return self.mapper.num_nodes > 0

    @property
    def correction(self) -> Pose2D:
        """The latest ``map → odom`` transform."""
        return self.result.correction if self.result is not None else Pose2D()

    def update(self, obs) -> Pose2D:
        odom = self._odometry.update(obs.ticks).pose
        prev_t, prev_odom = self._prev if self._prev is not None else (obs.time, odom)
        for scan in obs.scans:
            o = interpolate_pose(prev_odom, odom, prev_t, obs.time, scan.stamp)
            self.result = self.mapper.update(scan, o, scan.stamp)
            self.scans += 1
        self._prev = (obs.time, odom)
        return self.correction @ odom

    def map(self, resolution: float | None = None):
        """The current map (:meth:`Mapper.map`)."""
        return self.mapper.map(resolution)

    def hits_on(self, grid):
        """How many scans hit each cell of ``grid`` (a crop or canvas of :meth:`map`)."""
        return self.mapper.log_odds_map().hits_on(grid)

    def finish(self) -> None:
        """Optimise pending loop closures (end of a run)."""
        self.mapper.finish()
