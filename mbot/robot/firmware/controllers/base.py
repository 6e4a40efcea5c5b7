"""What every wheel controller provides, and the differential-drive conversion they share."""

from __future__ import annotations

from typing import Protocol


class WheelController(Protocol):
    """Turns a robot velocity command and measured wheel speeds into motor duty cycles, once per loop step."""

    name: str

    def update(self, v_mps: float, w_radps: float, left_mps: float, right_mps: float,
               dt_s: float) -> tuple[float, float]:
        """(left, right) duty in [-1, 1] for forward speed `v_mps` and turn rate `w_radps`, given the wheels'
        measured speeds over the last `dt_s` seconds."""

    def reset(self) -> None:
        """Forget filter and integrator state (the motors were stopped)."""


def wheel_speeds(v_mps: float, w_radps: float, wheel_base_m: float) -> tuple[float, float]:
    """(left, right) wheel speeds in m/s for a robot velocity (eqs 2-3, 14)."""
    half = w_radps * wheel_base_m / 2.0
    return v_mps - half, v_mps + half


def robot_velocity(left_mps: float, right_mps: float, wheel_base_m: float) -> tuple[float, float]:
    """(forward m/s, turn rad/s) of the robot from its wheel speeds (eqs 11-12)."""
    return (left_mps + right_mps) / 2.0, (right_mps - left_mps) / wheel_base_m


def clamp_duty(duty: float) -> float:
    return max(-1.0, min(1.0, duty))
