"""Quadrature wheel encoders: integer ticks of a wheel's rotation."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class EncoderParams:
    """The encoders' true resolution; RobotParams holds what the firmware believes (1560 nominal).

    The seed report counted about 1520 ticks per wheel turn by hand (section III.A.1): set
    `ticks_per_wheel_rev=1520` to give odometry that systematic error.
    """

    ticks_per_wheel_rev: float = 1560.0


def ticks(params: EncoderParams, wheel_angle_rad: float) -> int:
    """Cumulative ticks of a wheel turned by `wheel_angle_rad` since power-up."""
    return math.floor(wheel_angle_rad * params.ticks_per_wheel_rev / (2.0 * math.pi))
