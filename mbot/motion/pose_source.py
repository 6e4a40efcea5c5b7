"""The pose the motion controller steers by: odometry, carried into the map frame by the last SLAM pose."""

from __future__ import annotations

import bisect
from collections import deque

from mbot.geometry import Pose, compose, interpolate, inverse


class MapPoseEstimate:
    """Odometry corrected to the map: each SLAM pose fixes the transform map <- odometry at its own utime
    (odometry interpolated from a short history), which then carries every newer odometry pose."""

    def __init__(self, history_s: float = 3.0) -> None:
        self.history_us = int(history_s * 1e6)
        self._odometry: deque[Pose] = deque()
        self._map_from_odom: Pose | None = None
        self.slam_updates = 0

    @property
    def has_slam(self) -> bool:
        return self._map_from_odom is not None

    def add_odometry(self, pose: Pose) -> None:
        history = self._odometry
        if history and pose.utime < history[-1].utime:
            history.clear()  # time went backwards (odometry restarted or a log looped)
        history.append(pose)
        while history[-1].utime - history[0].utime > self.history_us:
            history.popleft()

    def add_slam(self, pose: Pose) -> None:
        """A SLAM pose; ignored until odometry has been seen."""
        odom = self.odometry_at(pose.utime)
        if odom is None:
            return
        self._map_from_odom = compose(pose, inverse(odom))
        self.slam_updates += 1

    def odometry_at(self, utime: int) -> Pose | None:
        history = self._odometry
        if not history:
            return None
        times = [p.utime for p in history]
        k = bisect.bisect_left(times, utime)
        if k == 0:
            return history[0]
        if k == len(history):
            return history[-1]
        return interpolate(history[k - 1], history[k], utime)

    def current(self) -> Pose | None:
        """The newest odometry pose, in the map frame once SLAM has spoken; None before any odometry."""
        if not self._odometry:
            return None
        latest = self._odometry[-1]
        return latest if self._map_from_odom is None else compose(self._map_from_odom, latest)
