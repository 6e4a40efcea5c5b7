"""Odometry (seed eqs 4-9) and gyrodometry (eq 10) against hand-worked motions."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, strategies as st

from mbot.robot.firmware.odometry import Odometry, OdometryParams, odometry_step
from mbot.geometry import Pose
from mbot.robot.params import RobotParams

ROBOT = RobotParams()
TICKS_PER_M = 1.0 / ROBOT.meters_per_tick


def test_straight_drive_gives_distance_from_ticks():
    odo = Odometry(OdometryParams(gyro_threshold_rad=None))
    ticks = round(0.5 * TICKS_PER_M)
    for _ in range(100):
        odo.update(ticks // 100, ticks // 100)
    assert odo.pose.x == pytest.approx(100 * (ticks // 100) * ROBOT.meters_per_tick)
    assert odo.pose.y == pytest.approx(0.0) and odo.pose.theta == pytest.approx(0.0)


def test_spin_in_place_turns_by_arc_over_wheel_base():
    odo = Odometry(OdometryParams(gyro_threshold_rad=None))
    arc_ticks = round(math.pi / 2 * ROBOT.wheel_base_m / 2 * TICKS_PER_M / 50)
    for _ in range(50):
        odo.update(-arc_ticks, arc_ticks)
    expected = 50 * 2 * arc_ticks * ROBOT.meters_per_tick / ROBOT.wheel_base_m
    assert odo.pose.theta == pytest.approx(expected)
    assert math.hypot(odo.pose.x, odo.pose.y) < 1e-12


def test_arc_uses_midpoint_heading():
    # eqs 8-9: the chord of an arc is along theta + dtheta / 2
    pose = odometry_step(Pose(0, 0, 0), 0.09, 0.11, 0.2)
    assert pose.theta == pytest.approx(0.1)
    assert pose.x == pytest.approx(0.1 * math.cos(0.05)) and pose.y == pytest.approx(0.1 * math.sin(0.05))


def test_gyrodometry_takes_the_gyro_only_beyond_the_threshold():
    odo = Odometry(OdometryParams(gyro_threshold_rad=0.003))
    d = 10  # ticks straight ahead: the wheels say no turn
    odo.update(d, d, 0.002)  # below threshold: wheels win
    assert odo.pose.theta == 0.0 and odo.gyro_steps == 0
    odo.update(d, d, 0.004)  # beyond: gyro wins (a slipping wheel)
    assert odo.pose.theta == pytest.approx(0.004) and odo.gyro_steps == 1


def test_reset_sets_the_pose():
    odo = Odometry()
    odo.update(100, 50, 0.0)
    odo.reset(1.0, -2.0, 4.0)
    assert (odo.pose.x, odo.pose.y) == (1.0, -2.0) and odo.pose.theta == pytest.approx(4.0 - 2 * math.pi)


@given(st.lists(st.tuples(st.integers(-40, 40), st.integers(-40, 40)), min_size=1, max_size=50))
def test_forward_then_reverse_returns_home(steps):
    odo = Odometry(OdometryParams(gyro_threshold_rad=None))
    for left, right in steps:
        odo.update(left, right)
    for left, right in reversed(steps):
        odo.update(-left, -right)
    assert abs(odo.pose.x) < 1e-9 and abs(odo.pose.y) < 1e-9 and abs(odo.pose.theta) < 1e-9
