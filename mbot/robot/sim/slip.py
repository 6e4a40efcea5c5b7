"""Wheel slip: the share of a wheel's rolled distance that does not move the robot over the floor."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SlipParams:
    """Slip grows with wheel acceleration and, quadratically, with the turn rate (casters scrub in fast turns).

    On a surface, slip = surface.slip_fraction + surface.slip_scale * (accel term + turn term), times a
    per-wheel factor drawn once per robot (tyres and load differ), clipped to [0, max_slip]
    (`_kernels.integrate_motion` applies it each substep).
    """

    accel_slip_per_mps2: float = 0.004      # slip per m/s^2 of wheel acceleration
    turn_slip_at_ref: float = 0.07          # slip at turn_ref_radps (Table VIII: odometry over-reads ~7.5%)
    turn_ref_radps: float = 3.141592653589793
    wheel_spread: float = 0.05              # relative standard deviation of the per-wheel factor
    max_slip: float = 0.6

