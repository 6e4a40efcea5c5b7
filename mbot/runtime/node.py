"""The node: a plain class declaring its subscriptions and timers, handed a publish function and a clock."""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from mbot.ratelimit import LogLimiter

PublishFn = Callable[[str, Any], None]
ClockFn = Callable[[], int]


@dataclass(frozen=True)
class Subscription:
    """Deliver messages on `channel`, decoded as `msg_type`, to `handler(msg)`.

    With `check_finite` (the default) a message with a NaN or infinite number in a scalar field, a
    fixed-size array or a nested struct is counted as malformed and never reaches the handler;
    variable-length number arrays (lidar ranges) are left to the handler.
    """

    channel: str
    msg_type: type
    handler: Callable[[Any], None]
    check_finite: bool = True


@dataclass(frozen=True)
class Timer:
    """Call `callback()` every `period_s` seconds of runtime time, first at start + `period_s`."""

    period_s: float
    callback: Callable[[], None]

    def __post_init__(self) -> None:
        if not self.period_s > 0:
            raise ValueError(f"timer period must be positive, got {self.period_s}")


class Node:
    """Base class of every process component.

    A node never opens sockets, starts threads or reads the wall clock: the runner that hosts it calls
    `attach` with a publish function and a clock (microseconds), delivers its subscriptions and fires its
    timers. The same node therefore runs live on LCM, on the simulated bus and on a log.
    """

    name = "node"

    def __init__(self) -> None:
        self._publish: PublishFn | None = None
        self._clock: ClockFn | None = None
        self.log = logging.getLogger(f"mbot.{self.name}")
        self._log_limiter = LogLimiter()

    def attach(self, publish: PublishFn, clock: ClockFn) -> None:
        self._publish, self._clock = publish, clock

    def subscriptions(self) -> Iterable[Subscription]:
        return ()

    def timers(self) -> Iterable[Timer]:
        return ()

    def start(self) -> None:
        """Called once after `attach`, before any message or timer."""

    def stop(self) -> None:
        """Called once when the runner shuts down."""

    def publish(self, channel: str, msg: Any) -> None:
        if self._publish is None:
            raise RuntimeError(f"node {self.name} is not attached to a runner")
        self._publish(channel, msg)

    def warn_limited(self, key: str, fmt: str, *args: Any) -> None:
        """Log a warning about a problem that bad input can repeat at any rate: at most once every 5 s of
        runtime time per `key`, saying how many were held back since the last one."""
        if self._log_limiter.allow(key, self.now_us()):
            held = self._log_limiter.held_back(key)
            if held:
                fmt, args = fmt + " (and %d more since the last)", (*args, held)
            self.log.warning(fmt, *args, extra={"limit_key": key})

    def now_us(self) -> int:
        """The runner's current time in microseconds (wall clock live, simulated clock otherwise)."""
        if self._clock is None:
            raise RuntimeError(f"node {self.name} is not attached to a runner")
        return self._clock()
