"""Discrete building blocks of the wheel controllers: a first-order low-pass filter and a PID."""

from __future__ import annotations

import math
from dataclasses import dataclass


class LowPass:
    """First-order low-pass filter with a cut-off in Hz, starting (and reset) at 0: the wheels are at rest."""

    def __init__(self, cutoff_hz: float) -> None:
        if not cutoff_hz > 0:
            raise ValueError(f"low-pass cut-off must be positive, got {cutoff_hz} Hz")
        self.tau_s = 1.0 / (2.0 * math.pi * cutoff_hz)
        self.value = 0.0

    def update(self, sample: float, dt_s: float) -> float:
        self.value += (sample - self.value) * dt_s / (self.tau_s + dt_s)
        return self.value

    def reset(self) -> None:
        self.value = 0.0


@dataclass(frozen=True)
class PidGains:
    """Gains of one PID: output = kp*e + ki*integral(e) + kd*de/dt, the derivative low-passed with time
    constant `derivative_tau_s` (librobotcontrol's Tf), the output clamped to +-`output_limit`."""

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    derivative_tau_s: float = 0.05
    output_limit: float = 1.0


class Pid:
    """A PID on an error signal with a filtered derivative and anti-windup (no integration into saturation)."""

    def __init__(self, gains: PidGains) -> None:
        self.gains = gains
        self.integral = 0.0
        self._derivative = 0.0
        self._last_error: float | None = None

    def update(self, error: float, dt_s: float) -> float:
        g = self.gains
        if self._last_error is not None and dt_s > 0:
            raw = (error - self._last_error) / dt_s
            self._derivative += (raw - self._derivative) * dt_s / (g.derivative_tau_s + dt_s)
        self._last_error = error
        candidate = self.integral + error * dt_s
        output = g.kp * error + g.ki * candidate + g.kd * self._derivative
        if abs(output) <= g.output_limit or (output > 0) != (error > 0):
            self.integral = candidate
        else:
            output = g.kp * error + g.ki * self.integral + g.kd * self._derivative
        return max(-g.output_limit, min(g.output_limit, output))

    def reset(self) -> None:
        self.integral = 0.0
        self._derivative = 0.0
        self._last_error = None
