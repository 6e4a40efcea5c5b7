"""At most one log line per kind of problem every few seconds of runtime time, however often it happens."""

from __future__ import annotations

from collections.abc import Hashable

LOG_INTERVAL_US = 5_000_000  # a kind of problem is logged at most once every 5 s


class LogLimiter:
    """Decides per key whether a problem may be logged now, and counts the ones it held back."""

    def __init__(self, interval_us: int = LOG_INTERVAL_US) -> None:
        self.interval_us = interval_us
        self._last_us: dict[Hashable, int] = {}
        self._held: dict[Hashable, int] = {}

    def allow(self, key: Hashable, now_us: int) -> bool:
        """True when nothing under `key` was logged in the last interval (or the clock went back)."""
        last = self._last_us.get(key)
        if last is None or now_us - last >= self.interval_us or now_us < last:
            self._last_us[key] = now_us
            return True
        self._held[key] = self._held.get(key, 0) + 1
        return False

    def held_back(self, key: Hashable) -> int:
        """How many under `key` were held back since the last one allowed; resets the count."""
        return self._held.pop(key, 0)
