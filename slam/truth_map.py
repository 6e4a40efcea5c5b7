"""The map made at the true poses beside SLAM's own: what the lidar saw, whatever SLAM made of it (evaluation)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from mbot.geometry import wrap_angle
from mbot.grid import OccupancyGrid
from mbot.pose_track import PoseTrack
from mbot.scan import LidarScan
from slam.beams import beam_times_usable
from slam.slam import MAPPING_ONLY, Slam, SlamParams


@dataclass(frozen=True)
class TruthMapParams:
    """How often a scan is mapped at the true pose: each time the true pose moved or turned this much since
    the last one so mapped (every scan would add some 40 % to a mission's processor time)."""

    step_m: float = 0.2
    step_rad: float = 0.3

    def __post_init__(self) -> None:
        if not (self.step_m >= 0 and self.step_rad >= 0):
            raise ValueError("the truth map's steps must be non-negative")


class TruthMapper:
    """Mapping-only SLAM (with `slam_params`' mapping settings) fed with scans at the true pose of their time."""

    def __init__(self, params: TruthMapParams, slam_params: SlamParams) -> None:
        self.params = params
        self.slam_params = dataclasses.replace(slam_params, mode=MAPPING_ONLY)
        self.slam: Slam | None = None

    @property
    def grid(self) -> OccupancyGrid | None:
        return None if self.slam is None else self.slam.grid

    def add(self, scan: LidarScan, true_pose: PoseTrack) -> None:
        """Map `scan` (placed: stamped with its reference time) at the true pose then, its beams moved from the
        true pose at its oldest beam, when the true pose moved or turned a step since the last scan mapped."""
        true = true_pose.at(scan.utime, hold=True)
        last = self.slam.last_odometry if self.slam is not None else None
        if true is None or (last is not None and true.distance_to(last) < self.params.step_m
                            and abs(wrap_angle(true.theta - last.theta)) < self.params.step_rad):
            return
        oldest = int(scan.times_us.min()) if beam_times_usable(scan) else scan.utime
        if self.slam is None:
            self.slam = Slam(self.slam_params, start_pose=true)
        self.slam.update(scan, true, sweep_start=true_pose.at(oldest, hold=True) or true)
