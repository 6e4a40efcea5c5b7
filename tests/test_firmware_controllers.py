"""Wheel controllers: filters, PID, and each controller driving a first-order motor to its setpoint."""

from __future__ import annotations

import math

import pytest

from mbot.robot.firmware.calibration import MotorCalibration, WheelCalibration
from mbot.robot.firmware.controllers import CONTROLLER_NAMES, make_controller
from mbot.robot.firmware.controllers.base import robot_velocity, wheel_speeds
from mbot.robot.firmware.controllers.filters import LowPass, Pid, PidGains
from mbot.robot.params import RobotParams

BASE = RobotParams().wheel_base_m


def test_lowpass_reaches_63_percent_after_one_time_constant():
    lp = LowPass(cutoff_hz=1.0)
    dt = 1e-4
    steps = round(lp.tau_s / dt)
    for _ in range(steps):
        value = lp.update(1.0, dt)
    assert value == pytest.approx(1 - math.exp(-1), abs=0.01)


def test_pid_integrates_and_does_not_wind_up_in_saturation():
    pid = Pid(PidGains(kp=0.0, ki=1.0, output_limit=1.0))
    assert pid.update(1.0, 0.5) == pytest.approx(0.5)
    for _ in range(100):
        assert pid.update(1.0, 0.5) <= 1.0
    assert pid.integral == pytest.approx(1.0)  # stopped integrating at the limit
    assert pid.update(-1.0, 0.5) == pytest.approx(0.5)  # unwinds at once


def test_wheel_speed_conversions_are_inverse():
    left, right = wheel_speeds(0.3, 1.2, BASE)
    assert right - left == pytest.approx(1.2 * BASE)
    assert robot_velocity(left, right, BASE) == pytest.approx((0.3, 1.2))


def test_feedforward_is_the_calibration_line():
    cal = MotorCalibration(WheelCalibration(0.9, 0.05), WheelCalibration(1.0, 0.06))
    ff = make_controller("feedforward", cal)
    left, right = ff.update(0.4, 0.0, 0.0, 0.0, 0.02)
    assert (left, right) == pytest.approx((0.9 * 0.4 + 0.05, 1.0 * 0.4 + 0.06))
    assert ff.update(0.0, 0.0, 0.3, 0.3, 0.02) == (0.0, 0.0)


class _Motor:
    """A first-order wheel: steady speed (duty - b) / m beyond the dead band, time constant tau."""

    def __init__(self, slope, intercept, tau_s=0.08):
        self.slope, self.intercept, self.tau_s, self.speed = slope, intercept, tau_s, 0.0

    def step(self, duty, dt_s):
        target = math.copysign(max(0.0, abs(duty) - self.intercept) / self.slope, duty)
        self.speed += (target - self.speed) * (1 - math.exp(-dt_s / self.tau_s))
        return self.speed


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_closed_loops_reach_the_setpoint_despite_a_wrong_calibration(name):
    believed = MotorCalibration()  # nominal 0.95 / 0.05
    left_motor, right_motor = _Motor(1.03, 0.066), _Motor(0.92, 0.055)  # seed Table II extremes
    controller = make_controller(name, believed)
    dt = 0.02
    for _ in range(150):  # 3 s
        duties = controller.update(0.5, 0.8, left_motor.speed, right_motor.speed, dt)
        left_motor.step(duties[0], dt)
        right_motor.step(duties[1], dt)
    v, w = robot_velocity(left_motor.speed, right_motor.speed, BASE)
    if name == "feedforward":  # open loop: off by the calibration error, but in the right direction
        assert 0.4 < v < 0.6 and w > 0
    else:
        assert v == pytest.approx(0.5, abs=0.01) and w == pytest.approx(0.8, abs=0.05)


def test_unknown_controller_name_is_rejected():
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("bang-bang", MotorCalibration())
