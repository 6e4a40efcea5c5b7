"""The MBot's physical description (SPEC section 4), shared by the simulator, firmware, controllers and planner."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class RobotParams:
    """Geometry and limits of a two-wheel differential-drive MBot."""

    wheel_diameter_m: float = 0.084
    wheel_base_m: float = 0.156
    gear_ratio: float = 78.0
    encoder_counts_per_motor_rev: int = 20
    robot_radius_m: float = 0.1
    max_speed_mps: float = 0.8
    max_turn_rate_radps: float = math.pi

    @property
    def ticks_per_wheel_rev(self) -> float:
        return self.gear_ratio * self.encoder_counts_per_motor_rev

    @property
    def meters_per_tick(self) -> float:
        return math.pi * self.wheel_diameter_m / self.ticks_per_wheel_rev
