"""Odometry calibration against the gyro (a UMBmark that needs no tape measure): stand still to learn the
gyro's bias, drive straight, spin both ways; each motion's gyro heading change against its wheel distances
gives the two wheels' relative scale and the effective wheel base."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mbot.robot.firmware.calibration import MotorCalibration, OdometryCalibration
from mbot.robot.firmware.controllers.feedforward import FeedForwardController
from mbot.geometry import wrap_angle
from mbot.robot.board import Board, BoardReading
from mbot.robot.params import RobotParams
from mbot.tools.procedure import BoardProcedure


@dataclass(frozen=True)
class OdometryCalibrationParams:
    """`spin_rate_radps` should be the rate the motion controller turns in place at: the effective wheel base
    then also absorbs the slip of such turns."""

    stand_s: float = 2.0
    straight_speed_mps: float = 0.2
    straight_distance_m: float = 1.0
    spin_rate_radps: float = 1.0
    spin_turns: float = 2.0
    rate_hz: float = 50.0
    robot: RobotParams = field(default_factory=RobotParams)

    def plan(self) -> list[tuple[str, float, float, float]]:
        """(kind, seconds, v, w) segments: stands between every motion."""
        straight_s = self.straight_distance_m / self.straight_speed_mps
        spin_s = 2 * math.pi * self.spin_turns / self.spin_rate_radps
        stand = ("stand", self.stand_s, 0.0, 0.0)
        return [stand, ("move", straight_s, self.straight_speed_mps, 0.0), stand,
                ("move", spin_s, 0.0, self.spin_rate_radps), stand,
                ("move", spin_s, 0.0, -self.spin_rate_radps), stand]


@dataclass
class Mark:
    """The robot's state at a segment boundary: board time (us), cumulative ticks, unwrapped IMU heading."""

    utime: int
    left_ticks: int
    right_ticks: int
    heading_rad: float


class ImplausibleCalibration(ValueError):
    """The motions do not fit a sound robot: it did not move freely (a wall, a stuck wheel)."""


def solve(motions: list[tuple[float, float, float]], nominal_base_m: float) -> OdometryCalibration:
    """Least squares for heading = a * right_m - b * left_m over the motions (left_m, right_m, gyro heading),
    with a = k_r / base and b = k_l / base, scaled so that the wheel scales average 1. Wheels more than 3 %
    apart, or a base 20 % off the nominal one, are refused."""
    rows = np.array([[right, -left] for left, right, _ in motions])
    turns = np.array([h for _, _, h in motions])
    (a, b), *_ = np.linalg.lstsq(rows, turns, rcond=None)
    if not (a > 0 and b > 0):
        raise ImplausibleCalibration(f"odometry calibration failed: wheel factors {a:.4f}, {b:.4f}")
    found = OdometryCalibration(left_scale=float(2 * b / (a + b)), right_scale=float(2 * a / (a + b)),
                                wheel_base_m=float(2 / (a + b)))
    if abs(found.right_scale - found.left_scale) > 0.03 or not 0.8 < found.wheel_base_m / nominal_base_m < 1.2:
        raise ImplausibleCalibration(f"implausible odometry calibration {found}")
    return found


class OdometryCalibrationNode(BoardProcedure):
    """Runs the procedure over a Board on a timer (open-loop feed-forward duties); when `done` (and
    `on_done()` has been called), `result` holds the calibration, or `error` says why there is none."""

    name = "calibrate_odometry"

    def __init__(self, board: Board, motors: MotorCalibration,
                 params: OdometryCalibrationParams = OdometryCalibrationParams(),
                 on_done: Callable[[], None] | None = None) -> None:
        super().__init__(board, params.rate_hz, on_done)
        self.params = params
        self.feedforward = FeedForwardController(motors)
        self.result: OdometryCalibration | None = None
        self.gyro_bias_radps: float | None = None
        self.error: str | None = None
        self._plan = params.plan()
        self._segment = 0
        self._segment_start_us: int | None = None
        self._marks: list[Mark] = []        # at the start of each segment, then one at the end
        self._bias_windows: list[tuple[Mark, Mark]] = []   # second halves of the stands
        self._half_mark: Mark | None = None
        self._heading = 0.0
        self._last: BoardReading | None = None

    def tick(self) -> None:
        reading = self.board.read()
        if reading is None:
            self.board.set_duty(0.0, 0.0)
            return
        if self._last is not None:
            self._heading += wrap_angle(reading.tb_angles_rad[2] - self._last.tb_angles_rad[2])
        self._last = reading
        mark = Mark(reading.utime, reading.left_ticks, reading.right_ticks, self._heading)
        kind, seconds, v, w = self._plan[self._segment]
        if self._segment_start_us is None:
            self._segment_start_us = reading.utime
            self._marks.append(mark)
            self._half_mark = None
        elapsed = (reading.utime - self._segment_start_us) / 1e6
        if kind == "stand" and self._half_mark is None and elapsed >= seconds / 2:
            self._half_mark = mark  # the robot has come to rest: the second half measures the gyro's bias
        if elapsed < seconds:
            self.board.set_duty(*self.feedforward.update(v, w, 0.0, 0.0, 1.0 / self.params.rate_hz))
            return
        if kind == "stand":
            self._bias_windows.append((self._half_mark, mark))
        self._segment += 1
        self._segment_start_us = None
        if self._segment == len(self._plan):
            self._marks.append(mark)
            self._solve()

    def _solve(self) -> None:
        seconds = sum((b.utime - a.utime) / 1e6 for a, b in self._bias_windows)
        drift = sum(b.heading_rad - a.heading_rad for a, b in self._bias_windows)
        self.gyro_bias_radps = drift / seconds
        meters = self.params.robot.meters_per_tick
        motions = []
        # a motion runs from its segment's start to the middle of the stand after it (the robot at rest)
        for k, (kind, *_rest) in enumerate(self._plan):
            if kind != "move":
                continue
            start = self._marks[k]
            end = next(a for a, _ in self._bias_windows if a.utime > start.utime)
            turned = end.heading_rad - start.heading_rad - self.gyro_bias_radps * (end.utime - start.utime) / 1e6
            motions.append(((end.left_ticks - start.left_ticks) * meters,
                            (end.right_ticks - start.right_ticks) * meters, turned))
        try:
            self.result = solve(motions, self.params.robot.wheel_base_m)
            self.log.info("odometry calibration: %s (gyro bias %.5f rad/s)", self.result, self.gyro_bias_radps)
        except ImplausibleCalibration as err:
            self.error = str(err)
        self.finish()
