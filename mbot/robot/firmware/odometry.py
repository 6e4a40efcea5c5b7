"""Wheel odometry (seed eqs 4-9) with optional gyrodometry (eq 10): dead reckoning from encoder ticks."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from mbot.geometry import Pose, wrap_angle
from mbot.robot.params import RobotParams


@dataclass(frozen=True)
class OdometryParams:
    """`gyro_threshold_rad`: per-step disagreement between gyro and wheels above which the gyro's heading
    change is used (eq 10; the seed's best was 0.003 rad); None disables gyrodometry (plain odometry).
    `left_scale`, `right_scale` (each wheel's true rolling distance per nominal tick distance) and
    `wheel_base_m` (the effective wheel base; None: the robot's nominal one) come from an odometry
    calibration, when one was made."""

    robot: RobotParams = field(default_factory=RobotParams)
    gyro_threshold_rad: float | None = 0.003
    left_scale: float = 1.0
    right_scale: float = 1.0
    wheel_base_m: float | None = None

    @property
    def effective_wheel_base_m(self) -> float:
        return self.robot.wheel_base_m if self.wheel_base_m is None else self.wheel_base_m


def odometry_step(pose: Pose, left_m: float, right_m: float, wheel_base_m: float,
                  dtheta_rad: float | None = None) -> Pose:
    """The pose after the wheels roll `left_m` and `right_m` (eqs 6-9; eq 7's divisor is 2, a typo in the
    report). `dtheta_rad` overrides the wheels' heading change (gyrodometry)."""
    if dtheta_rad is None:
        dtheta_rad = (right_m - left_m) / wheel_base_m
    distance = (right_m + left_m) / 2.0
    heading = pose.theta + dtheta_rad / 2.0
    return Pose(pose.x + distance * math.cos(heading), pose.y + distance * math.sin(heading),
                wrap_angle(pose.theta + dtheta_rad), pose.utime)


class Odometry:
    """The robot's pose in the odometry frame, integrated step by step from tick and gyro-heading deltas."""

    def __init__(self, params: OdometryParams = OdometryParams()) -> None:
        self.params = params
        self.pose = Pose(0.0, 0.0, 0.0)
        self.gyro_steps = 0  # steps where the gyro overrode the wheels

    def reset(self, x_m: float = 0.0, y_m: float = 0.0, theta_rad: float = 0.0) -> None:
        self.pose = Pose(float(x_m), float(y_m), wrap_angle(float(theta_rad)))

    def update(self, left_ticks: int, right_ticks: int, dtheta_gyro_rad: float | None = None) -> Pose:
        """Advance by one step's tick deltas (eqs 4-5) and, when given, the gyro's heading change: eq 10
        takes the gyro's where it disagrees with the wheels' by at least the threshold."""
        p = self.params
        left_m = left_ticks * p.robot.meters_per_tick * p.left_scale
        right_m = right_ticks * p.robot.meters_per_tick * p.right_scale
        base = p.effective_wheel_base_m
        dtheta = None
        threshold = p.gyro_threshold_rad
        if threshold is not None and dtheta_gyro_rad is not None:
            dtheta_odom = (right_m - left_m) / base
            if abs(dtheta_gyro_rad - dtheta_odom) >= threshold:
                dtheta = dtheta_gyro_rad
                self.gyro_steps += 1
        self.pose = odometry_step(self.pose, left_m, right_m, base, dtheta)
        return self.pose
