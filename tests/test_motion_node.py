"""The motion node on the simulated bus: acknowledgements, refusals, stale input, SLAM correction."""

from __future__ import annotations

import math

import pytest

from lcmtypes import controller_status_t, mbot_motor_command_t, message_received_t, odometry_t
from mbot import channels
from mbot.geometry import Pose
from mbot.messages import path_to_msg, pose_to_msg
from mbot.motion.node import MotionNode
from mbot.motion.pose_source import MapPoseEstimate
from mbot.runtime import SimRunner
from mbot.runtime.sim import DEFAULT_START_UTIME


def _odometry(sim, pose=Pose(0, 0, 0)):
    sim.publish(channels.ODOMETRY, pose_to_msg(pose, odometry_t, sim.now_us()))


def _keep_odometry(sim, seconds, pose=Pose(0, 0, 0), creep_mps=0.005):
    """Odometry at 50 Hz, creeping forward (a robot whose wheels turn: its odometry changes every sample)."""
    for _ in range(round(seconds / 0.02)):
        creep = creep_mps * (sim.now_us() - DEFAULT_START_UTIME) / 1e6
        _odometry(sim, Pose(pose.x + creep, pose.y, pose.theta))
        sim.run_for(0.02)


@pytest.fixture
def sim():
    with SimRunner([MotionNode()]) as runner:
        runner.commands = runner.collect(channels.MBOT_MOTOR_COMMAND, mbot_motor_command_t)
        runner.acks = runner.collect(channels.MSG_CONFIRM, message_received_t)
        runner.status = runner.collect(channels.CONTROLLER_STATUS, controller_status_t)
        yield runner


def test_path_is_acknowledged_and_followed(sim):
    _keep_odometry(sim, 0.2)
    path = path_to_msg([Pose(0, 0, 0), Pose(1, 0, 0)], utime=123456)
    sim.publish(channels.CONTROLLER_PATH, path)
    _keep_odometry(sim, 1.0)
    assert [(a.creation_time, a.channel) for a in sim.acks] == [(123456, "CONTROLLER_PATH")]
    moving = [c for c in sim.commands if c.trans_v > 0]
    assert len(moving) >= 20  # 25 Hz for 1 s
    assert sim.status[-1].state == controller_status_t.STATE_FOLLOWING and sim.status[-1].path_utime == 123456


@pytest.mark.parametrize("poses, detail", [([], "empty path"), ([Pose(0, 0, 0)], "path has one pose")])
def test_empty_or_single_pose_path_stops_the_robot(sim, poses, detail):
    _keep_odometry(sim, 0.2)
    sim.publish(channels.CONTROLLER_PATH, path_to_msg([Pose(0, 0, 0), Pose(1, 0, 0)], 1))
    _keep_odometry(sim, 0.5)
    sim.publish(channels.CONTROLLER_PATH, path_to_msg(poses, 2))
    _keep_odometry(sim, 1.0)
    assert len(sim.acks) == 2
    assert sim.commands[-1].trans_v == 0.0 and sim.commands[-1].angular_v == 0.0
    assert sim.status[-1].state == controller_status_t.STATE_IDLE and detail in sim.status[-1].detail


def test_nan_path_stops_the_robot_and_counts_as_malformed(sim):
    _keep_odometry(sim, 0.2)
    sim.publish(channels.CONTROLLER_PATH, path_to_msg([Pose(0, 0, 0), Pose(1, 0, 0)], 1))
    _keep_odometry(sim, 0.5)
    assert sim.commands[-1].trans_v > 0
    sim.publish(channels.CONTROLLER_PATH, path_to_msg([Pose(0, 0, 0), Pose(math.nan, 0, 0)], 2))
    _keep_odometry(sim, 0.5)
    assert sim.commands[-1].trans_v == 0.0
    assert sim.dispatcher.stats[channels.CONTROLLER_PATH].malformed == 1
    assert sim.status[-1].state == controller_status_t.STATE_STOPPED


