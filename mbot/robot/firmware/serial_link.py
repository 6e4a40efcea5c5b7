"""`SerialLink`: a serial port that never blocks and survives its device vanishing (reopened periodically)."""

from __future__ import annotations

import argparse
import logging
import time
from collections.abc import Callable

import serial

from mbot.cli import positive_int
from mbot.errors import UserError

log = logging.getLogger("mbot.serial")

BOARD_BAUD = 115200   # the board links' rate: our serial protocol and the MBot control board's USB link alike


def add_baud_argument(parser: argparse.ArgumentParser) -> None:
    """`--baud` of every command that talks to a board."""
    parser.add_argument("--baud", type=positive_int, default=BOARD_BAUD,
                        help=f"serial baud rate (default {BOARD_BAUD})")


class SerialLink:
    """Non-blocking reads and writes on a serial port; a failed port is closed and reopened every
    `reopen_period_s` (the USB cable came out, the board rebooted), reads meanwhile giving nothing and
    writes being dropped. Opening fails with a one-line `UserError` only the first time."""

    def __init__(self, port: str, baudrate: int = BOARD_BAUD, reopen_period_s: float = 1.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.port_name = port
        self.baudrate = baudrate
        self.reopen_period_s = reopen_period_s
        self._clock = clock
        self._last_open_try_s = clock()
        self.reopens = 0
        try:
            self._serial: serial.Serial | None = serial.Serial(port, baudrate, timeout=0, write_timeout=0)
        except (serial.SerialException, OSError) as err:
            raise UserError(f"cannot open board port {port}: {err}") from None

    @property
    def is_open(self) -> bool:
        return self._serial is not None

    def read(self) -> bytes:
        """Whatever has arrived (possibly nothing)."""
        if self._serial is None and not self._reopen():
            return b""
        assert self._serial is not None
        try:
            return self._serial.read(self._serial.in_waiting or 1)
        except (serial.SerialException, OSError) as err:
            self._drop(err)
            return b""

    def write(self, data: bytes) -> int:
        """Queue bytes; a full output buffer loses them as a line loses bytes (the next frame follows)."""
        if self._serial is None:
            return 0
        try:
            return self._serial.write(data) or 0
        except serial.SerialTimeoutException:
            return 0
        except (serial.SerialException, OSError) as err:
            self._drop(err)
            return 0

    def close(self) -> None:
        if self._serial is not None:
            self._serial.close()
            self._serial = None

    def _reopen(self) -> bool:
        now = self._clock()
        if now - self._last_open_try_s < self.reopen_period_s:
            return False
        self._last_open_try_s = now
        try:
            self._serial = serial.Serial(self.port_name, self.baudrate, timeout=0, write_timeout=0)
        except (serial.SerialException, OSError):
            return False
        self.reopens += 1
        log.info("port %s reopened", self.port_name)
        return True

    def _drop(self, err: Exception) -> None:
        log.warning("port %s failed (%s); will reopen it", self.port_name, err)
        self.close()
        self._last_open_try_s = self._clock()
