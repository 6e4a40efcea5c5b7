"""How old an input may get before it counts as stale: fixed, or a few of the intervals it has been arriving at."""

from __future__ import annotations

import math
from bisect import bisect_left, insort
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass


@dataclass(frozen=True)
class StalenessParams:
    """`limit_s` set: that limit, whatever the rate. None: `periods` times the longer intervals it comes at
    (the `longer_percentile`th percentile of the last `window`), never below `floor_s`. So a 1-2 Hz lidar's
    poses are not stale between two scans, while a steady 10 Hz stream is judged by `floor_s`; an outage now and then (one
    interval in ten at most) does not raise the limit, so the next outage is still caught in time."""

    limit_s: float | None = None
    floor_s: float = 1.0
    periods: float = 4.0
    window: int = 100
    longer_percentile: float = 90.0

    def __post_init__(self) -> None:
        if not (self.floor_s > 0 and self.periods > 0 and self.window >= 1 and 0 <= self.longer_percentile <= 100
                and (self.limit_s is None or self.limit_s > 0)):
            raise ValueError("staleness limit, floor and periods must be positive, window at least 1, "
                             "percentile within 0..100")


def sorted_percentile(ordered: list[int] | list[float], q: float) -> float:
    """The q-th percentile (0..100) of a non-empty ascending list: the same float as `numpy.percentile`
    (its default linear interpolation, in its arithmetic), without sorting or copying."""
    n = len(ordered)
    position = (n - 1) * (q / 100)
    if position >= n - 1:
        return float(ordered[-1])
    below = math.floor(position)
    t = position - below
    a, b = float(ordered[below]), float(ordered[below + 1])
    return b - (b - a) * (1 - t) if t >= 0.5 else a + (b - a) * t   # numpy's _lerp, both branches


def adaptive_limit_help(what: str, params: StalenessParams) -> str:
    """The --help text of an option whose default limit follows the rate an input arrives at."""
    return (f"{what} (default: {params.periods:g} of the longer intervals it arrives at "
            f"(their {params.longer_percentile:g}th percentile), {params.floor_s:g} s at least)")


class Staleness:
    """The age limit of one input, learnt from when it arrives (`heard`, microseconds of the node's clock).

    The last `window` intervals are kept in arrival order and in sorted order (one insertion and one
    removal per message), and the limit is worked out once per new interval: asked at every message and
    tick, it costs no percentile over the window each time."""

    def __init__(self, params: StalenessParams = StalenessParams()) -> None:
        self.params = params
        self._intervals_us: deque[int] = deque()
        self._sorted_us: list[int] = []
        self._last_us: int | None = None
        self._limit_s: float | None = None      # the adaptive limit of the intervals as they are; None: not yet

    def heard(self, now_us: int) -> None:
        if self._last_us is not None and now_us > self._last_us:
            interval = now_us - self._last_us
            if len(self._intervals_us) == self.params.window:
                del self._sorted_us[bisect_left(self._sorted_us, self._intervals_us.popleft())]
            self._intervals_us.append(interval)
            insort(self._sorted_us, interval)
            self._limit_s = None
        self._last_us = now_us

    @property
    def limit_s(self) -> float:
        p = self.params
        if p.limit_s is not None:
            return p.limit_s
        if self._limit_s is None:
            self._limit_s = p.floor_s if not self._sorted_us else max(
                p.floor_s, p.periods * (sorted_percentile(self._sorted_us, p.longer_percentile) / 1e6))
        return self._limit_s

    def age_s(self, now_us: int) -> float | None:
        """Seconds since last heard (None: never)."""
        return None if self._last_us is None else (now_us - self._last_us) / 1e6

    def stale(self, now_us: int) -> bool:
        """Heard once and silent for longer than the limit since."""
        age = self.age_s(now_us)
        return age is not None and age > self.limit_s


class SilenceWatch:
    """Several inputs, each with its own `Staleness`: says once when one that was heard falls silent beyond its
    limit, and once when it is back."""

    def __init__(self, names: Iterable[str], params: StalenessParams = StalenessParams()) -> None:
        self.inputs = {name: Staleness(params) for name in names}
        self._silent: set[str] = set()

    def heard(self, name: str, now_us: int) -> float | None:
        """Note `name` heard now; the seconds it had been silent when it comes back from silence, else None."""
        staleness = self.inputs.get(name)
        if staleness is None:
            return None
        back_after_s = None
        if name in self._silent:
            self._silent.discard(name)
            back_after_s = staleness.age_s(now_us)
        staleness.heard(now_us)
        return back_after_s

    def newly_silent(self, now_us: int) -> list[tuple[str, float]]:
        """(name, seconds silent) of each input that has just gone silent beyond its limit."""
        out = []
        for name, staleness in self.inputs.items():
            age = staleness.age_s(now_us)
            if age is not None and age >= staleness.limit_s and name not in self._silent:
                self._silent.add(name)
                out.append((name, age))
        return out