def test_stale_odometry_stops_then_resumes(sim):
    _keep_odometry(sim, 0.2)
    sim.publish(channels.CONTROLLER_PATH, path_to_msg([Pose(0, 0, 0), Pose(2, 0, 0)], 1))
    _keep_odometry(sim, 0.5)
    assert sim.commands[-1].trans_v > 0
    sim.run_for(1.0)  # odometry falls silent
    assert sim.commands[-1].trans_v == 0.0 and sim.status[-1].detail == "pose input stale"
    _keep_odometry(sim, 0.5)
    assert sim.commands[-1].trans_v > 0 and sim.status[-1].state == controller_status_t.STATE_FOLLOWING


def test_frozen_odometry_while_driving_stops_the_robot_until_it_changes(sim):
    _keep_odometry(sim, 0.2)
    sim.publish(channels.CONTROLLER_PATH, path_to_msg([Pose(0, 0, 0), Pose(2, 0, 0)], 1))
    _keep_odometry(sim, 0.5)
    assert sim.commands[-1].trans_v > 0
    frozen = Pose(0.0035, 0, 0)
    _keep_odometry(sim, 0.28, frozen, creep_mps=0.0)     # not yet: a robot just starting takes a while
    assert sim.commands[-1].trans_v > 0
    _keep_odometry(sim, 1.0, frozen, creep_mps=0.0)      # fresh utimes, the same pose: stuck
    assert sim.commands[-1].trans_v == 0.0
    assert sim.status[-1].state == controller_status_t.STATE_STOPPED
    assert sim.status[-1].detail == "odometry not changing while driving"
    stopped = len(sim.commands)
    _keep_odometry(sim, 1.0, frozen, creep_mps=0.0)      # stays stopped: no blind start
    assert all(c.trans_v == 0.0 for c in sim.commands[stopped:])
    _keep_odometry(sim, 0.5)                              # the odometry moves again: the path goes on
    assert sim.commands[-1].trans_v > 0 and sim.status[-1].state == controller_status_t.STATE_FOLLOWING


def test_a_robot_standing_still_is_not_stuck(sim):
    _keep_odometry(sim, 3.0, creep_mps=0.0)  # no path: nothing is commanded, so unchanged odometry is right
    assert sim.status[-1].state == controller_status_t.STATE_IDLE


def test_goes_quiet_after_stopping_so_teleop_can_drive(sim):
    _keep_odometry(sim, 2.0)
    count = len(sim.commands)
    _keep_odometry(sim, 2.0)
    assert len(sim.commands) == count


def test_slam_pose_carries_odometry_into_the_map_frame():
    est = MapPoseEstimate()
    for k in range(11):
        est.add_odometry(Pose(0.1 * k, 0.0, 0.0, utime=k * 100_000))
    # SLAM says: at t = 0.5 s the robot was at (2, 3) facing +y (odometry had it at (0.5, 0, 0))
    est.add_slam(Pose(2.0, 3.0, math.pi / 2, utime=500_000))
    now = est.current()
    assert (now.x, now.y, now.theta) == pytest.approx((2.0, 3.5, math.pi / 2))
    est.add_slam(Pose(2.0, 3.0, math.pi / 2, utime=550_000))   # between two odometry samples: interpolated
    assert (est.current().x, est.current().y) == pytest.approx((2.0, 3.45))


def test_a_stray_odometry_utime_does_not_wipe_the_history():
    est = MapPoseEstimate()
    for k in range(11):
        est.add_odometry(Pose(0.1 * k, 0.0, 0.0, utime=10_000_000 + k * 100_000))
    est.add_odometry(Pose(9.0, 9.0, 0.0, utime=1_000))      # one utime far in the past: dropped
    est.add_slam(Pose(2.0, 3.0, 0.0, utime=10_500_000))
    assert (est.current().x, est.current().y) == pytest.approx((2.5, 3.0))
