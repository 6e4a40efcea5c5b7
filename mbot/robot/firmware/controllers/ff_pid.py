"""Feed-forward plus wheel-speed PID with low-pass filters on the setpoints and the measured speeds (seed Fig. 1)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from mbot.robot.firmware.calibration import MotorCalibration
from mbot.robot.firmware.controllers.base import clamp_duty, wheel_speeds
from mbot.robot.firmware.controllers.filters import LowPass, Pid, PidGains
from mbot.robot.params import RobotParams


@dataclass(frozen=True)
class FfPidParams:
    """PID gains in duty per (m/s) of wheel-speed error, on top of the calibration's feed-forward.

    `motor_time_constant_s` (seed Table III's time constants): the PID compares the measured speed with the
    setpoint passed through this first-order lag, the response the feed-forward alone would give, so it
    corrects only what the feed-forward gets wrong and does not wind up while the wheel spins up.
    """

    gains: PidGains = field(default_factory=lambda: PidGains(kp=0.5, ki=5.0, kd=0.0, derivative_tau_s=0.04))
    setpoint_cutoff_hz: float = 10.0
    measurement_cutoff_hz: float = 25.0
    motor_time_constant_s: float = 0.08
    robot: RobotParams = field(default_factory=RobotParams)


class FfPidController:
    """Fig. 1: (v, w) setpoints low-passed, split into wheel setpoints, each wheel driven by m*sp + b plus a
    PID on the expected response (the setpoint through the motor's lag) minus the low-passed measured speed."""

    name = "ff-pid"

    def __init__(self, calibration: MotorCalibration, params: FfPidParams = FfPidParams()) -> None:
        self.calibration = calibration
        self.params = params
        self._v = LowPass(params.setpoint_cutoff_hz)
        self._w = LowPass(params.setpoint_cutoff_hz)
        self._left_meas = LowPass(params.measurement_cutoff_hz)
        self._right_meas = LowPass(params.measurement_cutoff_hz)
        motor_cutoff_hz = 1.0 / (2.0 * math.pi * params.motor_time_constant_s)
        self._left_ref = LowPass(motor_cutoff_hz)
        self._right_ref = LowPass(motor_cutoff_hz)
        self.left = Pid(params.gains)
        self.right = Pid(params.gains)

    def update(self, v_mps: float, w_radps: float, left_mps: float, right_mps: float,
               dt_s: float) -> tuple[float, float]:
        v = self._v.update(v_mps, dt_s)
        w = self._w.update(w_radps, dt_s)
        return self.wheel_duties(*wheel_speeds(v, w, self.params.robot.wheel_base_m), left_mps, right_mps, dt_s)

    def wheel_duties(self, left_sp: float, right_sp: float, left_mps: float, right_mps: float,
                     dt_s: float) -> tuple[float, float]:
        """The inner loop alone: duties that drive each wheel to its setpoint speed."""
        left_error = self._left_ref.update(left_sp, dt_s) - self._left_meas.update(left_mps, dt_s)
        right_error = self._right_ref.update(right_sp, dt_s) - self._right_meas.update(right_mps, dt_s)
        left = self.calibration.left.duty_for(left_sp) + self.left.update(left_error, dt_s)
        right = self.calibration.right.duty_for(right_sp) + self.right.update(right_error, dt_s)
        return clamp_duty(left), clamp_duty(right)

    def reset(self) -> None:
        for part in (self._v, self._w, self._left_meas, self._right_meas, self._left_ref, self._right_ref,
                     self.left, self.right):
            part.reset()
