"""Simulated DC gear motors (SPEC section 4): duty = m * speed + b at steady state, a first-order lag, a dead
band below |duty| = b, saturation at |duty| = 1, and an optional sagging battery (the response itself is
integrated in `_kernels.integrate_motion`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mbot.robot.sim import _kernels


@dataclass(frozen=True)
class MotorParams:
    """The motors of one robot model; each wheel's true values are drawn around these from a seed.

    Speeds are wheel rim speeds at the nominal wheel radius (what the encoders and RobotParams report),
    so the seed report's calibration (Table II) recovers `slope` and `intercept` directly.
    """

    slope_duty_per_mps: float = 0.95        # m of duty = m * speed + b (Table II: 0.92 to 1.03)
    intercept_duty: float = 0.05            # b, also the dead band (Table II: 0.048 to 0.066)
    slope_spread: float = 0.03              # relative standard deviation of m between wheels and robots
    intercept_spread: float = 0.10          # relative standard deviation of b
    time_constant_s: float = 0.08           # first-order lag (Table IX: 0.0825 s)
    time_constant_spread: float = 0.05      # relative standard deviation of the lag
    battery_sag_per_s: float = 0.0          # fraction of speed lost per second of driving (0 = fresh battery)
    battery_load_sag: float = 0.0           # fraction of speed lost with both motors at full duty
    min_battery_gain: float = 0.6           # the battery never sags below this share of full speed


@dataclass(frozen=True)
class MotorTruth:
    """One wheel's actual motor: steady-state duty = slope * speed + intercept."""

    slope_duty_per_mps: float
    intercept_duty: float
    time_constant_s: float

    def steady_speed_mps(self, duty: float, gain: float = 1.0) -> float:
        """Steady-state rim speed for a duty cycle (clipped to [-1, 1]); zero inside the dead band."""
        return _kernels.motor_steady_speed(float(duty), self.slope_duty_per_mps, self.intercept_duty, float(gain))


def draw_motors(params: MotorParams, rng: np.random.Generator) -> tuple[MotorTruth, MotorTruth]:
    """The (left, right) motors of one robot, varied around the model's values by a few percent."""

    def one() -> MotorTruth:
        slope, intercept, tau = rng.normal(1.0, [params.slope_spread, params.intercept_spread,
                                                 params.time_constant_spread])
        return MotorTruth(params.slope_duty_per_mps * float(np.clip(slope, 0.8, 1.2)),
                          params.intercept_duty * float(np.clip(intercept, 0.5, 1.5)),
                          params.time_constant_s * float(np.clip(tau, 0.7, 1.3)))

    return one(), one()

