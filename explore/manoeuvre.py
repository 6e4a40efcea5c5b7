"""Recovery manoeuvres driven by motor commands: backing off from an obstacle, rotating in place."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mbot.geometry import Pose
from planner.distance import DistanceGrid


@dataclass(frozen=True)
class Manoeuvre:
    """Drive at (v m/s, w rad/s) for `duration_s`."""

    name: str
    v_mps: float
    w_radps: float
    duration_s: float


def rotation(turn_rad: float, rate_radps: float) -> Manoeuvre:
    """Turn in place by `turn_rad` (sign: direction) at `rate_radps`."""
    return Manoeuvre("rotate in place", 0.0, math.copysign(rate_radps, turn_rad), abs(turn_rad) / rate_radps)


def clearance_along(pose: Pose, distance_m: float, distances: DistanceGrid, step_m: float = 0.01) -> np.ndarray:
    """Obstacle distance (m) at points every `step_m` from `pose` to `distance_m` along its heading (negative:
    backwards), the pose itself first; 0 outside the map."""
    n = max(1, math.ceil(abs(distance_m) / step_m))
    s = np.linspace(0.0, distance_m, n + 1)
    return np.array([distances.distance_at(pose.x + d * math.cos(pose.theta), pose.y + d * math.sin(pose.theta))
                     for d in s])


def back_off(pose: Pose, distances: DistanceGrid, distance_m: float, speed_mps: float) -> Manoeuvre | None:
    """Drive `distance_m` straight back, or forward when that gains more clearance, without coming nearer
    to an obstacle on the way than the robot is now; None when neither way gains clearance."""
    best = None
    for sign in (-1.0, 1.0):
        clearance = clearance_along(pose, sign * distance_m, distances)
        gain = clearance[-1] - clearance[0]
        if gain > 0 and clearance.min() >= clearance[0] and (best is None or gain > best[0]):
            best = (gain, sign)
    if best is None:
        return None
    sign = best[1]
    return Manoeuvre("back off" if sign < 0 else "pull forward", sign * speed_mps, 0.0, distance_m / speed_mps)


class ManoeuvreRun:
    """A manoeuvre under way from `start_us`: `quiet_s` without commands (the motion controller, just told to
    stop, sends its last zero commands and falls silent), then the manoeuvre, then `settle_s` of zero
    commands. `command(now)` is the (v, w) to send now, or None (quiet, or finished: see `finished`)."""

    def __init__(self, manoeuvre: Manoeuvre, start_us: int, quiet_s: float, settle_s: float) -> None:
        self.manoeuvre = manoeuvre
        self.drive_from_us = start_us + round(quiet_s * 1e6)
        self.settle_from_us = self.drive_from_us + round(manoeuvre.duration_s * 1e6)
        self.end_us = self.settle_from_us + round(settle_s * 1e6)

    def command(self, now_us: int) -> tuple[float, float] | None:
        if now_us < self.drive_from_us or now_us >= self.end_us:
            return None
        if now_us < self.settle_from_us:
            return self.manoeuvre.v_mps, self.manoeuvre.w_radps
        return 0.0, 0.0

    def finished(self, now_us: int) -> bool:
        return now_us >= self.end_us
