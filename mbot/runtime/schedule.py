"""Timer bookkeeping shared by the runners: which periodic callbacks are due, in a deterministic order."""

from __future__ import annotations

import heapq
from collections.abc import Callable

from mbot.runtime.node import Timer


class TimerSchedule:
    """A heap of timers keyed by due time (microseconds), ties broken by registration order."""

    def __init__(self) -> None:
        self._heap: list[tuple[int, int, int, Timer]] = []
        self._count = 0

    def add(self, timer: Timer, start_us: int) -> None:
        period_us = max(1, round(timer.period_s * 1e6))
        heapq.heappush(self._heap, (start_us + period_us, self._count, period_us, timer))
        self._count += 1

    def next_due_us(self) -> int | None:
        return self._heap[0][0] if self._heap else None

    def pop_due(self, now_us: int) -> Callable[[], None] | None:
        """The callback of the earliest timer due at or before `now_us` (rescheduled), or None."""
        if not self._heap or self._heap[0][0] > now_us:
            return None
        due, order, period_us, timer = self._heap[0]
        # A timer that fell far behind (a stalled process) skips the missed beats instead of bursting.
        next_due = due + period_us if due + period_us > now_us - period_us else now_us + period_us
        heapq.heapreplace(self._heap, (next_due, order, period_us, timer))
        return timer.callback
