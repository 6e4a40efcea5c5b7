"""Who drives the motors: after a stop request the motion controller sends zeros for its hold, then nothing, and
every direct driver waits the one hand-over time derived from that hold."""

from __future__ import annotations

from lcmtypes import mbot_motor_command_t
from mbot import channels
from mbot.geometry import Pose
from mbot.messages import path_to_msg
from mbot.motion.handover import Handover, stop_path
from mbot.motion.node import MotionNode, MotionNodeParams
from mbot.runtime import SimRunner
from explore.localize import LocalizeDriveParams
from explore.recovery import RecoveryParams
from test_motion_node import _keep_odometry


def test_after_a_stop_the_controller_sends_zeros_for_its_hold_then_is_silent_before_the_hand_over_time():
    handover = Handover()
    with SimRunner([MotionNode()]) as sim:
        sent = []   # the time of each command

        def stamp(channel, data, now_us):
            if channel == channels.MBOT_MOTOR_COMMAND:
                sent.append(now_us)
            return data

        sim.add_filter(stamp)
        commands = sim.collect(channels.MBOT_MOTOR_COMMAND, mbot_motor_command_t)
        _keep_odometry(sim, 0.2)
        sim.publish(channels.CONTROLLER_PATH, path_to_msg([Pose(0, 0, 0), Pose(1, 0, 0)], 1))
        _keep_odometry(sim, 1.0)
        assert any(c.trans_v > 0 for c in commands)            # it was driving
        stop_us = sim.now_us()
        sim.publish(channels.CONTROLLER_PATH, path_to_msg(stop_path(Pose(0.1, 0, 0), stop_us), stop_us))
        before = len(commands)
        _keep_odometry(sim, 2.0)
    after = [(t, c) for t, c in zip(sent[before:], commands[before:])]
    assert after and all(c.trans_v == 0.0 and c.angular_v == 0.0 for _, c in after)
    last_s = (after[-1][0] - stop_us) / 1e6
    assert handover.stop_hold_s - 0.05 <= last_s <= handover.stop_hold_s    # zeros for the hold (25 Hz) ...
    assert last_s < handover.controller_silent_after_s                       # ... silent before the hand-over


def test_every_direct_driver_waits_the_one_hand_over_time():
    handover = Handover()
    assert MotionNodeParams().stop_hold_s == handover.stop_hold_s
    assert RecoveryParams().controller_quiet_s == handover.controller_silent_after_s
    assert LocalizeDriveParams().settle_s == handover.controller_silent_after_s
    assert handover.controller_silent_after_s > handover.stop_hold_s


def test_a_stop_is_the_robots_pose_alone():
    assert stop_path(Pose(1.0, 2.0, 0.5, 7), 9) == [Pose(1.0, 2.0, 0.5, 9)]
