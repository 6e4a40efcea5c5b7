"""When a scan was taken and on which clock (slam.scan_sync), max-range no-returns, the first scan of a robot
already turning, and staleness limits that follow the rate an input comes at."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mbot.geometry import Pose
from mbot.pose_track import PoseTrack, PoseTrackParams
from mbot.scan import LidarScan
from mbot.staleness import Staleness, StalenessParams
from slam.beams import prepare_beams, reference_time_us
from slam.mapping import Mapper, MappingParams
from slam.scan_sync import Drop, ScanSync, ScanSyncParams
from slam.slam import MAPPING_ONLY, Slam, SlamParams

PERF = 2_400_000_000      # a perf_counter clock in microseconds: 40 minutes since boot
SPIN = 0.8                # rad/s: the robot turns on the spot


def odometry(until_us: int, every_us: int = 20_000, start_us: int = PERF) -> PoseTrack:
    track = PoseTrack(PoseTrackParams(horizon_s=15.0))
    for t in range(start_us, until_us + 1, every_us):
        track.add(Pose(0.0, 0.0, math.remainder(SPIN * (t - PERF) / 1e6, 2 * math.pi), t))
    return track


def course_scan(newest_us: int, n: int = 90, utime: int = 0, ranges=None, first_rad: float = 5.0) -> LidarScan:
    """As the course simulator sends it: newest beam first, times going back 100 ms, thetas never wrapped."""
    times = newest_us - np.arange(n, dtype=np.int64) * (100_000 // n)
    thetas = first_rad + 2 * np.pi * (n - 1 - np.arange(n)) / n
    ranges = np.full(n, 2.0, np.float32) if ranges is None else np.asarray(ranges, np.float32)
    return LidarScan(utime, ranges, thetas.astype(np.float32), times, np.zeros(n, np.float32))


def test_a_scan_with_utime_0_is_timed_by_its_newest_beam_whichever_end_it_is():
    scan = course_scan(PERF + 500_000)
    assert reference_time_us(scan) == PERF + 500_000
    backwards = LidarScan(PERF, scan.ranges_m[::-1], scan.thetas_rad[::-1], scan.times_us[::-1], scan.intensities)
    assert reference_time_us(backwards) == PERF + 500_000


@pytest.mark.parametrize("late_s", [0.3, 2.3, 10.5])
@pytest.mark.parametrize("utime", ["zero", "arrival"])
def test_a_late_scan_is_placed_by_its_beam_times_never_at_its_arrival(late_s, utime):
    """utime 0 (the course simulator) or stamped on arrival with perf_counter (a student's fix)."""
    taken_us = PERF + 3_000_000
    arrival_us = taken_us + round(late_s * 1e6)
    sync = ScanSync(odometry(arrival_us), ScanSyncParams(max_lateness_s=15.0))
    scan = course_scan(taken_us, utime=0 if utime == "zero" else arrival_us)
    sync.offer(scan)
    placed = sync.next_placed()
    assert placed is not None and placed.scan.utime == taken_us
    assert placed.pose.theta == pytest.approx(math.remainder(SPIN * 3.0, 2 * math.pi))
    # the sweep starts at the oldest beam, ~100 ms before: where the moving-scan correction begins
    assert placed.sweep_start.utime == int(scan.times_us.min()) < taken_us - 90_000
    assert placed.sweep_start.theta == pytest.approx(placed.pose.theta - SPIN * (taken_us - placed.sweep_start.utime)
                                                     / 1e6)
    assert sync.stats.scans_dropped == 0 and sync.stats.scans_on_utime == 0


def test_beam_times_on_another_clock_fall_back_to_utime_and_are_moved_onto_it():
    utime = PERF + 1_000_000
    epoch_scan = course_scan(1_700_000_000_000_000, utime=utime)   # beams on the epoch, utime on the odometry's
    sync = ScanSync(odometry(utime + 50_000))
    sync.offer(epoch_scan)
    placed = sync.next_placed()
    assert placed is not None and placed.scan.utime == utime == int(placed.scan.times_us.max())
    assert int(placed.scan.times_us.min()) == utime - (int(epoch_scan.times_us.max()) - int(epoch_scan.times_us.min()))
    assert sync.stats.scans_on_utime == 1


def test_drops_are_counted_by_reason_and_the_main_one_named():
    sync = ScanSync(odometry(PERF + 30_000_000), ScanSyncParams(max_lateness_s=15.0))
    sync.source.add(Pose(0.0, 0.0, 0.0, PERF + 30_020_000))       # the history is trimmed past 15 s by now
    for taken_s in (1.0, 2.0, 3.0):                                 # older than the history kept: too late
        sync.offer(course_scan(PERF + round(taken_s * 1e6)))
    sync.offer(course_scan(PERF + 20_000_000))
    sync.offer(course_scan(PERF + 20_000_000))                      # the same time again
    sync.offer(course_scan(PERF + 19_000_000))                      # older than the one before
    sync.offer(course_scan(PERF + 50_000_000))                      # far ahead of the odometry ...
    sync.offer(course_scan(PERF + 51_000_000))                      # ... and the next came first: no pose near
    sync.offer(LidarScan(0, *(np.zeros(3, t) for t in (np.float32, np.float32, np.int64, np.float32))))
    placed = [p for p in iter(sync.next_placed, None)]
    assert [p.scan.utime for p in placed] == [PERF + 20_000_000]
    stats = sync.stats
    assert stats.dropped == {"malformed": 1, "repeated": 1, "out_of_order": 1, "older_than_history": 3,
                             "without_pose": 1}
    assert stats.scans_dropped == 7 and stats.main_drop_reason == "older_than_history"
    assert Drop.OLDER_THAN_HISTORY in sync.take_drops() and sync.take_drops() == []


def test_scans_before_the_first_pose_are_dropped_as_start_up_not_as_a_clock_problem():
    sync = ScanSync(PoseTrack())
    sync.offer(course_scan(PERF))
    assert sync.next_placed() is None           # waits: the odometry may still come
    sync.offer(course_scan(PERF + 100_000))
    assert sync.next_placed() is None and sync.stats.dropped == {"before_first_pose": 1}


def test_a_reading_at_the_max_range_is_a_no_return_that_clears_and_marks_nothing():
    ranges = np.where(np.arange(90) % 3 == 0, 8.0, 2.0)
    scan = course_scan(PERF, ranges=ranges)
    beams = prepare_beams(scan, None, Pose(0, 0, 0), None, 0.15, 8.0, max_range_tolerance_m=0.01)
    assert beams.counts.beyond_max == 30 and not beams.hits[ranges[beams.ranges > 0] == 8.0].any()
    assert prepare_beams(course_scan(PERF, ranges=[7.995] * 90), None, Pose(0, 0, 0), None, 0.15, 8.0,
                         max_range_tolerance_m=0.01).counts.beyond_max == 90
    mapper = Mapper(MappingParams(max_range_m=8.0, width_m=20.0, height_m=20.0))
    mapper.update(prepare_beams(course_scan(PERF, ranges=[8.0] * 90), None, Pose(0, 0, 0), None, 0.15, 8.0,
                                max_range_tolerance_m=0.01), Pose(0, 0, 0))
    assert (mapper.grid.cells > 0).sum() == 0 and (mapper.grid.cells < 0).sum() > 500   # free space, no phantom


def test_the_first_scan_of_a_turning_robot_is_corrected_like_the_others():
    """Mapping-only from the true pose: the first scan of a robot turning at 0.8 rad/s lays its walls where
    they are only if its beams leave from the poses of their own times."""
    side = 2.0
    taken_us = PERF + 1_000_000
    times = taken_us - np.arange(180, dtype=np.int64) * 555
    thetas = np.linspace(0.0, 2 * np.pi, 180, endpoint=False)[::-1]
    headings = SPIN * (times - PERF) / 1e6 - thetas     # the world direction of each beam when it was taken
    ranges = side / np.maximum(np.abs(np.cos(headings)), np.abs(np.sin(headings)))   # a square room 4 m wide
    scan = LidarScan(0, ranges.astype(np.float32), thetas.astype(np.float32), times, np.zeros(180, np.float32))
    sync = ScanSync(odometry(taken_us + 100_000))
    sync.offer(scan)
    placed = sync.next_placed()
    slam = Slam(SlamParams(mode=MAPPING_ONLY, mapping=MappingParams(width_m=6.0, height_m=6.0)),
                start_pose=placed.pose)
    slam.update(placed.scan, placed.pose, sweep_start=placed.sweep_start)
    grid = slam.grid
    rows, cols = np.nonzero(grid.cells > 0)
    x = grid.origin_x_m + (cols + 0.5) * grid.meters_per_cell
    y = grid.origin_y_m + (rows + 0.5) * grid.meters_per_cell
    off_wall_m = np.abs(np.maximum(np.abs(x), np.abs(y)) - side)
    assert rows.size > 100 and off_wall_m.max() <= 0.05


def test_staleness_follows_the_rate_an_input_comes_at():
    steady = Staleness(StalenessParams(floor_s=1.0))
    for k in range(50):
        steady.heard(k * 100_000)                       # 10 Hz
    assert steady.limit_s == 1.0 and steady.stale(4_900_000 + 1_100_000)
    slow = Staleness(StalenessParams(floor_s=1.0))
    for k in range(10):
        slow.heard(k * 1_000_000)                       # 1 Hz
    assert slow.limit_s == pytest.approx(4.0) and not slow.stale(9_000_000 + 2_500_000)
    outages = Staleness(StalenessParams(floor_s=1.0))
    t = 0
    for k in range(40):                                 # 10 Hz, with a 3 s outage now and then
        t += 3_000_000 if k % 15 == 14 else 100_000
        outages.heard(t)
    assert outages.limit_s == 1.0 and outages.stale(t + 1_100_000)   # the next outage is caught in time
    fixed = Staleness(StalenessParams(limit_s=0.3))
    fixed.heard(0)
    assert fixed.limit_s == 0.3 and fixed.stale(400_000) and not Staleness().stale(10**9)
