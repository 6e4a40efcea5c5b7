"""`SerialBoard`: the `Board` interface over a serial port speaking docs/SERIAL_PROTOCOL.md."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

import serial

from mbot.errors import UserError
from mbot.firmware.serial_protocol import READING, FrameDecoder, decode_reading, encode_duty
from mbot.hardware import BoardReading

log = logging.getLogger("mbot.firmware.serial")


class SerialBoard:
    """Reads the board's streamed samples without blocking and sends duty frames.

    `read()` returns the newest sample, or None when none has arrived for `answer_timeout_s` (the board is
    silent, or its port vanished; the port is then reopened every `reopen_period_s`). Call it every loop
    step: the board streams, and a line left undrained fills with old samples while new ones are lost.
    """

    def __init__(self, port: str, baudrate: int = 115200, answer_timeout_s: float = 0.2,
                 reopen_period_s: float = 1.0, clock: Callable[[], float] = time.monotonic) -> None:
        self.port_name = port
        self.baudrate = baudrate
        self.answer_timeout_s = answer_timeout_s
        self.reopen_period_s = reopen_period_s
        self._clock = clock
        self.decoder = FrameDecoder()
        self._latest: BoardReading | None = None
        self._latest_s = -float("inf")
        self._last_open_try_s = clock()
        try:
            self._serial: serial.Serial | None = serial.Serial(port, baudrate, timeout=0, write_timeout=0)
        except (serial.SerialException, OSError) as err:
            raise UserError(f"cannot open board port {port}: {err}") from None

    def read(self) -> BoardReading | None:
        now = self._clock()
        data = self._receive(now)
        for frame_type, payload in self.decoder.feed(data):
            if frame_type == READING:
                self._latest, self._latest_s = decode_reading(payload), now
        if now - self._latest_s > self.answer_timeout_s:
            return None
        return self._latest

    def set_duty(self, left: float, right: float) -> None:
        if self._serial is None:
            return
        try:
            self._serial.write(encode_duty(left, right))
        except serial.SerialTimeoutException:
            pass  # the output buffer is full: this frame is lost like a dropped byte; the next one follows
        except (serial.SerialException, OSError) as err:
            self._drop(err)

    def close(self) -> None:
        if self._serial is not None:
            self._serial.close()
            self._serial = None

    def _receive(self, now: float) -> bytes:
        if self._serial is None:
            if now - self._last_open_try_s < self.reopen_period_s:
                return b""
            self._last_open_try_s = now
            try:
                self._serial = serial.Serial(self.port_name, self.baudrate, timeout=0, write_timeout=0)
                log.info("board port %s reopened", self.port_name)
            except (serial.SerialException, OSError):
                return b""
        try:
            return self._serial.read(self._serial.in_waiting or 1)
        except (serial.SerialException, OSError) as err:
            self._drop(err)
            return b""

    def _drop(self, err: Exception) -> None:
        log.warning("board port %s failed (%s); will reopen it", self.port_name, err)
        self.close()
        self._last_open_try_s = self._clock()
