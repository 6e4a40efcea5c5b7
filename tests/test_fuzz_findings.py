"""One test per bug the fuzzers found (docs/RELIABILITY.md lists them), each on the smallest input that
showed it."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from lcmtypes import occupancy_grid_t, odometry_t, pose_xyt_t, robot_path_t, timestamp_t
from mbot import channels
from mbot.errors import UserError
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.maps.mapfile import read_map
from mbot.messages import (MessageError, goal_to_msg, grid_from_msg, grid_to_msg, motor_command_to_msg,
                           path_to_msg, pose_from_msg, pose_to_msg)
from mbot.runtime import Node, SimRunner
from mbot.testkit.fuzzrig import FirmwareRig, MotionRig, SlamRig, ViewerRig, room_grid
from planner.node import PlannerNode
from mbot.pose_track import PoseTrack, PoseTrackParams
from mbot.time_order import Order, TimeOrder


# ---- the firmware

def test_a_timesync_far_off_is_refused_instead_of_overflowing_the_published_utimes():
    rig = FirmwareRig()
    with rig.sim as sim:
        for utime in (2**63 - 1, 0, -5):
            msg = timestamp_t()
            msg.utime = utime
            sim.publish(channels.MBOT_TIMESYNC, msg)
            sim.run_for(0.1)  # used to raise struct.error from the loop's publish
        assert sim.dispatcher.stats[channels.MBOT_TIMESYNC].malformed == 3
        assert abs(rig.odometry[-1].utime - sim.now_us()) < 20_000


def test_an_absurd_speed_command_does_not_keep_the_robot_running_after_a_stop():
    """A well-formed command of 3.4e38 m/s wound the controller's filters up so far that the robot ran at
    full speed for over a second of stop commands; it is clamped now, and stops like a 1 m/s command."""
    def stopping_distance(v: float) -> float:
        rig = FirmwareRig()
        with rig.sim as sim:
            for speed in [0.0] * 10 + [v] * 2:
                sim.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(speed, 0.0, sim.now_us()))
                sim.run_for(0.05)
            start = rig.robot.pose
            for _ in range(20):
                sim.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(0.0, 0.0, sim.now_us()))
                sim.run_for(0.05)
            assert rig.robot.duty == (0.0, 0.0)
            return rig.robot.pose.distance_to(start), rig.node.stats.commands_clamped
    absurd, clamped = stopping_distance(3.4e38)
    fast, not_clamped = stopping_distance(1.0)
    assert (clamped, not_clamped) == (2, 0)
    assert absurd < 0.15 and absurd == pytest.approx(fast, abs=0.03)


# ---- the motion controller

def test_a_path_thousands_of_kilometres_long_is_refused_and_stops_the_robot():
    rig = MotionRig(use_slam=False)
    with rig.sim as sim:
        for _ in range(5):
            rig.feed()
        sim.publish(channels.CONTROLLER_PATH, path_to_msg([Pose(0, 0, 0), Pose(9e3, 0, 0), Pose(-9e3, 0, 0)] * 40,
                                                         sim.now_us()))
        rig.feed()  # used to raise ValueError (resampling it every centimetre)
        assert sim.dispatcher.stats[channels.CONTROLLER_PATH].malformed == 1
        assert rig.commands[-1].trans_v == 0.0 and "too long" in rig.status[-1].detail
        rig.check_healthy()


def test_a_flood_of_bad_paths_is_logged_once_every_five_seconds(caplog):
    rig = MotionRig(use_slam=False)
    with rig.sim as sim, caplog.at_level(logging.WARNING, logger="mbot.motion"):
        for k in range(100):  # 10 s: a bad path every 0.1 s
            sim.publish(channels.CONTROLLER_PATH, path_to_msg([Pose(0, 0, 0), Pose(math.nan, 0, 0)], sim.now_us()))
            rig.feed()
            rig.feed()
    stops = [r.getMessage() for r in caplog.records if r.name == "mbot.motion" and "stopped" in r.getMessage()]
    assert len(stops) == 2 and "(and 49 more since the last)" in stops[1]


# ---- the planner

def test_a_flood_of_impossible_goals_is_answered_each_time_but_logged_once_every_five_seconds(caplog):
    planner = PlannerNode()
    with SimRunner([planner]) as sim, caplog.at_level(logging.WARNING, logger="mbot.planner"):
        paths = sim.collect(channels.CONTROLLER_PATH, robot_path_t)
        sim.publish(channels.SLAM_MAP, grid_to_msg(room_grid(), sim.now_us()))
        sim.publish(channels.SLAM_POSE, pose_to_msg(Pose(0, 0, 0), utime=sim.now_us()))
        for k in range(50):
            sim.publish(channels.PLANNER_GOAL, goal_to_msg(Pose(50.0 + k, 0, 0), sim.now_us()))
            sim.run_for(0.1)
    assert len(paths) == 50 and all(p.path_length == 1 for p in paths)
    assert sum("no path" in r.getMessage() for r in caplog.records) == 1


# ---- SLAM: one garbage utime must not make every later input look out of order

def _healthy_after(inject) -> SlamRig:
    rig = SlamRig()
    with rig.sim:
        for _ in range(5):
            rig.feed()
        inject(rig)
        for _ in range(3):
            rig.feed()
        rig.check_healthy()
    return rig


@pytest.mark.parametrize("shift_s", [3600.0, 365 * 86400.0, -3600.0])
def test_a_scan_stamped_far_from_the_others_does_not_stop_slam(shift_s):
    def inject(rig):
        msg = rig.scan(rig._t() - 0.005)
        msg.utime += round(shift_s * 1e6)
        msg.times = [t + round(shift_s * 1e6) for t in msg.times]
        rig.publish(channels.LIDAR, msg)
    counts = _healthy_after(inject).node.counts()
    assert counts["scans_processed"] >= 15


@pytest.mark.parametrize("utime", [0, -1, 2**63 - 1])
@pytest.mark.parametrize("beam_times", [True, False])
def test_a_scan_with_an_impossible_utime_is_placed_by_its_beam_times_or_refused(utime, beam_times):
    """The course's simulator sends utime 0: the beam times say when the scan was taken. Without them the scan
    has no time at all, and is counted malformed."""
    def inject(rig):
        msg = rig.scan(rig._t() - 0.005)
        msg.utime = utime
        if not beam_times:
            msg.times = [0] * msg.num_ranges
        rig.publish(channels.LIDAR, msg)
    rig = _healthy_after(inject)
    counts = rig.node.counts()
    assert counts["scans_malformed"] == (0 if beam_times else 1)
    assert counts["scans_processed"] == counts["scans_received"] - (0 if beam_times else 1)


@pytest.mark.parametrize("channel", [channels.ODOMETRY, channels.TRUE_POSE])
@pytest.mark.parametrize("utime", [1, 2**63 - 1])
def test_a_pose_stamped_far_in_the_past_or_future_does_not_stop_slam(channel, utime):
    def inject(rig):
        msg = pose_to_msg(Pose(-14.9, -0.9, 2.7), odometry_t if channel == channels.ODOMETRY else pose_xyt_t, utime)
        rig.publish(channel, msg)
    _healthy_after(inject)


def test_time_order_drops_one_stray_utime_and_follows_a_clock_that_went_back():
    order = TimeOrder(restart_backstep_us=1000, restart_after=3)
    assert [order.offer(t) for t in (10_000, 11_000, 10_900)] == [Order.NEXT, Order.NEXT, Order.LATE]
    assert [order.offer(t) for t in (1, 12_000)] == [Order.HELD, Order.NEXT]          # stray far past
    assert [order.offer(t) for t in (10**12, 13_000, 14_000, 15_000)] == \
        [Order.NEXT, Order.HELD, Order.HELD, Order.RESTART]                            # stray far ahead
    assert order.take_held() == [None, None, None] and order.offer(16_000) is Order.NEXT
    assert [order.offer(t) for t in (100, 9_000, 300, 8_000, 500)] == [Order.HELD] * 5  # scattered: no restart


def test_time_order_says_when_an_item_follows_a_run_of_late_ones():
    order = TimeOrder(restart_backstep_us=1000, restart_after=3)
    order.offer(10_000)
    assert [(order.offer(t), order.stepped) for t in (9_900, 10_100)] == \
        [(Order.LATE, False), (Order.NEXT, False)]                                     # one overtaken
    assert [order.offer(t) for t in (9_500, 9_600, 9_600)] == [Order.LATE] * 3         # the clock stepped back
    assert (order.offer(10_200), order.stepped) == (Order.NEXT, True)
    assert (order.offer(10_300), order.stepped) == (Order.NEXT, False)


def test_a_pose_track_goes_on_from_before_a_garbage_utime_far_ahead():
    track = PoseTrack(PoseTrackParams(correct_jumps=True))
    t0 = 1_700_000_000_000_000
    for k in range(600):  # 12 s of odometry at 50 Hz, driving along x at 0.25 m/s
        track.add(Pose(0.005 * k, 0.0, 0.0, t0 + 20_000 * k))
    track.add(Pose(-14.9, -0.9, 2.7, 2**63 - 1))   # its trim used to drop the whole history
    for k in range(600, 610):
        track.add(Pose(0.005 * k, 0.0, 0.0, t0 + 20_000 * k))
    assert track.stats.restarts == 1
    assert track.at(t0 + 20_000 * 609).x - track.at(t0 + 20_000 * 599).x == pytest.approx(0.05, abs=0.006)


@pytest.mark.parametrize("x, theta", [(3.4e38, 0.0), (2e4, 0.0), (0.0, 3.4e38)])
def test_poses_beyond_any_robot_are_refused(x, theta):
    msg = pose_to_msg(Pose(x, 0.0, theta, 1), odometry_t)
    with pytest.raises(MessageError, match="beyond"):
        pose_from_msg(msg)
    assert pose_from_msg(pose_to_msg(Pose(9e3, -9e3, 60.0, 1))).theta == 60.0


# ---- maps with cells of no size

def test_a_map_with_cells_of_no_size_is_refused_on_the_wire_and_in_a_file(tmp_path):
    """The viewer took over a minute (then was stopped) to draw a map of 1e-45 m cells."""
    msg = grid_to_msg(OccupancyGrid(np.zeros((3, 4), np.int8), 0.0, 0.0, 0.05), 1)
    for mpc in (1e-45, 1e-4, 100.0):
        msg.meters_per_cell = mpc
        with pytest.raises(MessageError, match="cell size"):
            grid_from_msg(occupancy_grid_t.decode(msg.encode()))
        path = tmp_path / "tiny.map"
        path.write_text(f"0 0 2 1 {mpc}\n0 0\n")
        with pytest.raises(UserError, match="cell size"):
            read_map(path)
    rig = ViewerRig()
    with rig.sim:
        msg.meters_per_cell = 1e-45
        rig.publish(channels.SLAM_MAP, msg)
        rig.feed()
        assert rig.sim.dispatcher.stats[channels.SLAM_MAP].malformed == 1
        assert rig.state.grid.meters_per_cell == 0.05  # the valid map of the rig's traffic


# ---- the limiter itself

def test_warn_limited_logs_a_kind_once_every_five_seconds_of_runtime_time(caplog):
    class Noisy(Node):
        name = "noisy"

    node = Noisy()
    with SimRunner([node]) as sim, caplog.at_level(logging.WARNING, logger="mbot.noisy"):
        for _ in range(120):  # 12 s, two kinds
            node.warn_limited("a", "problem a %d", 1)
            node.warn_limited("b", "problem b")
            sim.run_for(0.1)
    lines = [r.getMessage() for r in caplog.records]
    assert lines == ["problem a 1", "problem b", "problem a 1 (and 49 more since the last)",
                     "problem b (and 49 more since the last)", "problem a 1 (and 49 more since the last)",
                     "problem b (and 49 more since the last)"]
