"""Scans matched to the pose source: when each scan was taken, on which clock, and why a scan was dropped."""

from __future__ import annotations

import dataclasses
import enum
from collections import deque
from dataclasses import dataclass

import numpy as np

from mbot.geometry import Pose, compose, relative_pose
from mbot.scan import MAX_UTIME_US, LidarScan
from slam.beams import beam_times_usable, reference_time_us
from mbot.pose_track import PoseTrack
from mbot.time_order import Order, TimeOrder


class Drop(enum.Enum):
    """Why a scan was dropped; the value names its counter (`scans_<value>`)."""

    MALFORMED = "malformed"                     # arrays disagreeing, or neither utime nor beam times a clock
    REPEATED = "repeated"                       # the previous scan's time again
    OUT_OF_ORDER = "out_of_order"               # older than the previous scan
    BEFORE_FIRST_POSE = "before_first_pose"     # taken before the pose source's first pose (start-up)
    OLDER_THAN_HISTORY = "older_than_history"   # so late that the pose history kept no longer covers it
    WITHOUT_POSE = "without_pose"               # no source pose near its time: the source fell silent, or clocks differ
    CLOCK_RESTART = "clock_restart"             # waiting when the lidar's clock went back


WHY = {
    Drop.MALFORMED: "dropping malformed scans (arrays of different lengths, or no clock reading in utime or the "
                    "beam times)",
    Drop.REPEATED: "dropping scans whose time does not increase",
    Drop.OUT_OF_ORDER: "dropping scans whose time does not increase",
    Drop.BEFORE_FIRST_POSE: "dropping scans taken before the first {source} pose (none yet, or the scan is "
                            "older): SLAM starts with the first scan the {source} covers",
    Drop.OLDER_THAN_HISTORY: "dropping scans older than the {source} history kept ({horizon:g} s): they come "
                             "too late",
    Drop.WITHOUT_POSE: "no {source} near the scans' times (neither by their beam times nor by utime): the "
                       "{source} is silent, or it and the lidar stamp with different clocks; dropping scans",
    Drop.CLOCK_RESTART: "scan times went back by more than a second: starting again there",
}


@dataclass(frozen=True)
class ScanSyncParams:
    """`max_hold_s`: a source pose at most this much older than a scan may be held for it (else dropped);
    `max_lateness_s`: how late a scan may arrive and still be placed by its beam times (the pose history
    kept)."""

    max_hold_s: float = 0.2
    max_lateness_s: float = 15.0
    speed_window_s: float = 0.04    # the first scan's beams before the first source pose: carried back at the
                                    # speed of the source's first this long (odometry comes every 20 ms)

    def __post_init__(self) -> None:
        if not (self.max_hold_s >= 0 and self.max_lateness_s > 0 and self.speed_window_s > 0):
            raise ValueError("max_hold_s must be non-negative, max_lateness_s and speed_window_s positive")


@dataclass
class ScanSyncStats:
    """What became of the scans offered (running totals); `scans_<Drop value>` count the drops."""

    scans_received: int = 0
    scans_placed: int = 0
    scans_malformed: int = 0
    scans_repeated: int = 0
    scans_out_of_order: int = 0
    scans_before_first_pose: int = 0
    scans_older_than_history: int = 0
    scans_without_pose: int = 0
    scans_clock_restart: int = 0
    scan_clock_restarts: int = 0     # the lidar's clock went back (see mbot.time_order): a new start
    scans_with_held_pose: int = 0    # the source had not reached the scan's time: its latest pose was used
    scans_on_utime: int = 0          # beam times on another clock than the source's, or none: placed by utime

    @property
    def dropped(self) -> dict[str, int]:
        """Drops by reason (Drop values), the non-zero ones."""
        counts = {d.value: getattr(self, f"scans_{d.value}") for d in Drop}
        return {k: v for k, v in counts.items() if v}

    @property
    def scans_dropped(self) -> int:
        return sum(self.dropped.values())

    @property
    def main_drop_reason(self) -> str:
        """The reason most scans were dropped for ('' when none was)."""
        dropped = self.dropped
        return max(dropped, key=dropped.get) if dropped else ""


@dataclass(frozen=True)
class Placed:
    """A scan ready for SLAM: stamped with its reference time (`scan.utime`, the newest beam on the source's
    clock, beam times moved onto that clock when they were on another), the source pose then, the source pose
    at its oldest beam (`sweep_start`), and whether it follows the previous scan placed (`continuous`: False
    after the lidar's clock stepped)."""

    scan: LidarScan
    pose: Pose
    sweep_start: Pose
    continuous: bool


