"""A lidar scan as beams in the robot frame at scan time, corrected for the robot's motion during the scan."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mbot.geometry import Pose, relative_pose
from mbot.scan import MAX_UTIME_US, LidarScan


@dataclass
class BeamCounts:
    """Beams set aside while preparing scans, by reason (running totals)."""

    not_finite: int = 0        # NaN or infinite range or angle
    negative: int = 0          # range below zero
    no_return: int = 0         # range exactly 0: the RPLidar saw nothing
    too_short: int = 0         # 0 < range <= min range: inside the robot
    beyond_max: int = 0        # range at (within the tolerance) or above the max range: free space, no hit
    used: int = 0              # beams that reached the mapper and the sensor model

    def add(self, other: BeamCounts) -> None:
        for name in self.__dataclass_fields__:
            setattr(self, name, getattr(self, name) + getattr(other, name))


@dataclass(frozen=True)
class Beams:
    """Usable beams of one scan in the frame of the robot at the scan's reference time.

    starts: (m, 2) where each beam left the robot (metres); ends: (m, 2) its end point (the return, or the
    point at max range when `hits` is False); ranges: (m,) the length used.
    """

    starts: np.ndarray
    ends: np.ndarray
    hits: np.ndarray
    ranges: np.ndarray
    counts: BeamCounts = field(default_factory=BeamCounts)

    def __len__(self) -> int:
        return int(self.ranges.shape[0])

    def transformed(self, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
        """(starts, ends) in the world frame when the robot is at `pose`."""
        rotation = np.array([[np.cos(pose.theta), -np.sin(pose.theta)],
                             [np.sin(pose.theta), np.cos(pose.theta)]])
        offset = np.array([pose.x, pose.y])
        return self.starts @ rotation.T + offset, self.ends @ rotation.T + offset


def beam_times_usable(scan: LidarScan, max_span_us: int = 1_000_000) -> bool:
    """Whether the beam times can say when the scan was taken: all positive clock readings, spanning at most
    `max_span_us` (one rotation takes a tenth of that). Drivers that leave them at zero, or stamp garbage, fail."""
    times = scan.times_us
    if times.size == 0:
        return False
    first, last = int(times.min()), int(times.max())
    return 0 < first and last < MAX_UTIME_US and last - first <= max_span_us


def reference_time_us(scan: LidarScan) -> int:
    """The time a scan's pose refers to: its newest beam's time when the beam times are usable, else `utime`.

    The newest beam may come first or last (the course simulator lists them newest first); `utime` is not
    needed when the beams carry times (the course's simulator sends 0 there, and its own SLAM never reads it).
    Whether those times are on the pose source's clock is for the caller to judge (`slam.scan_sync`).
    """
    if beam_times_usable(scan):
        return int(scan.times_us.max())
    return int(scan.utime)


def prepare_beams(scan: LidarScan, previous_pose: Pose | None, current_pose: Pose,
                  previous_time_us: int | None, min_range_m: float, max_range_m: float,
                  max_interval_us: int = 1_000_000, max_range_tolerance_m: float = 0.0) -> Beams:
    """The scan's usable beams in the robot frame at `current_pose`, with the moving-scan correction.

    The robot was at `previous_pose` at `previous_time_us` (the previous scan) and at `current_pose` at this
    scan's reference time; beam i left from the pose linearly interpolated by its time `times_us[i]`
    between the two (SPEC section 3), clamped to the interval. Without a previous pose, or after a gap
    longer than `max_interval_us`, every beam leaves from the current pose.

    A range at `max_range_m` (within `max_range_tolerance_m`) or beyond is a no-return: the lidar reports
    its maximum when nothing is in reach (the course simulator reads exactly 8.0 m), so it is no hit.
    """
    raw = np.asarray(scan.ranges_m, np.float32)  # compared as sent: float32 0.15 is "at 0.15 m"
    thetas = scan.thetas_rad.astype(np.float64)
    counts = BeamCounts()
    finite = np.isfinite(raw) & np.isfinite(thetas)
    counts.not_finite = int((~finite).sum())
    raw = np.where(finite, raw, np.float32(0))
    negative = finite & (raw < 0)
    no_return = finite & (raw == 0)
    too_short = finite & (raw > 0) & (raw <= np.float32(min_range_m))
    usable = finite & (raw > np.float32(min_range_m))
    beyond = usable & (raw >= np.float32(max_range_m - max_range_tolerance_m))
    counts.negative, counts.no_return = int(negative.sum()), int(no_return.sum())
    counts.too_short, counts.beyond_max = int(too_short.sum()), int(beyond.sum())
    counts.used = int(usable.sum())

    r = raw.astype(np.float64)
    r = np.minimum(r[usable], max_range_m)
    beam_theta = -thetas[usable]  # RPLidar angles grow clockwise
    t_ref = reference_time_us(scan)
    lag = np.zeros_like(r)  # 1 - interpolation fraction: 1 at the previous pose, 0 at the current one
    if previous_pose is not None and previous_time_us is not None and 0 < t_ref - previous_time_us <= max_interval_us:
        times = scan.times_us[usable].astype(np.float64)
        fraction = (times - previous_time_us) / float(t_ref - previous_time_us)
        lag = 1.0 - np.clip(fraction, 0.0, 1.0)
        px, py, ptheta = relative_pose(current_pose, previous_pose)
    else:
        px = py = ptheta = 0.0
    starts = np.column_stack((lag * px, lag * py))
    heading = lag * ptheta + beam_theta
    ends = starts + r[:, None] * np.column_stack((np.cos(heading), np.sin(heading)))
    return Beams(starts, ends, ~beyond[usable], r, counts)


def beams_at_rest(scan: LidarScan, min_range_m: float, max_range_m: float,
                  max_range_tolerance_m: float = 0.0) -> Beams:
    """The scan's usable beams in the robot frame, as if the robot stood still through the scan (to judge a
    scan against a map, not to map it)."""
    return prepare_beams(scan, None, Pose(0.0, 0.0, 0.0), None, min_range_m, max_range_m,
                         max_range_tolerance_m=max_range_tolerance_m)

