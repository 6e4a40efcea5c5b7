"""The path follower: legs driven by carrot-following pose feedback (or rotate-translate-rotate), turns in
place at sharp corners, a stateful final heading alignment. Pure computation: pose in, (v, w) out."""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from mbot.geometry import Pose, wrap_angle
from mbot.motion.path import Leg, split_legs
from mbot.motion.smooth import FAST_GAINS, SLOW_GAINS, PoseFeedbackGains, polar_error, pose_feedback

MODES = ("smooth", "rtr")


@dataclass(frozen=True)
class MotionParams:
    """Defaults are seed Table X's low-speed column where it has a value.

    `lookahead_m` is the carrot's distance ahead along the path (Table X target-reached threshold; with
    k_rho it sets the cruise speed: 1.67 * 0.15 = 0.25 m/s). `goal_tolerance_m` is tighter than Table X's
    0.1 m final-target threshold, because the robot slows down smoothly anyway. `corner_stop_rad`: in
    smooth mode, turns sharper than this are taken by stopping and turning in place (in rtr mode every
    vertex that turns by more than `rtr_corner_stop_rad` is). `max_turn_rate_radps` caps turns in place:
    wheel slip grows with the square of the turn rate, and odometry cannot see it (1 rad/s halves the
    final error of a square against pi/2 rad/s, for a second more per corner); `max_steer_rate_radps` caps
    the turn rate while driving.
    """

    mode: str = "smooth"
    gains: PoseFeedbackGains = field(default_factory=lambda: SLOW_GAINS)
    max_speed_mps: float = 0.25
    lookahead_m: float = 0.15
    interval_m: float = 0.01
    goal_tolerance_m: float = 0.015
    corner_tolerance_m: float = 0.015
    heading_tolerance_rad: float = 0.02
    corner_stop_rad: float = 1.0
    rtr_corner_stop_rad: float = 0.05
    start_turn_rad: float = 0.5
    k_turn_per_s: float = 3.0
    k_heading_per_s: float = 3.0
    max_turn_rate_radps: float = 1.0
    max_steer_rate_radps: float = 2.0
    min_turn_rate_radps: float = 0.25
    min_speed_mps: float = 0.03
    max_accel_mps2: float = 1.0
    max_angular_accel_radps2: float = 8.0

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"unknown motion mode '{self.mode}', expected one of {', '.join(MODES)}")

    @classmethod
    def fast(cls, **overrides) -> MotionParams:
        """Table X's high-speed column: 0.8 m/s with its gains and a 0.2 m carrot."""
        return replace(cls(gains=FAST_GAINS, max_speed_mps=0.8, lookahead_m=0.2), **overrides)


class Phase(enum.Enum):
    IDLE = "idle"
    START = "start"      # a leg begins: turn first or drive, decided on the next pose
    TURN = "turn"
    DRIVE = "drive"
    REACHED = "reached"


