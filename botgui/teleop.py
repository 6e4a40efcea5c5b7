"""Keyboard teleoperation: a speed and turn rate changed in steps, held until stopped."""

from __future__ import annotations

from dataclasses import dataclass

from mbot.robot.params import RobotParams

_ROBOT = RobotParams()


@dataclass(frozen=True)
class TeleopParams:
    """Step sizes and limits of keyboard driving, and how often a held command is repeated."""

    speed_step_mps: float = 0.1
    turn_step_radps: float = 0.5
    max_speed_mps: float = _ROBOT.max_speed_mps
    max_turn_rate_radps: float = _ROBOT.max_turn_rate_radps
    repeat_period_s: float = 0.05  # 20 Hz, well inside the firmware's command watchdog


ACTIONS = ("faster", "slower", "left", "right", "stop")


class Teleop:
    """The command the keyboard holds, as whole steps so that stepping back always returns exactly to zero.

    Teleop is active while its command is not zero: only then does the viewer repeat it, so an idle viewer
    never fights the motion controller for the motors.
    """

    def __init__(self, params: TeleopParams = TeleopParams()) -> None:
        self.params = params
        self._speed_steps = 0
        self._turn_steps = 0

    def faster(self) -> None:
        self._speed_steps = self._clamped(self._speed_steps + 1, self.params.max_speed_mps, self.params.speed_step_mps)

    def slower(self) -> None:
        self._speed_steps = self._clamped(self._speed_steps - 1, self.params.max_speed_mps, self.params.speed_step_mps)

    def left(self) -> None:
        self._turn_steps = self._clamped(self._turn_steps + 1, self.params.max_turn_rate_radps,
                                         self.params.turn_step_radps)

    def right(self) -> None:
        self._turn_steps = self._clamped(self._turn_steps - 1, self.params.max_turn_rate_radps,
                                         self.params.turn_step_radps)

    def stop(self) -> None:
        self._speed_steps = self._turn_steps = 0

    def apply(self, action: str) -> None:
        """Apply one of ACTIONS by name."""
        if action not in ACTIONS:
            raise ValueError(f"unknown teleop action '{action}', expected one of {ACTIONS}")
        getattr(self, action)()

    @property
    def active(self) -> bool:
        return self._speed_steps != 0 or self._turn_steps != 0

    def command(self) -> tuple[float, float]:
        """(forward speed m/s, turn rate rad/s counter-clockwise), each within its limit."""
        p = self.params
        return (max(-p.max_speed_mps, min(p.max_speed_mps, self._speed_steps * p.speed_step_mps)),
                max(-p.max_turn_rate_radps, min(p.max_turn_rate_radps, self._turn_steps * p.turn_step_radps)))

    @staticmethod
    def _clamped(steps: int, limit: float, step: float) -> int:
        """`steps`, unless one step further than needed to reach `limit`."""
        most = int(-(-limit // step))  # the first step count at or beyond the limit
        return max(-most, min(most, steps))
