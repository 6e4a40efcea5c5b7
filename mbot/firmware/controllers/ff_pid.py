"""Feed-forward plus wheel-speed PID with low-pass filters on the setpoints and the measured speeds (seed Fig. 1)."""

from __future__ import annotations

from dataclasses import dataclass, field

from mbot.firmware.calibration import MotorCalibration
from mbot.firmware.controllers.base import clamp_duty, wheel_speeds
from mbot.firmware.controllers.filters import LowPass, Pid, PidGains
from mbot.robot import RobotParams


@dataclass(frozen=True)
class FfPidParams:
    """PID gains in duty per (m/s) of wheel-speed error, on top of the calibration's feed-forward."""

    gains: PidGains = field(default_factory=lambda: PidGains(kp=0.6, ki=6.0, kd=0.0, derivative_tau_s=0.04))
    setpoint_cutoff_hz: float = 5.0
    measurement_cutoff_hz: float = 15.0
    robot: RobotParams = field(default_factory=RobotParams)


class FfPidController:
    """Fig. 1: (v, w) setpoints low-passed, split into wheel setpoints, each wheel driven by m*sp + b plus a
    PID on the setpoint minus its low-passed measured speed."""

    name = "ff-pid"

    def __init__(self, calibration: MotorCalibration, params: FfPidParams = FfPidParams()) -> None:
        self.calibration = calibration
        self.params = params
        self._v = LowPass(params.setpoint_cutoff_hz)
        self._w = LowPass(params.setpoint_cutoff_hz)
        self._left_meas = LowPass(params.measurement_cutoff_hz)
        self._right_meas = LowPass(params.measurement_cutoff_hz)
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
        left_meas = self._left_meas.update(left_mps, dt_s)
        right_meas = self._right_meas.update(right_mps, dt_s)
        left = self.calibration.left.duty_for(left_sp) + self.left.update(left_sp - left_meas, dt_s)
        right = self.calibration.right.duty_for(right_sp) + self.right.update(right_sp - right_meas, dt_s)
        return clamp_duty(left), clamp_duty(right)

    def reset(self) -> None:
        for part in (self._v, self._w, self._left_meas, self._right_meas, self.left, self.right):
            part.reset()
