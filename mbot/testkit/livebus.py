"""Test-side helper: a real LCM subscriber that collects messages for a while."""

from __future__ import annotations

import time
from collections.abc import Callable

import lcm


class Listener:
    """Subscribes to channels on a real LCM URL and keeps (channel, bytes) in arrival order."""

    def __init__(self, url: str, channels: str = ".*") -> None:
        self.lc = lcm.LCM(url)
        self.received: list[tuple[str, bytes]] = []
        self.lc.subscribe(channels, lambda ch, data: self.received.append((ch, data)))

    def publish(self, channel: str, msg) -> None:
        self.lc.publish(channel, msg.encode())

    def spin(self, seconds: float) -> None:
        """Handle messages for `seconds`, then whatever has already arrived: a test descheduled past the end on a
        loaded machine still receives every datagram sent before it (bounded, for streams that never pause)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.lc.handle_timeout(20)
        drain_end = time.monotonic() + 1.0
        while self.lc.handle_timeout(0) > 0 and time.monotonic() < drain_end:
            pass

    def spin_until(self, condition: Callable[[], bool], timeout_s: float, action: Callable[[], None] | None = None) -> bool:
        """Handle messages until `condition()` holds (True) or `timeout_s` passes (False)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if condition():
                return True
            if action is not None:
                action()
            self.lc.handle_timeout(20)
        return condition()

    def on(self, channel: str) -> list[bytes]:
        return [data for ch, data in self.received if ch == channel]
