"""Shared by the odometry benchmarks: the headless robot moved by plain motor commands, like a hand on it."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from lcmtypes import mbot_encoder_t, mbot_imu_t
from mbot import channels
from mbot.robot.firmware.odometry import Odometry, OdometryParams
from mbot.geometry import Pose, wrap_angle
from mbot.stack.headless import HeadlessParams, HeadlessRobot
from mbot.messages import motor_command_to_msg
from mbot.robot.sim.world import World

STEP_S = 0.04


def robot_in(world: World, start: Pose, seed: int) -> HeadlessRobot:
    """The robot without lidar or motion controller: commands come from the benchmark."""
    return HeadlessRobot(world, start, HeadlessParams(seed=seed, lidar=None, motion=None))


def drive_until(robot: HeadlessRobot, v: float, w: float, done: Callable[[], bool], max_s: float = 30.0) -> None:
    """Command (v, w) every 40 ms until `done()`, then stop and let the robot come to rest."""
    runner = robot.runner
    for _ in range(round(max_s / STEP_S)):
        if done():
            break
        runner.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(v, w, runner.now_us()))
        runner.run_for(STEP_S)
    stand(robot, 1.0)


def drive_for(robot: HeadlessRobot, v: float, w: float, seconds: float) -> None:
    end = robot.runner.now_us() + round(seconds * 1e6)
    drive_until(robot, v, w, lambda: robot.runner.now_us() >= end, max_s=seconds + 1)


def stand(robot: HeadlessRobot, seconds: float) -> None:
    runner = robot.runner
    for _ in range(round(seconds / STEP_S)):
        runner.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(0.0, 0.0, runner.now_us()))
        runner.run_for(STEP_S)


@dataclass
class SensorTape:
    """The firmware's encoder and IMU messages, to replay through odometry with other settings."""

    encoders: list
    imu: list

    @classmethod
    def attach(cls, robot: HeadlessRobot) -> SensorTape:
        return cls(robot.runner.collect(channels.MBOT_ENCODERS, mbot_encoder_t),
                   robot.runner.collect(channels.MBOT_IMU, mbot_imu_t))

    def replay(self, gyro_threshold_rad: float | None) -> tuple[Pose, float]:
        """(final pose, unwrapped heading change) of odometry over the tape: exactly what the firmware loop
        computes with this threshold (None: plain wheel odometry), from the same deltas and IMU headings."""
        odometry = Odometry(OdometryParams(gyro_threshold_rad=gyro_threshold_rad))
        turned = 0.0
        for k in range(1, len(self.encoders)):
            e = self.encoders[k]
            dgyro = wrap_angle(self.imu[k].tb_angles[2] - self.imu[k - 1].tb_angles[2])
            before = odometry.pose.theta
            odometry.update(e.left_delta, e.right_delta, dgyro)
            turned += wrap_angle(odometry.pose.theta - before)
        return odometry.pose, turned
