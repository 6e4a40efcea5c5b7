"""Nodes that host the simulated robot on a runner: its physics (publishing TRUE_POSE) and its lidar (LIDAR)."""

from __future__ import annotations

from collections.abc import Iterable

from mbot import channels
from mbot.messages import pose_to_msg, scan_to_msg
from mbot.runtime import Node, Timer
from mbot.robot.sim.lidar import LidarParams, LidarSimulator, RotationAssembler
from mbot.robot.sim.robot import SimRobot


class SimRobotNode(Node):
    """Steps the robot's physics to the runner's clock and publishes its ground-truth pose on TRUE_POSE.

    On start the robot's clock is set to the runner's (unless the robot has already been stepped), so board
    readings and lidar beam times share the runner's time base.
    """

    name = "sim_robot"

    def __init__(self, robot: SimRobot, physics_rate_hz: float = 500.0, true_pose_rate_hz: float = 50.0) -> None:
        super().__init__()
        if physics_rate_hz <= 0 or true_pose_rate_hz <= 0:
            raise ValueError("physics_rate_hz and true_pose_rate_hz must be positive")
        self.robot = robot
        self.physics_period_s = 1.0 / physics_rate_hz
        self.true_pose_period_s = 1.0 / true_pose_rate_hz
        self._collisions_said = 0

    def timers(self) -> Iterable[Timer]:
        return (Timer(self.physics_period_s, self.step_to_now), Timer(self.true_pose_period_s, self._publish_pose))

    def start(self) -> None:
        if not self.robot.stepped:
            self.robot.restart_clock(self.now_us())

    def step_to_now(self) -> None:
        """Advance the physics to the runner's current time."""
        behind_us = self.now_us() - self.robot.time_us
        if behind_us > 0:
            self.robot.step(behind_us * 1e-6)

    def _publish_pose(self) -> None:
        self.step_to_now()
        robot = self.robot
        self.publish(channels.TRUE_POSE, pose_to_msg(robot.pose, utime=robot.time_us))
        if robot.collisions > self._collisions_said:
            self._collisions_said = robot.collisions
            pose = robot.pose
            self.log.warning("the robot touched a wall at (%.2f, %.2f) (%d times so far)", pose.x, pose.y,
                             robot.collisions)


class SimLidarNode(Node):
    """Publishes one lidar_t per rotation of the simulated lidar on LIDAR, beams cast from the robot's
    true pose at each beam's time (the physics must run alongside, e.g. in a SimRobotNode)."""

    name = "sim_lidar"

    def __init__(self, robot: SimRobot, params: LidarParams = LidarParams(), seed: int = 0,
                 poll_period_s: float = 0.01) -> None:
        super().__init__()
        self.robot = robot
        self.lidar = LidarSimulator(robot.world, params, seed)
        self.poll_period_s = poll_period_s
        self._assembler = RotationAssembler()
        self.scans_published = 0

    def timers(self) -> Iterable[Timer]:
        return (Timer(self.poll_period_s, self._poll),)

    def _poll(self) -> None:
        robot, end_us = self.robot, self.lidar.rotation_end_us
        if end_us is not None and robot.time_us < end_us:
            return          # the rotation is not complete yet: cast it all at once later, from the history
        for scan in self._assembler.add(self.lidar.samples_until(robot.time_us, robot.poses_at)):
            self.publish(channels.LIDAR, scan_to_msg(scan))
            self.scans_published += 1
