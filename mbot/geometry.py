"""Plane geometry shared by every component: poses in metres and radians, angle wrapping."""

from __future__ import annotations

import math
from dataclasses import dataclass

# No MBot gets this far from where its frames start (float32 positions keep millimetres only to ~16 km),
# nor turns this many times (an unwrapped heading of 16000 turns): a message or file that says so is
# corrupt, and its numbers would swamp every sum they entered (and cos/sin of a huge angle disagree with
# its wrap).
MAX_POSITION_M = 1e4
MAX_ANGLE_RAD = 1e5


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
