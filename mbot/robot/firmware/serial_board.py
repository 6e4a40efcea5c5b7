"""`SerialBoard`: the `Board` interface over a serial port speaking docs/SERIAL_PROTOCOL.md."""

from __future__ import annotations

import time
from collections.abc import Callable

from mbot.robot.firmware.serial_link import BOARD_BAUD, SerialLink
from mbot.robot.firmware.serial_protocol import READING, FrameDecoder, decode_reading, encode_duty
from mbot.robot.board import BoardReading


class SerialBoard:
    """Reads the board's streamed samples without blocking and sends duty frames.

    `read()` returns the newest sample, or None when none has arrived for `answer_timeout_s` (the board is
    silent, or its port vanished; the port is then reopened every `reopen_period_s`). Call it every loop
    step: the board streams, and a line left undrained fills with old samples while new ones are lost.
    """

    def __init__(self, port: str, baudrate: int = BOARD_BAUD, answer_timeout_s: float = 0.2,
                 reopen_period_s: float = 1.0, clock: Callable[[], float] = time.monotonic) -> None:
        self.answer_timeout_s = answer_timeout_s
        self._clock = clock
        self.link = SerialLink(port, baudrate, reopen_period_s, clock)
        self.decoder = FrameDecoder()
        self._latest: BoardReading | None = None
        self._latest_s = -float("inf")

    def read(self) -> BoardReading | None:
        now = self._clock()
        for frame_type, payload in self.decoder.feed(self.link.read()):
            if frame_type == READING:
                self._latest, self._latest_s = decode_reading(payload), now
        if now - self._latest_s > self.answer_timeout_s:
            return None
        return self._latest

    def set_duty(self, left: float, right: float) -> None:
        self.link.write(encode_duty(left, right))

    def close(self) -> None:
        self.link.close()
