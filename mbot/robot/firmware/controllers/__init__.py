"""Wheel controllers of the firmware loop, selectable by name."""

from __future__ import annotations

from mbot.robot.firmware.calibration import MotorCalibration
from mbot.robot.firmware.controllers.base import WheelController
from mbot.robot.firmware.controllers.feedforward import FeedForwardController, FeedForwardParams
from mbot.robot.firmware.controllers.ff_pid import FfPidController, FfPidParams
from mbot.robot.firmware.controllers.robot_frame import RobotFrameController, RobotFrameParams
from mbot.robot.firmware.controllers.wheel_pid import WheelPidController, WheelPidParams
from mbot.robot.params import RobotParams

CONTROLLER_NAMES = ("feedforward", "pid", "ff-pid", "robot-frame")
DEFAULT_CONTROLLER = "ff-pid"   # the seed's best: feed-forward plus PID with low-pass filters


def make_controller(name: str, calibration: MotorCalibration, robot: RobotParams = RobotParams()) -> WheelController:
    """A controller with its default gains for this robot's geometry; `name` is one of CONTROLLER_NAMES."""
    if name == "feedforward":
        return FeedForwardController(calibration, FeedForwardParams(robot=robot))
    if name == "pid":
        return WheelPidController(WheelPidParams(robot=robot))
    if name == "ff-pid":
        return FfPidController(calibration, FfPidParams(robot=robot))
    if name == "robot-frame":
        return RobotFrameController(calibration, RobotFrameParams(wheels=FfPidParams(robot=robot)))
    raise ValueError(f"unknown controller '{name}', expected one of {', '.join(CONTROLLER_NAMES)}")


__all__ = ["CONTROLLER_NAMES", "WheelController", "make_controller", "FeedForwardController", "FfPidController",
           "RobotFrameController", "WheelPidController"]
