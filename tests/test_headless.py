"""The assembled headless robot: motion controller, firmware and physics together on the simulated bus."""

from __future__ import annotations

import math

import pytest

from lcmtypes import pose_xyt_t
from mbot import channels
from mbot.geometry import Pose
from mbot.stack.headless import HeadlessParams, HeadlessRobot
from mbot.messages import pose_to_msg
from mbot.motion.follower import MotionParams
from mbot.motion.node import MotionNodeParams
from mbot.runtime import Node, Subscription
from mbot.tools.scenario import open_hall


class FakeSlam(Node):
    """Publishes SLAM_POSE as the true pose shifted by a fixed offset (a map frame that is not odometry's),
    on every TRUE_POSE it hears, like a perfect localizer in another frame."""

    name = "fake_slam"

    def __init__(self, dx: float, dy: float) -> None:
        super().__init__()
        self.dx, self.dy = dx, dy

    def subscriptions(self):
        return (Subscription(channels.TRUE_POSE, pose_xyt_t, self.on_truth),)

    def on_truth(self, msg):
        self.publish(channels.SLAM_POSE, pose_to_msg(Pose(msg.x + self.dx, msg.y + self.dy, msg.theta), utime=msg.utime))


@pytest.mark.parametrize("mode", ["smooth", "rtr"])
def test_goal_in_the_map_frame_is_reached_with_slam_corrections(mode):
    world, start = open_hall()
    params = HeadlessParams(lidar=None, motion=MotionNodeParams(follower=MotionParams(mode=mode)))
    with HeadlessRobot(world, start, params, extra_nodes=[FakeSlam(5.0, -3.0)]) as robot:
        robot.run_for(0.5)
        robot.send_path([Pose(5.0, -3.0, 0.0), Pose(6.0, -2.5, math.pi / 2)])
        assert robot.run_until_reached(30.0)
        robot.run_for(0.5)
        true = robot.true_pose
    assert robot.motion.estimate.has_slam
    assert math.hypot(true.x + 5.0 - 6.0, true.y - 3.0 + 2.5) < 0.03  # in the map frame: at the goal
    assert abs(math.remainder(true.theta - math.pi / 2, 2 * math.pi)) < 0.05


def test_runs_without_lidar_or_motion_and_accepts_more_nodes():
    world, start = open_hall()
    with HeadlessRobot(world, start, HeadlessParams(lidar=None, motion=None)) as robot:
        truth = robot.runner.collect(channels.TRUE_POSE, pose_xyt_t)
        robot.run_for(1.0)
    assert robot.motion is None and robot.lidar is None and len(truth) == 50
