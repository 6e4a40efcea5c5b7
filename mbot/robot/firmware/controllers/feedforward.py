"""Open-loop feed-forward wheel control from the motor calibration (seed eqs 2-3)."""

from __future__ import annotations

from dataclasses import dataclass, field

from mbot.robot.firmware.calibration import MotorCalibration
from mbot.robot.firmware.controllers.base import clamp_duty, wheel_speeds
from mbot.robot.params import RobotParams


@dataclass(frozen=True)
class FeedForwardParams:
    robot: RobotParams = field(default_factory=RobotParams)


class FeedForwardController:
    """duty = m * wheel speed + b per wheel; ignores the measured speeds."""

    name = "feedforward"

    def __init__(self, calibration: MotorCalibration, params: FeedForwardParams = FeedForwardParams()) -> None:
        self.calibration = calibration
        self.params = params

    def update(self, v_mps: float, w_radps: float, left_mps: float, right_mps: float,
               dt_s: float) -> tuple[float, float]:
        left_sp, right_sp = wheel_speeds(v_mps, w_radps, self.params.robot.wheel_base_m)
        return (clamp_duty(self.calibration.left.duty_for(left_sp)),
                clamp_duty(self.calibration.right.duty_for(right_sp)))

    def reset(self) -> None:
        pass
