"""The board side of the serial link: serves any `Board` over a byte port (a pty, or a UART on real hardware)."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Protocol

from mbot.robot.firmware.serial_protocol import SET_DUTY, FrameDecoder, decode_duty, encode_reading
from mbot.robot.board import Board, safe_duty
from mbot.runtime import Node, Timer


class BytePort(Protocol):
    def read(self) -> bytes: ...
    def write(self, data: bytes) -> int: ...


class BoardServerNode(Node):
    """At `rate_hz`: applies the newest duty frame received, then streams one sample frame.

    Its own watchdog: no duty frame for `command_timeout_s` (the host died or the cable came out) stops the
    motors, as a real board must on its own.
    """

    name = "board_server"

    def __init__(self, board: Board, port: BytePort, rate_hz: float = 100.0, command_timeout_s: float = 0.5) -> None:
        super().__init__()
        self.board = board
        self.port = port
        self.rate_hz = rate_hz
        self.command_timeout_s = command_timeout_s
        self.decoder = FrameDecoder()
        self._last_command_us: int | None = None

    def timers(self) -> Iterable[Timer]:
        return (Timer(1.0 / self.rate_hz, self.service),)

    def service(self) -> None:
        now = self.now_us()
        duties = [decode_duty(p) for t, p in self.decoder.feed(self.port.read()) if t == SET_DUTY]
        if duties:
            left, right = duties[-1]
            self.board.set_duty(safe_duty(left), safe_duty(right))
            self._last_command_us = now
        elif self._last_command_us is not None and now - self._last_command_us > self.command_timeout_s * 1e6:
            self.board.set_duty(0.0, 0.0)
            self._last_command_us = None
            self.log.warning("no duty frame for %.1f s: motors stopped", self.command_timeout_s)
        reading = self.board.read()
        if reading is not None:
            self.port.write(encode_reading(reading))

    def stop(self) -> None:
        self.board.set_duty(0.0, 0.0)
