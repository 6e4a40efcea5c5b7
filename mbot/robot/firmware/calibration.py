"""The robot's calibration file: per-wheel motor lines duty = slope * speed + intercept (seed Table II) and,
optionally, the odometry's wheel scales and effective wheel base (a gyro-referenced UMBmark) and the board's
wiring (which channel each wheel's motor and encoder is on, and their polarities), as JSON."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from mbot.errors import UserError
from mbot.robot.firmware.odometry import OdometryParams

FILE_FORMAT = "mbot-motor-calibration"
FILE_VERSION = 1


@dataclass(frozen=True)
class WheelCalibration:
    """Steady-state duty cycle needed for a wheel speed: duty = slope * |speed| + intercept, signed."""

    slope_duty_per_mps: float = 0.95
    intercept_duty: float = 0.05

    def duty_for(self, speed_mps: float) -> float:
        """Feed-forward duty for a signed wheel speed in m/s (0 for a stopped wheel), eqs 2-3."""
        if speed_mps == 0.0:
            return 0.0
        return math.copysign(self.slope_duty_per_mps * abs(speed_mps) + self.intercept_duty, speed_mps)

    def speed_for(self, duty: float) -> float:
        """Steady-state wheel speed in m/s a duty gives according to this line (0 inside the dead band)."""
        magnitude = (abs(duty) - self.intercept_duty) / self.slope_duty_per_mps
        return math.copysign(max(0.0, magnitude), duty)


@dataclass(frozen=True)
class MotorCalibration:
    """Both wheels' lines; defaults are SPEC section 4's nominal values (m = 0.95, b = 0.05)."""

    left: WheelCalibration = field(default_factory=WheelCalibration)
    right: WheelCalibration = field(default_factory=WheelCalibration)


@dataclass(frozen=True)
class OdometryCalibration:
    """Each wheel's rolling distance per nominal tick distance (their mean is 1: a gyro cannot see scale)
    and the effective wheel base, which absorbs the slip of turns in place at the rate it was measured."""

    left_scale: float = 1.0
    right_scale: float = 1.0
    wheel_base_m: float = 0.156

    def applied_to(self, params: OdometryParams) -> OdometryParams:
        return replace(params, left_scale=self.left_scale, right_scale=self.right_scale,
                       wheel_base_m=self.wheel_base_m)


@dataclass(frozen=True)
class BoardWiring:
    """Where each wheel is wired on a real board: motor and encoder channels (numbered as the board numbers
    them: 1..4 on a BeagleBone Blue, slots 0..2 on the MBot control board) and polarities (+1 or -1: the
    sign that makes a positive duty, or a rising count, mean that wheel driving the robot forward).
    `imu_yaw_polarity` does the same for the IMU's z gyro and heading (counter-clockwise positive).
    Defaults: the BeagleBone MBot's (motors and encoders 1 left and 2 right, the right side mirrored)."""

    left_motor_channel: int = 1
    right_motor_channel: int = 2
    left_encoder_channel: int = 1
    right_encoder_channel: int = 2
    left_motor_polarity: int = 1
    right_motor_polarity: int = -1
    left_encoder_polarity: int = 1
    right_encoder_polarity: int = -1
    imu_yaw_polarity: int = 1


PICO_WIRING = BoardWiring(left_motor_channel=0, right_motor_channel=1, left_encoder_channel=0,
                          right_encoder_channel=1)   # the MBot control board's classic slots: M0 left, M1 right


