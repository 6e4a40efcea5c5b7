"""Motor calibration: per-wheel duty = slope * speed + intercept (seed Table II), stored as a JSON file."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

from mbot.errors import UserError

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

    def to_json(self, sweep: dict | None = None) -> str:
        """The file's text; `sweep` (measured points) is stored beside the lines for plotting."""
        body = {"format": FILE_FORMAT, "version": FILE_VERSION,
                "left": asdict(self.left), "right": asdict(self.right)}
        if sweep is not None:
            body["sweep"] = sweep
        return json.dumps(body, indent=2) + "\n"

    def save(self, path: str | Path, sweep: dict | None = None) -> None:
        try:
            Path(path).write_text(self.to_json(sweep))
        except OSError as err:
            raise UserError(f"{path}: cannot write calibration file: {err.strerror or err}") from None

    @classmethod
    def load(cls, path: str | Path) -> MotorCalibration:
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
        return cls(left=_wheel(path, body, "left"), right=_wheel(path, body, "right"))


def _wheel(path: str | Path, body: dict, side: str) -> WheelCalibration:
    entry = body.get(side)
    if not isinstance(entry, dict):
        raise UserError(f"{path}: calibration file has no \"{side}\" wheel")
    values = {}
    for name in ("slope_duty_per_mps", "intercept_duty"):
        value = entry.get(name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise UserError(f"{path}: {side}.{name} is {value!r}, expected a finite number")
        values[name] = float(value)
    if values["slope_duty_per_mps"] <= 0:
        raise UserError(f"{path}: {side}.slope_duty_per_mps must be positive, got {values['slope_duty_per_mps']}")
    if not 0 <= values["intercept_duty"] < 1:
        raise UserError(f"{path}: {side}.intercept_duty must be in [0, 1), got {values['intercept_duty']}")
    return WheelCalibration(**values)
