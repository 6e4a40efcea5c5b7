"""The pose the motion controller steers by: odometry, carried into the map frame by the last SLAM pose."""

from __future__ import annotations

from mbot.geometry import Pose, compose, inverse
from mbot.pose_track import PoseTrack, PoseTrackParams


class MapPoseEstimate:
    """Odometry corrected to the map: each SLAM pose fixes the transform map <- odometry at its own utime
    (odometry interpolated on a pose track of the last `history_s`), which then carries every newer odometry
    pose. The track is SLAM's (`mbot.pose_track`): repeated and overtaken utimes are dropped, and a clock that
    went back starts it again."""

    def __init__(self, history_s: float = 3.0) -> None:
        self._odometry = PoseTrack(PoseTrackParams(horizon_s=history_s))
        self._map_from_odom: Pose | None = None
        self.slam_updates = 0

    @property
    def has_slam(self) -> bool:
        return self._map_from_odom is not None

    def add_odometry(self, pose: Pose) -> None:
        self._odometry.add(pose)

    def add_slam(self, pose: Pose) -> None:
        """A SLAM pose; ignored until odometry has been seen. A SLAM pose newer than the newest odometry is
        taken at the newest (the robot assumed still since)."""
        odom = self._odometry.at(pose.utime, hold=True)
        if odom is None:
            return
        self._map_from_odom = compose(pose, inverse(odom))
        self.slam_updates += 1

    def current(self) -> Pose | None:
        """The newest odometry pose, in the map frame once SLAM has spoken; None before any odometry."""
        latest = self._odometry.latest
        if latest is None:
            return None
        return latest if self._map_from_odom is None else compose(self._map_from_odom, latest)