@dataclass(frozen=True)
class RobotCalibration:
    """What `mbot calibrate` writes and `mbot firmware --calibration` loads."""

    motors: MotorCalibration = field(default_factory=MotorCalibration)
    odometry: OdometryCalibration | None = None
    wiring: BoardWiring | None = None

    def to_json(self, sweep: dict | None = None) -> str:
        """The file's text; `sweep` (measured points) is stored beside the lines for plotting."""
        body: dict = {"format": FILE_FORMAT, "version": FILE_VERSION,
                      "left": asdict(self.motors.left), "right": asdict(self.motors.right)}
        if self.odometry is not None:
            body["odometry"] = asdict(self.odometry)
        if self.wiring is not None:
            body["wiring"] = asdict(self.wiring)
        if sweep is not None:
            body["sweep"] = sweep
        return json.dumps(body, indent=2) + "\n"

    def save(self, path: str | Path, sweep: dict | None = None) -> None:
        try:
            Path(path).write_text(self.to_json(sweep))
        except OSError as err:
            raise UserError(f"{path}: cannot write calibration file: {err.strerror or err}") from None

    @classmethod
    def load(cls, path: str | Path) -> RobotCalibration:
        """Read a calibration file; anything wrong with it is a one-line `UserError` naming the file."""
        try:
            body = json.loads(Path(path).read_text())
        except OSError as err:
            raise UserError(f"{path}: cannot read calibration file: {err.strerror or err}") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise UserError(f"{path}: calibration file is not JSON: {err}") from None
        if not isinstance(body, dict) or body.get("format") != FILE_FORMAT:
            raise UserError(f"{path}: not a motor calibration file (expected \"format\": \"{FILE_FORMAT}\")")
        if body.get("version") != FILE_VERSION:
            raise UserError(f"{path}: calibration file version {body.get('version')!r}, expected {FILE_VERSION}")
        motors = MotorCalibration(
            left=WheelCalibration(**_numbers(path, body, "left", ("slope_duty_per_mps", "intercept_duty"))),
            right=WheelCalibration(**_numbers(path, body, "right", ("slope_duty_per_mps", "intercept_duty"))))
        for side in ("left", "right"):
            wheel = getattr(motors, side)
            if wheel.slope_duty_per_mps <= 0:
                raise UserError(f"{path}: {side}.slope_duty_per_mps must be positive, got {wheel.slope_duty_per_mps}")
            if not 0 <= wheel.intercept_duty < 1:
                raise UserError(f"{path}: {side}.intercept_duty must be in [0, 1), got {wheel.intercept_duty}")
        odometry = None
        if "odometry" in body:
            odometry = OdometryCalibration(**_numbers(path, body, "odometry",
                                                      ("left_scale", "right_scale", "wheel_base_m")))
            for name, value in asdict(odometry).items():
                low, high = (0.05, 0.5) if name == "wheel_base_m" else (0.8, 1.2)
                if not low <= value <= high:
                    raise UserError(f"{path}: odometry.{name} = {value} is outside {low}..{high}")
        wiring = None
        if "wiring" in body:
            wiring = BoardWiring(**_integers(path, body, "wiring", tuple(BoardWiring.__dataclass_fields__)))
            for name, value in asdict(wiring).items():
                allowed = (-1, 1) if name.endswith("polarity") else range(0, 5)
                if value not in allowed:
                    raise UserError(f"{path}: wiring.{name} = {value} is none of {list(allowed)}")
        return cls(motors, odometry, wiring)


def _numbers(path: str | Path, body: dict, section: str, names: tuple[str, ...]) -> dict[str, float]:
    entry = body.get(section)
    if not isinstance(entry, dict):
        raise UserError(f"{path}: calibration file has no \"{section}\" section")
    values = {}
    for name in names:
        value = entry.get(name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise UserError(f"{path}: {section}.{name} is {value!r}, expected a finite number")
        values[name] = float(value)
    return values


def _integers(path: str | Path, body: dict, section: str, names: tuple[str, ...]) -> dict[str, int]:
    entry = body.get(section)
    if not isinstance(entry, dict):
        raise UserError(f"{path}: calibration file's \"{section}\" is not a section")
    unknown = sorted(set(entry) - set(names))
    if unknown:
        raise UserError(f"{path}: {section} has unknown entries {unknown} (known: {', '.join(names)})")
    values = {}
    for name in names:
        if name not in entry:
            continue    # the dataclass default
        value = entry[name]
        if isinstance(value, bool) or not isinstance(value, int):
            raise UserError(f"{path}: {section}.{name} is {value!r}, expected an integer")
        values[name] = value
    return values
