"""The order of a stream's utimes: in order, repeated, overtaken, or a clock that went back."""

from __future__ import annotations

import enum
from typing import Any


class Order(enum.Enum):
    NEXT = "next"              # newer than the latest: take it
    REPEATED = "repeated"      # the latest's utime again: drop it
    LATE = "late"              # a little older than the latest (overtaken by a newer one): drop it
    HELD = "held"              # far older than the latest: held until it is clear whether the clock went back
    RESTART = "restart"        # enough far-older items in order: the clock went back; start again from `held`


class TimeOrder:
    """Classifies each utime of a stream that should grow in time.

    A utime far older (by more than `restart_backstep_us`) than the latest means either that the source's
    clock went back (it restarted, a log looped) or that the latest was garbage far in the future; one
    alone may also be garbage far in the past. Such items are held, and once `restart_after` of them have
    come in order, each within `restart_backstep_us` of the one before (a stream, not scattered garbage),
    the stream starts again from them (RESTART; `take_held` gives them, oldest first). An item in order
    again forgets those held (they were the garbage). So no single bad utime, in the past or the future,
    can make every later item look out of order.

    After each NEXT, `stepped` says whether it came after a run of LATE items (more than one, not one
    overtaken): the source's clock stepped back by less than `restart_backstep_us`, and this item does not
    follow the last one taken.
    """

    def __init__(self, restart_backstep_us: int = 1_000_000, restart_after: int = 3) -> None:
        self.restart_backstep_us = restart_backstep_us
        self.restart_after = restart_after
        self.latest: int | None = None
        self.held: list[tuple[int, Any]] = []
        self.stepped = False
        self._late_run = 0     # LATE items since the last NEXT or RESTART

    def offer(self, utime: int, item: Any = None) -> Order:
        latest = self.latest
        if latest is None or utime > latest:
            self.latest = utime
            self.held.clear()
            self.stepped, self._late_run = self._late_run > 1, 0
            return Order.NEXT
        if utime == latest:
            return Order.REPEATED
        if latest - utime <= self.restart_backstep_us:
            self._late_run += 1
            return Order.LATE
        if self.held and not 0 < utime - self.held[-1][0] <= self.restart_backstep_us:
            self.held.clear()  # not a stream continuing the ones held: those were garbage
        self.held.append((utime, item))
        if len(self.held) < self.restart_after:
            return Order.HELD
        self.latest = utime
        self.stepped, self._late_run = False, 0
        return Order.RESTART

    def take_held(self) -> list:
        """The items of a RESTART, oldest first (the newest is the one just offered)."""
        items = [item for _, item in self.held]
        self.held.clear()
        return items
