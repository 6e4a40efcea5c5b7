"""Motor calibration lines and their JSON file: round trip, feed-forward duty, one-line errors."""

from __future__ import annotations

import json

import pytest

from mbot.errors import UserError
from mbot.robot.firmware.calibration import MotorCalibration, OdometryCalibration, RobotCalibration, WheelCalibration


def test_duty_is_the_line_signed_and_zero_at_rest():
    wheel = WheelCalibration(0.9557, 0.0515)  # seed Table II, MBot 24 left
    assert wheel.duty_for(0.5) == pytest.approx(0.9557 * 0.5 + 0.0515)
    assert wheel.duty_for(-0.5) == pytest.approx(-(0.9557 * 0.5 + 0.0515))
    assert wheel.duty_for(0.0) == 0.0
    assert wheel.speed_for(wheel.duty_for(0.3)) == pytest.approx(0.3)
    assert wheel.speed_for(0.03) == 0.0  # inside the dead band


def test_file_round_trip_keeps_values_and_sweep(tmp_path):
    motors = MotorCalibration(WheelCalibration(0.9428, 0.0476), WheelCalibration(0.9229, 0.0556))
    path = tmp_path / "cal.json"
    for cal in (RobotCalibration(motors), RobotCalibration(motors, OdometryCalibration(0.998, 1.002, 0.1571))):
        cal.save(path, sweep={"duty": [0.1, 0.2]})
        assert RobotCalibration.load(path) == cal
    assert json.loads(path.read_text())["sweep"] == {"duty": [0.1, 0.2]}


@pytest.mark.parametrize("text, words", [
    ("not json", "is not JSON"),
    ("[1, 2]", "not a motor calibration file"),
    ('{"format": "mbot-motor-calibration", "version": 7}', "version 7"),
    ('{"format": "mbot-motor-calibration", "version": 1, "left": {}}', "left.slope_duty_per_mps is None"),
    ('{"format": "mbot-motor-calibration", "version": 1, "left": {"slope_duty_per_mps": -1, "intercept_duty": 0},'
     ' "right": {"slope_duty_per_mps": 1, "intercept_duty": 0}}', "must be positive"),
    ('{"format": "mbot-motor-calibration", "version": 1, "left": {"slope_duty_per_mps": 1, "intercept_duty": 0}}',
     'no "right" section'),
    ('{"format": "mbot-motor-calibration", "version": 1, "left": {"slope_duty_per_mps": 1, "intercept_duty": 1.5},'
     ' "right": {"slope_duty_per_mps": 1, "intercept_duty": 0}}', "intercept_duty must be in [0, 1)"),
    ('{"format": "mbot-motor-calibration", "version": 1, "left": {"slope_duty_per_mps": 1, "intercept_duty": 0},'
     ' "right": {"slope_duty_per_mps": 1, "intercept_duty": 0},'
     ' "odometry": {"left_scale": 1.5, "right_scale": 1, "wheel_base_m": 0.15}}', "odometry.left_scale = 1.5"),
])
def test_bad_file_is_one_line_error_naming_it(tmp_path, text, words):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(UserError) as err:
        RobotCalibration.load(path)
    message = str(err.value)
    assert words in message and str(path) in message and "\n" not in message


def test_missing_file_is_one_line_error(tmp_path):
    with pytest.raises(UserError, match="cannot read calibration file"):
        RobotCalibration.load(tmp_path / "absent.json")