class ScanSync:
    """Keeps scans in time order and places each on the pose source's clock once the source covers it.

    A scan's time is its newest beam's when the beam times are usable (whatever `utime` says: the course
    simulator sends 0), else `utime`. If the source covers the beam times, they place the scan however late it
    arrives, as long as the history kept (`max_lateness_s`) reaches back to it; else `utime` does, with the
    beam times moved onto it. A scan waits until the source has a pose at or after its time; if the next scan
    arrives first, the latest source pose is held for it when at most `max_hold_s` older. Every other scan is
    dropped and counted by `Drop` reason (the node says why, once each): never placed at another time.
    """

    def __init__(self, source: PoseTrack, params: ScanSyncParams = ScanSyncParams()) -> None:
        self.source = source
        self.params = params
        self.stats = ScanSyncStats()
        self.drops: list[Drop] = []   # since the caller last took them
        self._pending: deque[LidarScan] = deque()
        self._order = TimeOrder()
        self._stepped_time: int | None = None   # the first scan accepted after a run of late ones

    def __len__(self) -> int:
        """Scans waiting to be placed."""
        return len(self._pending)

    def offer(self, scan: LidarScan | None) -> None:
        """A scan received (None: one that could not be decoded into a scan)."""
        self.stats.scans_received += 1
        t = None if scan is None else reference_time_us(scan)
        if t is None or not 0 < t < MAX_UTIME_US:
            self._drop(Drop.MALFORMED)
            return
        order = self._order.offer(t, scan)
        if order is Order.RESTART:
            # the lidar's clock went back (or the scans before were stamped far ahead): start again there
            self.stats.scan_clock_restarts += 1
            self.stats.scans_out_of_order -= self._order.restart_after - 1  # counted when held
            for _ in self._pending:
                self._drop(Drop.CLOCK_RESTART)
            self._pending.clear()
            self._pending.extend(self._order.take_held())
        elif order is Order.NEXT:
            if self._order.stepped:  # the lidar's clock stepped back a little: it does not follow the last
                self._stepped_time = t
            self._pending.append(scan)
        else:
            self._drop(Drop.REPEATED if order is Order.REPEATED else Drop.OUT_OF_ORDER)

    def next_placed(self, flush: bool = False, also_covered_by: PoseTrack | None = None) -> Placed | None:
        """The oldest waiting scan once it can be placed (dropping those that cannot), or None while it waits.

        `flush`: nothing more will come, so nothing waits. `also_covered_by`: a second track (the true pose, for
        SLAM's start) that a lone scan also waits for, if it has any poses.
        """
        hold_us = round(self.params.max_hold_s * 1e6)
        while self._pending:
            scan = self._pending[0]
            lone = len(self._pending) == 1 and not flush
            t, pose, drop = self._place(scan, hold_us)
            if pose is None and drop is None and lone:
                return None   # wait for the source to pass this scan's time
            waits_for_other = (also_covered_by is not None and len(also_covered_by) and pose is not None
                               and also_covered_by.at(t) is None)
            if (waits_for_other or self._needs_speed(scan)) and lone:
                return None
            self._pending.popleft()
            if pose is None and drop is None:   # the next scan came first: hold the latest pose, if near enough
                latest = self.source.latest
                if latest is None:
                    drop = Drop.BEFORE_FIRST_POSE
                elif t - latest.utime <= hold_us:
                    pose = self.source.at(t, hold=True)
                    self.stats.scans_with_held_pose += 1
                else:
                    drop = Drop.WITHOUT_POSE
            if drop is not None:
                self._drop(drop)
                continue
            assert pose is not None
            return self._placed(scan, t)
        return None

    def _place(self, scan: LidarScan, hold_us: int) -> tuple[int, Pose | None, Drop | None]:
        """(time, source pose then or None if not yet known, drop reason or None) of a scan."""
        source = self.source
        beam_time = reference_time_us(scan)
        times = [beam_time]
        if beam_times_usable(scan) and 0 < scan.utime < MAX_UTIME_US and scan.utime != beam_time:
            times.append(int(scan.utime))
        earliest, latest = source.earliest, source.latest
        if earliest is None or latest is None:
            return beam_time, None, None
        for t in times:   # the beam times first: covered, they are the scan's time however late it came
            if earliest.utime <= t <= latest.utime:
                return t, source.at(t), None
        ahead = [t for t in times if t > latest.utime]
        if ahead:
            near = [t for t in ahead if t - latest.utime <= hold_us]
            return (near or ahead)[0], None, None
        return beam_time, None, Drop.OLDER_THAN_HISTORY if source.trimmed else Drop.BEFORE_FIRST_POSE

    def _placed(self, scan: LidarScan, t: int) -> Placed:
        beam_time = reference_time_us(scan)
        continuous = beam_time != self._stepped_time
        if t != beam_time or not beam_times_usable(scan):
            self.stats.scans_on_utime += 1
            # the beam times are on another clock (moved onto this one) or say nothing (every beam at `t`)
            times = (scan.times_us + (t - beam_time) if beam_times_usable(scan)
                     else np.full_like(scan.times_us, t))
        else:
            times = scan.times_us
        scan = dataclasses.replace(scan, utime=t, times_us=times)
        oldest = int(times.min()) if times.size else t
        self.stats.scans_placed += 1
        return Placed(scan, self._source_at(t), self._source_at(oldest), continuous)

    def _needs_speed(self, scan: LidarScan) -> bool:
        """Whether the scan's oldest beam precedes the source's first pose, and the source's speed then (see
        `_source_at`) is not known yet."""
        earliest, latest = self.source.earliest, self.source.latest
        window_us = round(self.params.speed_window_s * 1e6)
        return (earliest is not None and latest is not None and int(scan.times_us.min(initial=earliest.utime))
                < earliest.utime and latest.utime < earliest.utime + window_us)

    def _source_at(self, utime: int) -> Pose:
        """The source pose at `utime` (held after the latest); before the source's first pose (the first scan,
        when the lidar started first), carried back from it at the speed of the source's first
        `speed_window_s`."""
        earliest = self.source.earliest
        assert earliest is not None
        if utime >= earliest.utime:
            pose = self.source.at(utime, hold=True)
            assert pose is not None
            return pose
        window_us = round(self.params.speed_window_s * 1e6)
        ahead = self.source.at(earliest.utime + window_us, hold=True)
        assert ahead is not None
        back = (earliest.utime - utime) / window_us
        dx, dy, dtheta = relative_pose(ahead, earliest)   # the first window's motion, undone
        return compose(earliest, (back * dx, back * dy, back * dtheta), utime)

    def _drop(self, reason: Drop) -> None:
        name = f"scans_{reason.value}"
        setattr(self.stats, name, getattr(self.stats, name) + 1)
        self.drops.append(reason)

    def take_drops(self) -> list[Drop]:
        drops, self.drops = self.drops, []
        return drops
