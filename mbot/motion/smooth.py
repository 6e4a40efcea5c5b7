"""Feedback control to a pose (Siegwart et al.; seed Fig. 3, eq 15): v = k_rho*rho, w = k_alpha*alpha + k_beta*beta."""

from __future__ import annotations

import math
from dataclasses import dataclass

from mbot.errors import UserError
from mbot.geometry import Pose, wrap_angle


@dataclass(frozen=True)
class PoseFeedbackGains:
    """Seed Table X, low-speed column (k_d there is k_rho here)."""

    k_rho: float = 1.67
    k_alpha: float = 2.40
    k_beta: float = -0.60

    def stability_margin(self) -> float:
        """k_alpha + 5/3 k_beta - 2/pi k_rho, which eq 15 needs positive."""
        return self.k_alpha + 5.0 / 3.0 * self.k_beta - 2.0 / math.pi * self.k_rho

    def check(self) -> None:
        """Raise a one-line UserError unless eq 15 holds: k_rho > 0, k_beta < 0,
        k_alpha + 5/3 k_beta - 2/pi k_rho > 0."""
        if not all(math.isfinite(k) for k in (self.k_rho, self.k_alpha, self.k_beta)):
            raise UserError(f"pose-feedback gains must be finite, got {self}")
        if not self.k_rho > 0:
            raise UserError(f"unstable pose-feedback gains: k_rho = {self.k_rho} must be > 0 (eq 15)")
        if not self.k_beta < 0:
            raise UserError(f"unstable pose-feedback gains: k_beta = {self.k_beta} must be < 0 (eq 15)")
        margin = self.stability_margin()
        if not margin > 0:
            raise UserError(f"unstable pose-feedback gains: k_alpha + 5/3 k_beta - 2/pi k_rho = {margin:.3f} "
                            f"must be > 0 (eq 15; k_rho={self.k_rho}, k_alpha={self.k_alpha}, k_beta={self.k_beta})")


SLOW_GAINS = PoseFeedbackGains(1.67, 2.40, -0.60)   # Table X at 0.25 m/s
FAST_GAINS = PoseFeedbackGains(4.00, 3.00, -0.20)   # Table X at 0.8 m/s


def polar_error(pose: Pose, goal_x: float, goal_y: float, goal_theta: float) -> tuple[float, float, float]:
    """(rho, alpha, beta): distance to the goal, bearing of the goal from the robot's heading, and the goal
    heading minus the line of sight (Siegwart's beta = -theta - alpha with the goal frame's heading at 0)."""
    dx, dy = goal_x - pose.x, goal_y - pose.y
    rho = math.hypot(dx, dy)
    bearing = math.atan2(dy, dx) if rho > 0 else pose.theta
    alpha = wrap_angle(bearing - pose.theta)
    return rho, alpha, wrap_angle(goal_theta - bearing)


def pose_feedback(gains: PoseFeedbackGains, rho: float, alpha: float, beta: float) -> tuple[float, float]:
    """(v m/s, w rad/s) of the control law for a goal ahead of the robot."""
    return gains.k_rho * rho, gains.k_alpha * alpha + gains.k_beta * beta
