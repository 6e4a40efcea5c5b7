"""Closed-loop wheel-speed PID per wheel, without feed-forward (the seed's PID-only controller)."""

from __future__ import annotations

from dataclasses import dataclass, field

from mbot.robot.firmware.controllers.base import wheel_speeds
from mbot.robot.firmware.controllers.filters import Pid, PidGains
from mbot.robot.params import RobotParams


@dataclass(frozen=True)
class WheelPidParams:
    """Gains in duty per (m/s) of wheel-speed error; the integrator carries the steady-state duty."""

    gains: PidGains = field(default_factory=lambda: PidGains(kp=1.0, ki=12.0, kd=0.0, derivative_tau_s=0.04))
    robot: RobotParams = field(default_factory=RobotParams)


class WheelPidController:
    name = "pid"

    def __init__(self, params: WheelPidParams = WheelPidParams()) -> None:
        self.params = params
        self.left = Pid(params.gains)
        self.right = Pid(params.gains)

    def update(self, v_mps: float, w_radps: float, left_mps: float, right_mps: float,
               dt_s: float) -> tuple[float, float]:
        left_sp, right_sp = wheel_speeds(v_mps, w_radps, self.params.robot.wheel_base_m)
        return self.left.update(left_sp - left_mps, dt_s), self.right.update(right_sp - right_mps, dt_s)

    def reset(self) -> None:
        self.left.reset()
        self.right.reset()
