"""Plane geometry shared by every component: poses in metres and radians, angle wrapping."""

from __future__ import annotations

import math
from dataclasses import dataclass


def wrap_angle(theta_rad: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    wrapped = math.remainder(theta_rad, 2 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


@dataclass(frozen=True)
class Pose:
    """A robot pose: position in metres, heading in radians counter-clockwise from +x, time in microseconds."""

    x: float
    y: float
    theta: float
    utime: int = 0

    def distance_to(self, other: Pose) -> float:
        """Euclidean distance in metres between the two positions."""
        return math.hypot(other.x - self.x, other.y - self.y)

    def is_finite(self) -> bool:
        return math.isfinite(self.x) and math.isfinite(self.y) and math.isfinite(self.theta)
