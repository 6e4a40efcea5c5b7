"""Wheel slip: the share of a wheel's rolled distance that does not move the robot over the floor."""

from __future__ import annotations

from dataclasses import dataclass

from mbot.sim.world import Surface


@dataclass(frozen=True)
class SlipParams:
    """Slip grows with wheel acceleration and, quadratically, with the turn rate (casters scrub in fast turns).

    On a surface, slip = surface.slip_fraction + surface.slip_scale * (accel term + turn term), times a
    per-wheel factor drawn once per robot (tyres and load differ), clipped to [0, max_slip].
    """

    accel_slip_per_mps2: float = 0.004      # slip per m/s^2 of wheel acceleration
    turn_slip_at_ref: float = 0.07          # slip at turn_ref_radps (Table VIII: odometry over-reads ~7.5%)
    turn_ref_radps: float = 3.141592653589793
    wheel_spread: float = 0.1               # relative standard deviation of the per-wheel factor
    max_slip: float = 0.6


def slip_fraction(params: SlipParams, surface: Surface, wheel_factor: float, accel_mps2: float,
                  turn_rate_radps: float) -> float:
    """Share in [0, max_slip] of this step's rolled distance lost to slip."""
    dynamic = (params.accel_slip_per_mps2 * abs(accel_mps2)
               + params.turn_slip_at_ref * (turn_rate_radps / params.turn_ref_radps) ** 2)
    slip = wheel_factor * (surface.slip_fraction + surface.slip_scale * dynamic)
    return min(max(slip, 0.0), params.max_slip)
