"""The motor calibration sweep (seed section II.A.1): each wheel alone, duty 0 to 1 in 0.05 steps, one second
to speed up, one second counted; a straight-line fit of duty against speed per wheel."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from mbot.robot.firmware.calibration import MotorCalibration, WheelCalibration
from mbot.robot.board import Board
from mbot.robot.params import RobotParams
from mbot.tools.procedure import BoardProcedure


@dataclass(frozen=True)
class SweepParams:
    """`min_speed_mps`: slower points are in the dead band and stay out of the fit."""

    duty_step: float = 0.05
    max_duty: float = 1.0
    settle_s: float = 1.0
    measure_s: float = 1.0
    rate_hz: float = 50.0
    min_speed_mps: float = 0.02
    robot: RobotParams = field(default_factory=RobotParams)

    def duties(self) -> np.ndarray:
        return np.round(np.arange(0.0, self.max_duty + self.duty_step / 2, self.duty_step), 6)


@dataclass
class SweepResult:
    """Measured steady wheel speeds (m/s) per duty, each wheel driven alone."""

    duty: list[float] = field(default_factory=list)
    left_mps: list[float] = field(default_factory=list)
    right_mps: list[float] = field(default_factory=list)

    def as_dict(self) -> dict:
        return {"duty": self.duty, "left_mps": self.left_mps, "right_mps": self.right_mps}


def fit_wheel(duty: Iterable[float], speed_mps: Iterable[float], min_speed_mps: float) -> WheelCalibration:
    """Least-squares line duty = slope * speed + intercept over the points that moved."""
    d, v = np.asarray(list(duty), float), np.abs(np.asarray(list(speed_mps), float))
    moving = v > min_speed_mps
    if moving.sum() < 2:
        raise ValueError(f"only {int(moving.sum())} sweep points moved faster than {min_speed_mps} m/s: "
                         f"cannot fit a line (is the wheel connected?)")
    slope, intercept = np.polyfit(v[moving], d[moving], 1)
    return WheelCalibration(float(slope), float(max(0.0, intercept)))


def fit_sweep(result: SweepResult, min_speed_mps: float) -> MotorCalibration:
    return MotorCalibration(fit_wheel(result.duty, result.left_mps, min_speed_mps),
                            fit_wheel(result.duty, result.right_mps, min_speed_mps))


class SweepNode(BoardProcedure):
    """Runs the sweep over a Board on a timer; `done` turns True (and `on_done()` is called) at the end."""

    name = "calibrate"

    def __init__(self, board: Board, params: SweepParams = SweepParams(),
                 on_done: Callable[[], None] | None = None) -> None:
        super().__init__(board, params.rate_hz, on_done)
        self.params = params
        self.result = SweepResult(duty=[float(d) for d in params.duties()])
        self._plan = [(wheel, float(d)) for wheel in (0, 1) for d in params.duties()]
        self._step = 0
        self._phase_start_us: int | None = None
        self._counted_from: tuple[int, int, int] | None = None

    def tick(self) -> None:
        now = self.now_us()
        wheel, duty = self._plan[self._step]
        self.board.set_duty(duty if wheel == 0 else 0.0, duty if wheel == 1 else 0.0)
        sample = self._ticks_and_time()  # every tick: a streaming board's line must be kept drained
        if self._phase_start_us is None:
            self._phase_start_us = now
            self._counted_from = None
        elapsed_s = (now - self._phase_start_us) / 1e6
        if self._counted_from is None:
            if elapsed_s >= self.params.settle_s:
                self._counted_from = sample
            return
        if elapsed_s < self.params.settle_s + self.params.measure_s:
            return
        start, end = self._counted_from, sample
        if start is None or end is None:
            self.log.warning("board did not answer during the duty %.2f measurement; repeating it", duty)
            self._phase_start_us = None
            return
        seconds = (end[2] - start[2]) / 1e6
        speed = (end[wheel] - start[wheel]) * self.params.robot.meters_per_tick / seconds
        (self.result.left_mps if wheel == 0 else self.result.right_mps).append(speed)
        self.log.info("%s wheel duty %.2f: %.3f m/s", "left" if wheel == 0 else "right", duty, speed)
        self._step += 1
        self._phase_start_us = None
        if self._step == len(self._plan):
            self.finish()

    def _ticks_and_time(self) -> tuple[int, int, int] | None:
        reading = self.board.read()
        return None if reading is None else (reading.left_ticks, reading.right_ticks, reading.utime)