class PathFollower:
    """Follows one path at a time. `update(pose, dt_s)` returns the (v m/s, w rad/s) command."""

    def __init__(self, params: MotionParams = MotionParams()) -> None:
        self.params = params
        self.phase = Phase.IDLE
        self.legs: list[Leg] = []
        self.leg_index = 0
        self._index = 0
        self._turn_to = 0.0
        self._turn_starts_leg = False
        self._command = (0.0, 0.0)

    def set_path(self, path: Sequence[Pose]) -> None:
        """Start following `path` (at least two finite poses) from wherever the robot is."""
        p = self.params
        corner = p.corner_stop_rad if p.mode == "smooth" else p.rtr_corner_stop_rad
        self.legs = split_legs(path, corner, p.interval_m)
        self.leg_index = 0
        self._index = 0
        self.phase = Phase.START

    def clear(self) -> None:
        """Drop the path and stand still."""
        self.legs = []
        self.phase = Phase.IDLE
        self._command = (0.0, 0.0)

    def stand_still(self) -> None:
        """The robot was stopped from outside (stale input): speed ramps restart from zero, the path stays."""
        self._command = (0.0, 0.0)

    @property
    def leg(self) -> Leg:
        return self.legs[self.leg_index]

    def remaining_m(self) -> float:
        """Path length still to drive (0 when idle or done)."""
        if self.phase is Phase.IDLE or self.phase is Phase.REACHED:
            return 0.0
        here = self.leg.length_m - float(self.leg.s_m[self._index])
        return here + sum(leg.length_m for leg in self.legs[self.leg_index + 1:])

    def update(self, pose: Pose, dt_s: float) -> tuple[float, float]:
        if self.phase is Phase.IDLE or self.phase is Phase.REACHED:
            self._command = (0.0, 0.0)
            return self._command
        if self.phase is Phase.START:
            self._begin_leg(pose)
        if self.phase is Phase.DRIVE:
            target = self._drive(pose)
            if target is None:
                self._end_leg()
                return self.update(pose, dt_s)
        else:
            target = self._turn(pose)
            if target is None:
                self._after_turn()
                return self.update(pose, dt_s)
        self._command = self._rate_limited(target, dt_s)
        return self._command

    # --- phases -----------------------------------------------------------------------------------------

    def _begin_leg(self, pose: Pose) -> None:
        """Drive the current leg, turning in place first when the robot faces too far away from it."""
        self._index = 0
        if self.leg.length_m <= 0:
            self._start_turn(self.leg.end_heading_rad, starts_leg=False)
            return
        heading = self.leg.start_heading_rad
        if abs(wrap_angle(heading - pose.theta)) > self.params.start_turn_rad:
            self._start_turn(heading, starts_leg=True)
        else:
            self.phase = Phase.DRIVE

    def _start_turn(self, heading: float, starts_leg: bool) -> None:
        self._turn_to = heading
        self._turn_starts_leg = starts_leg
        self.phase = Phase.TURN

    def _end_leg(self) -> None:
        self._index = len(self.leg.xy) - 1
        self._start_turn(self.leg.end_heading_rad, starts_leg=False)

    def _after_turn(self) -> None:
        if self._turn_starts_leg:
            self.phase = Phase.DRIVE
        elif self.leg_index + 1 < len(self.legs):
            self.leg_index += 1
            self.phase = Phase.START
        else:
            self.phase = Phase.REACHED
            self._command = (0.0, 0.0)

    def _turn(self, pose: Pose) -> tuple[float, float] | None:
        p = self.params
        error = wrap_angle(self._turn_to - pose.theta)
        if abs(error) < p.heading_tolerance_rad:
            return None
        w = _clamp(p.k_turn_per_s * error, p.max_turn_rate_radps)
        return 0.0, math.copysign(max(abs(w), p.min_turn_rate_radps), w)

    def _drive(self, pose: Pose) -> tuple[float, float] | None:
        p, leg = self.params, self.leg
        self._index = leg.closest_index(pose.x, pose.y, self._index, 2.0 * p.lookahead_m + 0.1)
        end = leg.xy[-1]
        to_end = end - np.array([pose.x, pose.y])
        d_end = float(np.hypot(*to_end))
        last_leg = self.leg_index == len(self.legs) - 1
        tolerance = p.goal_tolerance_m if last_leg else p.corner_tolerance_m
        end_direction = leg.tangent_at(len(leg.xy) - 2)
        passed = to_end @ (math.cos(end_direction), math.sin(end_direction)) < 0
        along = leg.length_m - float(leg.s_m[self._index])
        near_end = along < p.lookahead_m + tolerance  # a loop's end is also its start: progress decides
        if near_end and (d_end < tolerance or (passed and d_end < p.lookahead_m)):
            return None
        remaining = max(d_end, along)
        if p.mode == "rtr":
            error = wrap_angle(math.atan2(to_end[1], to_end[0]) - pose.theta)
            v = p.max_speed_mps * max(0.0, math.cos(error))
            w = p.k_heading_per_s * error if d_end > 2 * tolerance else 0.0
        else:
            j = leg.index_at(float(leg.s_m[self._index]) + p.lookahead_m)
            rho, alpha, beta = polar_error(pose, leg.xy[j, 0], leg.xy[j, 1], leg.tangent_at(j))
            if abs(alpha) > math.pi / 2:  # the carrot is behind: face it first
                return 0.0, _clamp(p.k_turn_per_s * alpha, p.max_turn_rate_radps)
            v, w = pose_feedback(p.gains, rho, alpha, beta)
        # slow down to stop at the leg's end, keeping the curvature w / v
        v_cap = min(p.max_speed_mps, math.sqrt(2.0 * p.max_accel_mps2 * remaining))
        if v > v_cap:
            w *= v_cap / v
            v = v_cap
        return max(v, p.min_speed_mps), _clamp(w, p.max_steer_rate_radps)

    def _rate_limited(self, target: tuple[float, float], dt_s: float) -> tuple[float, float]:
        """Speed-ups are limited to the accelerations; slowing down is not (the stopping profile already
        keeps within them, and a stop must be a stop)."""
        p = self.params
        v0, w0 = self._command
        v, w = target
        if abs(v) > abs(v0) or v * v0 < 0:
            v = v0 + _clamp(v - v0, p.max_accel_mps2 * dt_s)
        if abs(w) > abs(w0) or w * w0 < 0:
            w = w0 + _clamp(w - w0, p.max_angular_accel_radps2 * dt_s)
        return v, w


def _clamp(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))
