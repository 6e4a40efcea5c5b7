"""The whole simulated robot in one process on the simulated bus: physics, lidar, firmware loop, motion
controller (and, added by callers, anything else: SLAM, planner, exploration). Deterministic for a seed."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from lcmtypes import controller_status_t
from mbot import channels
from mbot.firmware.calibration import MotorCalibration, WheelCalibration
from mbot.firmware.controllers import make_controller
from mbot.firmware.node import FirmwareNode, FirmwareParams
from mbot.geometry import Pose
from mbot.messages import path_to_msg
from mbot.motion.node import MotionNode, MotionNodeParams
from mbot.runtime import Node, SimRunner
from mbot.sim.board import SimBoard
from mbot.sim.lidar import LidarParams
from mbot.sim.nodes import SimLidarNode, SimRobotNode
from mbot.sim.robot import SimRobot, SimRobotParams
from mbot.sim.world import World
from mbot.timesync import TimesyncNode


@dataclass(frozen=True)
class HeadlessParams:
    """What to put together. `calibration` None means the robot's true calibration (as if `mbot calibrate`
    had been run on it); `motion` None leaves the motion controller out (drive with MBOT_MOTOR_COMMAND);
    `lidar` None leaves the lidar out."""

    seed: int = 0
    controller: str = "ff-pid"
    calibration: MotorCalibration | None = None
    firmware: FirmwareParams = field(default_factory=FirmwareParams)
    motion: MotionNodeParams | None = field(default_factory=MotionNodeParams)
    lidar: LidarParams | None = field(default_factory=LidarParams)
    robot: SimRobotParams = field(default_factory=SimRobotParams)
    physics_rate_hz: float = 500.0


def true_calibration(robot: SimRobot) -> MotorCalibration:
    """The calibration a perfect sweep of this simulated robot finds."""
    (ml, bl), (mr, br) = robot.true_calibration()
    return MotorCalibration(WheelCalibration(ml, bl), WheelCalibration(mr, br))


class HeadlessRobot:
    """The assembled robot. `runner` hosts every node; add more with `add(node)` (they see the same bus:
    LIDAR, ODOMETRY, TRUE_POSE, ...). Use as a context manager so the log is closed."""

    def __init__(self, world: World, start_pose: Pose, params: HeadlessParams = HeadlessParams(),
                 record: str | Path | None = None, extra_nodes: Sequence[Node] = ()) -> None:
        self.world = world
        self.start_pose = start_pose
        self.params = params
        self.robot = SimRobot(world, params.robot, start_pose=start_pose, seed=params.seed)
        self.board = SimBoard(self.robot)
        calibration = params.calibration or true_calibration(self.robot)
        controller = make_controller(params.controller, calibration, params.firmware.odometry.robot)
        self.robot_node = SimRobotNode(self.robot, physics_rate_hz=params.physics_rate_hz)
        self.firmware = FirmwareNode(self.board, controller, params.firmware)
        nodes: list[Node] = [self.robot_node, self.firmware, TimesyncNode()]
        self.lidar = None
        if params.lidar is not None:
            self.lidar = SimLidarNode(self.robot, params.lidar, seed=params.seed)
            nodes.append(self.lidar)
        self.motion = None
        if params.motion is not None:
            self.motion = MotionNode(params.motion)
            nodes.append(self.motion)
        self.runner = SimRunner([*nodes, *extra_nodes], record=record, seed=params.seed)

    def add(self, node: Node) -> Node:
        return self.runner.add(node)

    @property
    def true_pose(self) -> Pose:
        return self.robot.pose

    @property
    def odometry_pose(self) -> Pose:
        return self.firmware.odometry.pose

    def send_path(self, poses: Sequence[Pose]) -> None:
        """Publish a path on CONTROLLER_PATH now, as the planner would."""
        self.runner.publish(channels.CONTROLLER_PATH, path_to_msg(poses, self.runner.now_us()))

    def run_for(self, seconds: float) -> None:
        self.runner.run_for(seconds)

    def run_until_reached(self, timeout_s: float) -> bool:
        """Run until the motion controller reports the goal reached (True) or `timeout_s` passes (False)."""
        if self.motion is None:
            raise RuntimeError("this robot has no motion controller")
        self.runner.run_for(0.0)
        motion = self.motion
        return self.runner.run_while(lambda: motion.state == controller_status_t.STATE_FOLLOWING, timeout_s,
                                     step_s=0.04)

    def close(self) -> None:
        self.runner.close()

    def __enter__(self) -> HeadlessRobot:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
