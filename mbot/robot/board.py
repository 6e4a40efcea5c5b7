"""The firmware's view of the robot's board: read encoders and IMU, set motor duty cycles."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True)
class BoardReading:
    """One sample of the board's sensors.

    Encoder ticks are cumulative since power-up (positive when that wheel drives the robot forward).
    `gyro_radps` is body rates (z = yaw, counter-clockwise positive), `accel_mps2` body accelerations,
    `mag` the magnetometer (arbitrary units), `tb_angles_rad` the IMU's integrated Tait-Bryan angles
    (index 2 = heading), `temp_c` the IMU temperature.
    """

    utime: int
    left_ticks: int
    right_ticks: int
    gyro_radps: tuple[float, float, float]
    accel_mps2: tuple[float, float, float]
    mag: tuple[float, float, float]
    tb_angles_rad: tuple[float, float, float]
    temp_c: float


class Board(Protocol):
    """What the firmware loop needs of the hardware; a simulated board and a serial link both provide it."""

    def read(self) -> BoardReading | None:
        """The latest sample, or None when the board has not answered (the loop then stops the motors)."""

    def set_duty(self, left: float, right: float) -> None:
        """Motor duty cycles in [-1, 1]; positive drives that wheel forward."""


def safe_duty(duty: float) -> float:
    """A duty clamped to [-1, 1]; NaN or infinity (a corrupted command that passed its checksum) is 0."""
    return max(-1.0, min(1.0, duty)) if math.isfinite(duty) else 0.0
