"""The firmware loop as a node: a fixed-rate timer reading the board, running a wheel controller and odometry."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

from lcmtypes import mbot_motor_command_t, odometry_t, reset_odometry_t, timestamp_t
from mbot import channels
from mbot.robot.firmware.controllers import WheelController
from mbot.robot.firmware.odometry import Odometry, OdometryParams
from mbot.geometry import wrap_angle
from mbot.robot.board import Board, BoardReading
from mbot.messages import checked_utime, encoders_to_msg, imu_to_msg, motor_command_from_msg, pose_to_msg
from mbot.runtime import Node, Subscription, Timer


@dataclass(frozen=True)
class FirmwareParams:
    """`rate_hz`: loop rate (50 to 100 Hz); `command_timeout_s`: the watchdog (no motor command for this
    long stops the motors); `idle_speed_mps`: with a zero command, wheels slower than this are switched off
    instead of held by the PID; `max_plausible_speed_mps`: a tick jump implying a faster wheel (a board
    reset) re-baselines the encoders instead of entering odometry; `command_limit_mps` and
    `command_limit_radps`: commands are clamped to these, a little beyond what the robot can do (a faster
    command saturates the motors anyway, and an absurd one, from a corrupt message, must not wind the
    controller's filters up so far that the robot runs on at full speed for seconds after a stop)."""

    rate_hz: float = 50.0
    command_timeout_s: float = 0.5
    idle_speed_mps: float = 0.02
    max_plausible_speed_mps: float = 5.0
    command_limit_mps: float = 1.2
    command_limit_radps: float = 2 * math.pi
    odometry: OdometryParams = field(default_factory=OdometryParams)


def limit_command(v_mps: float, w_radps: float, v_max_mps: float, w_max_radps: float) -> tuple[float, float, bool]:
    """A motor command clamped to the limits, and whether it had to be."""
    clamped = abs(v_mps) > v_max_mps or abs(w_radps) > w_max_radps
    return (max(-v_max_mps, min(v_max_mps, v_mps)), max(-w_max_radps, min(w_max_radps, w_radps)), clamped)


@dataclass
class FirmwareStats:
    steps: int = 0
    commands: int = 0
    commands_clamped: int = 0   # commands beyond the command limits
    watchdog_stops: int = 0     # times the watchdog stopped a moving command
    board_losses: int = 0       # times the board stopped answering
    encoder_jumps: int = 0


class FirmwareNode(Node):
    """Subscribes MBOT_MOTOR_COMMAND, RESET_ODOMETRY, MBOT_TIMESYNC; publishes MBOT_ENCODERS, MBOT_IMU, ODOMETRY.

    Published utimes are on the Pi's clock: the board's sample time plus the board-to-local offset (the
    smallest seen since the board (re)connected, i.e. the least-delayed sample) plus the local-to-Pi offset
    that the last MBOT_TIMESYNC gave.
    """

    name = "firmware"

    def __init__(self, board: Board, controller: WheelController, params: FirmwareParams = FirmwareParams()) -> None:
        super().__init__()
        if not 1.0 <= params.rate_hz <= 1000.0:
            raise ValueError(f"firmware rate must be 1..1000 Hz, got {params.rate_hz}")
        self.board = board
        self.controller = controller
        self.params = params
        self.odometry = Odometry(params.odometry)
        self.stats = FirmwareStats()
        self.duty = (0.0, 0.0)
        self.wheel_speeds_mps = (0.0, 0.0)
        self._last: BoardReading | None = None
        self._board_offset_us: int | None = None
        self._pi_offset_us = 0
        self._command: tuple[float, float] | None = None
        self._command_us = 0
        self._board_lost = False
        self._driving = False

    def subscriptions(self) -> Iterable[Subscription]:
        return (Subscription(channels.MBOT_MOTOR_COMMAND, mbot_motor_command_t, self.on_command),
                Subscription(channels.RESET_ODOMETRY, reset_odometry_t, self.on_reset),
                Subscription(channels.MBOT_TIMESYNC, timestamp_t, self.on_timesync))

    def timers(self) -> Iterable[Timer]:
        return (Timer(1.0 / self.params.rate_hz, self.step),)

    def stop(self) -> None:
        self.board.set_duty(0.0, 0.0)

    def on_command(self, msg: mbot_motor_command_t) -> None:
        v, w, clamped = limit_command(*motor_command_from_msg(msg), self.params.command_limit_mps,
                                      self.params.command_limit_radps)
        self.stats.commands_clamped += clamped
        self._command = (v, w)
        self._command_us = self.now_us()
        self.stats.commands += 1

    def on_reset(self, msg: reset_odometry_t) -> None:
        self.odometry.reset(msg.x, msg.y, msg.theta)
        self.log.info("odometry reset to (%.3f, %.3f, %.3f)", msg.x, msg.y, msg.theta)

    def on_timesync(self, msg: timestamp_t) -> None:
        self._pi_offset_us = checked_utime(msg.utime, "timesync") - self.now_us()

    def pi_utime(self, board_utime: int) -> int:
        """A board sample time on the Pi's clock."""
        return board_utime + (self._board_offset_us or 0) + self._pi_offset_us

    def step(self) -> None:
        reading = self.board.read()
        if reading is None:
            self._lose_board()
            return
        if self._board_lost:
            self._board_lost = False
            self._board_offset_us = None
            self.log.info("board answers again")
        offset = self.now_us() - reading.utime
        if self._board_offset_us is None or offset < self._board_offset_us:
            self._board_offset_us = offset
        last = self._last
        if last is not None and reading.utime <= last.utime:
            return  # no new sample since the last step: the duties stand
        self._last = reading
        if last is None:
            return
        dt_s = (reading.utime - last.utime) / 1e6
        d_left, d_right = reading.left_ticks - last.left_ticks, reading.right_ticks - last.right_ticks
        # nominal tick size, as the motor calibration's sweep measured speeds (odometry applies the scales)
        meters_per_tick = self.params.odometry.robot.meters_per_tick
        left_mps, right_mps = d_left * meters_per_tick / dt_s, d_right * meters_per_tick / dt_s
        if max(abs(left_mps), abs(right_mps)) > self.params.max_plausible_speed_mps:
            self.stats.encoder_jumps += 1
            self.log.warning("encoder jump of (%d, %d) ticks in %.3f s ignored (board reset?)", d_left, d_right, dt_s)
            return
        self.stats.steps += 1
        self.wheel_speeds_mps = (left_mps, right_mps)
        dtheta_gyro = wrap_angle(reading.tb_angles_rad[2] - last.tb_angles_rad[2])
        pose = self.odometry.update(d_left, d_right, dtheta_gyro if math.isfinite(dtheta_gyro) else None)
        self.duty = self._control(left_mps, right_mps, dt_s)
        self.board.set_duty(*self.duty)
        utime = self.pi_utime(reading.utime)
        self.publish(channels.MBOT_ENCODERS,
                     encoders_to_msg(utime, reading.left_ticks, reading.right_ticks, d_left, d_right))
        self.publish(channels.MBOT_IMU, imu_to_msg(reading, utime))
        self.publish(channels.ODOMETRY, pose_to_msg(pose, odometry_t, utime))

    def _control(self, left_mps: float, right_mps: float, dt_s: float) -> tuple[float, float]:
        stale = self.now_us() - self._command_us > self.params.command_timeout_s * 1e6
        if self._command is None or stale:
            if self._driving:
                self.stats.watchdog_stops += 1
                self.log.warning("no motor command for %.1f s: motors stopped", self.params.command_timeout_s)
            self._command = None
            return self._idle()
        v, w = self._command
        idle = self.params.idle_speed_mps
        if v == 0.0 and w == 0.0 and abs(left_mps) < idle and abs(right_mps) < idle:
            return self._idle()
        self._driving = True
        return self.controller.update(v, w, left_mps, right_mps, dt_s)

    def _idle(self) -> tuple[float, float]:
        self._driving = False
        self.controller.reset()
        return 0.0, 0.0

    def _lose_board(self) -> None:
        self.board.set_duty(0.0, 0.0)
        self.controller.reset()
        self._driving = False
        if not self._board_lost:
            self._board_lost = True
            self.stats.board_losses += 1
            self.log.warning("board stopped answering: motors stopped")
