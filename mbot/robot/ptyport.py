"""A pseudo-terminal standing in for a device's serial port: the device side reads and writes the master,
any serial client (pyserial) opens the slave path as it would /dev/ttyUSB0."""

from __future__ import annotations

import errno
import os
import tty


class PtyPort:
    """A raw (no echo, no line discipline) pty pair; I/O on the master never blocks.

    The slave stays open here too, so a client may come and go without the master seeing a hang-up.
    Bytes written while nobody reads queue in the kernel until its buffer fills; then writes are dropped
    (a real serial line loses them too) and counted in `dropped_bytes`.
    """

    def __init__(self) -> None:
        self.master_fd, self._slave_fd = os.openpty()
        tty.setraw(self._slave_fd)
        os.set_blocking(self.master_fd, False)
        self.path = os.ttyname(self._slave_fd)
        self.dropped_bytes = 0

    def read(self, max_bytes: int = 65536) -> bytes:
        """Whatever the client has written so far (possibly nothing)."""
        try:
            return os.read(self.master_fd, max_bytes)
        except BlockingIOError:
            return b""
        except OSError as err:
            if err.errno == errno.EIO:  # no client at the moment
                return b""
            raise

    def write(self, data: bytes) -> int:
        """Queue bytes for the client; returns how many were accepted."""
        written = 0
        try:
            while written < len(data):
                written += os.write(self.master_fd, data[written:])
        except BlockingIOError:
            pass
        except OSError as err:
            if err.errno != errno.EIO:
                raise
        self.dropped_bytes += len(data) - written
        return written

    def close(self) -> None:
        for fd in (self.master_fd, self._slave_fd):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> PtyPort:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
