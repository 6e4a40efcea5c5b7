"""What the viewer shows, as plain data: latest map, pose trails, scan, particles, path, status, channel rates."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from explore.frontiers import frontier_points
from mbot import channels
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.scan import LidarScan
from mbot.slam_status import SlamStatus


@dataclass(frozen=True)
class ViewerParams:
    """How much history the viewer keeps and when a channel counts as stale."""

    trail_max_points: int = 5000        # per pose source; the oldest points go first
    trail_min_step_m: float = 0.01      # a pose closer than this to the trail's last point is not added
    rate_window_s: float = 2.0          # message rates are counted over this window
    stale_after_s: float = 3.0          # a streaming channel silent this long is stale
    # Pose sources, best first, for the pose the lidar rays are drawn from.
    ray_pose_channels: tuple[str, ...] = (channels.SLAM_POSE, channels.TRUE_POSE, channels.ODOMETRY)
    # Channels published on demand only: never called stale.
    on_demand_channels: tuple[str, ...] = (channels.CONTROLLER_PATH,)


class ChannelActivity:
    """Receive times per channel: message rate over a sliding window and time since the last message."""

    def __init__(self, window_s: float) -> None:
        self.window_us = round(window_s * 1e6)
        self._recent: dict[str, deque[int]] = {}
        self._last_us: dict[str, int] = {}
        self.counts: dict[str, int] = {}

    def record(self, channel: str, now_us: int) -> None:
        recent = self._recent.setdefault(channel, deque())
        recent.append(now_us)
        self._last_us[channel] = now_us
        self.counts[channel] = self.counts.get(channel, 0) + 1
        self._forget(recent, now_us)

    def rate_hz(self, channel: str, now_us: int) -> float:
        """Messages per second over the last window (0 for a channel never heard or silent that long)."""
        recent = self._recent.get(channel)
        if not recent:
            return 0.0
        self._forget(recent, now_us)
        return len(recent) / (self.window_us / 1e6)

    def age_s(self, channel: str, now_us: int) -> float | None:
        """Seconds since the last message on `channel`, None if none ever came."""
        last = self._last_us.get(channel)
        return None if last is None else max(0.0, (now_us - last) / 1e6)

    def _forget(self, recent: deque[int], now_us: int) -> None:
        while recent and recent[0] <= now_us - self.window_us:
            recent.popleft()


class Trail:
    """The recent positions of one pose source, thinned to `min_step_m` apart."""

    def __init__(self, max_points: int, min_step_m: float) -> None:
        self._points: deque[tuple[float, float]] = deque(maxlen=max_points)
        self.min_step_m = min_step_m
        self.version = 0

    def add(self, pose: Pose) -> None:
        if self._points:
            last_x, last_y = self._points[-1]
            if (pose.x - last_x) ** 2 + (pose.y - last_y) ** 2 < self.min_step_m ** 2:
                return
        self._points.append((pose.x, pose.y))
        self.version += 1

    def xy(self) -> np.ndarray:
        """(n, 2) positions in metres, oldest first."""
        return np.array(self._points, np.float64).reshape(-1, 2)

    def __len__(self) -> int:
        return len(self._points)


class ViewerState:
    """The latest of everything the viewer draws; `map_version` and each trail's `version` tell the renderer
    when the costly layers changed.

    Fed by the viewer node with plain types (no LCM here); times are the runner's microseconds.
    """

    def __init__(self, params: ViewerParams = ViewerParams()) -> None:
        self.params = params
        self.grid: OccupancyGrid | None = None
        self.map_version = 0
        self._frontiers: np.ndarray | None = None
        self.poses: dict[str, Pose] = {}
        self.trails: dict[str, Trail] = {}
        self.scan: LidarScan | None = None
        self.scan_pose: Pose | None = None
        self.particles = np.zeros((0, 3))
        self.path: list[Pose] = []
        self.exploration: tuple[str, str] | None = None
        self.slam_status: SlamStatus | None = None
        self.goal: Pose | None = None
        self.activity = ChannelActivity(params.rate_window_s)

    def heard(self, channel: str, now_us: int) -> None:
        """Count a message on `channel` for its rate and staleness."""
        self.activity.record(channel, now_us)

    def set_map(self, grid: OccupancyGrid) -> None:
        self.grid = grid
        self._frontiers = None
        self.map_version += 1

    def frontiers(self) -> np.ndarray:
        """(n, 2) frontier cell centres of the current map in metres, computed once per map."""
        if self._frontiers is None:
            self._frontiers = np.zeros((0, 2)) if self.grid is None else frontier_points(self.grid)
        return self._frontiers

    def set_pose(self, channel: str, pose: Pose) -> None:
        self.poses[channel] = pose
        trail = self.trails.get(channel)
        if trail is None:
            trail = self.trails[channel] = Trail(self.params.trail_max_points, self.params.trail_min_step_m)
        trail.add(pose)

    def set_scan(self, scan: LidarScan) -> None:
        """Keep the scan with the best pose known when it arrived, the pose its rays are drawn from."""
        self.scan = scan
        self.scan_pose = self.ray_pose()

    def ray_pose(self) -> Pose | None:
        """The best pose known now for drawing the lidar from (SLAM, else true, else odometry)."""
        for channel in self.params.ray_pose_channels:
            if channel in self.poses:
                return self.poses[channel]
        return None

    def set_particles(self, poses: np.ndarray) -> None:
        self.particles = poses

    def set_path(self, path: list[Pose]) -> None:
        self.path = path

    def set_slam_status(self, status: SlamStatus) -> None:
        self.slam_status = status

    def set_exploration(self, state: str, status: str) -> None:
        self.exploration = (state, status)

    def set_goal(self, goal: Pose) -> None:
        self.goal = goal

    def is_stale(self, channel: str, now_us: int) -> bool:
        """Whether a streaming channel that was heard has gone silent for longer than `stale_after_s`."""
        if channel in self.params.on_demand_channels:
            return False
        age = self.activity.age_s(channel, now_us)
        return age is not None and age > self.params.stale_after_s
