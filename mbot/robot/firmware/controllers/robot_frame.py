"""Robot-frame velocity controller (seed eqs 11-14, Fig. 2): PIDs on forward and turn velocity errors
feeding wheel setpoints to the feed-forward plus PID wheel loop."""

from __future__ import annotations

from dataclasses import dataclass, field

from mbot.robot.firmware.calibration import MotorCalibration
from mbot.robot.firmware.controllers.base import robot_velocity, wheel_speeds
from mbot.robot.firmware.controllers.ff_pid import FfPidController, FfPidParams
from mbot.robot.firmware.controllers.filters import Pid, PidGains


def _table_ix(limit: float) -> PidGains:
    # Table IX: P 0.75, I 25, D 0.0056, time constant 0.0825 s (the derivative filter's Tf)
    return PidGains(kp=0.75, ki=25.0, kd=0.0056, derivative_tau_s=0.0825, output_limit=limit)


@dataclass(frozen=True)
class RobotFrameParams:
    """Forward gains act on m/s errors and output m/s; turn gains act on rad/s and output rad/s."""

    forward: PidGains = field(default_factory=lambda: _table_ix(1.5))
    turn: PidGains = field(default_factory=lambda: _table_ix(8.0))
    wheels: FfPidParams = field(default_factory=FfPidParams)


class RobotFrameController:
    """v_pid = PID(v_in - v_actual), w_pid = PID(w_in - w_actual) (eqs 11-13); wheel setpoints
    v_pid -+ w_pid * b / 2 (eq 14) go to the Fig. 1 wheel loop."""

    name = "robot-frame"

    def __init__(self, calibration: MotorCalibration, params: RobotFrameParams = RobotFrameParams()) -> None:
        self.params = params
        self.forward = Pid(params.forward)
        self.turn = Pid(params.turn)
        self.wheels = FfPidController(calibration, params.wheels)

    def update(self, v_mps: float, w_radps: float, left_mps: float, right_mps: float,
               dt_s: float) -> tuple[float, float]:
        base = self.params.wheels.robot.wheel_base_m
        v_actual, w_actual = robot_velocity(left_mps, right_mps, base)
        v_pid = self.forward.update(v_mps - v_actual, dt_s)
        w_pid = self.turn.update(w_radps - w_actual, dt_s)
        left_sp, right_sp = wheel_speeds(v_pid, w_pid, base)
        return self.wheels.wheel_duties(left_sp, right_sp, left_mps, right_mps, dt_s)

    def reset(self) -> None:
        self.forward.reset()
        self.turn.reset()
        self.wheels.reset()
