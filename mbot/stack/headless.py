"""The whole simulated robot in one process on the simulated bus: physics, lidar, firmware loop, motion
controller (and, added by callers, anything else: SLAM, planner, exploration). Deterministic for a seed."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

from lcmtypes import controller_status_t
from mbot import channels
from mbot.robot.firmware.calibration import MotorCalibration, OdometryCalibration, RobotCalibration, WheelCalibration
from mbot.robot.firmware.controllers import DEFAULT_CONTROLLER, make_controller
from mbot.robot.firmware.node import FirmwareNode, FirmwareParams
from mbot.geometry import Pose
from mbot.messages import path_to_msg
from mbot.motion.node import MotionNode, MotionNodeParams
from mbot.runtime import Node, SimRunner
from mbot.robot.sim.board import SimBoard
from mbot.robot.sim.lidar import LidarParams
from mbot.robot.sim.nodes import SimLidarNode, SimRobotNode
from mbot.robot.sim.robot import SimRobot, SimRobotParams
from mbot.robot.sim.world import World
from mbot.stack.processes import PARTS, unmet_needs, unmet_text
from mbot.robot.timesync import TimesyncNode


# The motors' response is integrated exactly, so 5 ms physics steps give the same trajectory as the
# simulator's default 2 ms (to a micrometre on the obstacle circuit) at 2.5 times the speed.
HEADLESS_SUBSTEP_S = 0.005


@dataclass(frozen=True)
class HeadlessParams:
    """What to put together. `calibration` None means the robot's true motor lines (what `mbot calibrate`'s
    sweep finds) with the nominal odometry geometry (the seed did no odometry calibration); a
    `RobotCalibration` (e.g. loaded from `mbot calibrate`'s file) gives both. `motion` None leaves the motion
    controller out (drive with MBOT_MOTOR_COMMAND); `lidar` None leaves the lidar out."""

    seed: int = 0
    controller: str = DEFAULT_CONTROLLER
    calibration: RobotCalibration | None = None
    firmware: FirmwareParams = field(default_factory=FirmwareParams)
    motion: MotionNodeParams | None = field(default_factory=MotionNodeParams)
    lidar: LidarParams | None = field(default_factory=LidarParams)
    robot: SimRobotParams = field(default_factory=lambda: SimRobotParams(max_substep_s=HEADLESS_SUBSTEP_S))
    physics_rate_hz: float = 200.0


def true_calibration(robot: SimRobot) -> MotorCalibration:
    """The motor lines a perfect sweep of this simulated robot finds."""
    (ml, bl), (mr, br) = robot.true_calibration()
    return MotorCalibration(WheelCalibration(ml, bl), WheelCalibration(mr, br))


def true_odometry(robot: SimRobot) -> OdometryCalibration:
    """This robot's true wheel scales (normalised to mean 1, as a gyro-referenced calibration finds them)
    and effective wheel base (slip-free), for comparison with `mbot calibrate`'s estimate."""
    nominal = robot.params.robot.wheel_diameter_m
    left, right = robot.left.diameter_m / nominal, robot.right.diameter_m / nominal
    mean = (left + right) / 2
    return OdometryCalibration(left / mean, right / mean, robot.wheel_base_m / mean)


class HeadlessRobot:
    """The assembled robot. `runner` hosts every node; add more with `add(node)` (they see the same bus:
    LIDAR, ODOMETRY, TRUE_POSE, ...), or as a process of the stack with `add_process(name, node)`.
    `processes`: the nodes of each process of the stack (`mbot.stack.processes.PARTS`) it runs, by name.
    Use as a context manager so the log is closed."""

    def __init__(self, world: World, start_pose: Pose, params: HeadlessParams = HeadlessParams(),
                 record: str | Path | None = None, extra_nodes: Sequence[Node] = ()) -> None:
        self.world = world
        self.start_pose = start_pose
        self.params = params
        self.robot = SimRobot(world, params.robot, start_pose=start_pose, seed=params.seed)
        self.board = SimBoard(self.robot)
        firmware_params = params.firmware
        if params.calibration is None:
            motors = true_calibration(self.robot)
        else:
            motors = params.calibration.motors
            if params.calibration.odometry is not None:
                odometry = params.calibration.odometry.applied_to(firmware_params.odometry)
                firmware_params = replace(firmware_params, odometry=odometry)
        controller = make_controller(params.controller, motors, firmware_params.odometry.robot)
        self.robot_node = SimRobotNode(self.robot, physics_rate_hz=params.physics_rate_hz)
        self.firmware = FirmwareNode(self.board, controller, firmware_params)
        # The Pi's clock (`mbot motion` publishes it live) runs with or without the controller.
        nodes: list[Node] = [self.robot_node, self.firmware, TimesyncNode()]
        self.processes: dict[str, list[Node]] = {"sim": [self.robot_node], "firmware": [self.firmware]}
        self.lidar = None
        if params.lidar is not None:
            self.lidar = SimLidarNode(self.robot, params.lidar, seed=params.seed)
            nodes.append(self.lidar)
            self.processes["lidar"] = [self.lidar]
        self.motion = None
        if params.motion is not None:
            self.motion = MotionNode(params.motion)
            nodes.append(self.motion)
            self.processes["motion"] = [self.motion]
        self.runner = SimRunner([*nodes, *extra_nodes], record=record, seed=params.seed)

    def add(self, node: Node) -> Node:
        return self.runner.add(node)

    def add_process(self, name: str, node: Node) -> Node:
        """Host `node` as the stack's process `name`; a process restarted adds its new life (the last)."""
        if name not in PARTS:
            raise ValueError(f"'{name}' is no process of the stack ({', '.join(PARTS)})")
        self.processes.setdefault(name, []).append(node)
        return self.runner.add(node)

    def check_needs(self) -> None:
        """ValueError when a process it runs needs what none gives (the world is given)."""
        unmet = unmet_needs(self.processes, inputs=("world",))
        if unmet:
            raise ValueError(unmet_text(unmet))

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
