"""Decode, check and hand incoming messages to node handlers, counting whatever goes wrong."""

from __future__ import annotations

import logging
from collections import defaultdict
from dataclasses import dataclass
from typing import Any

from mbot.messages import MessageError
from mbot.runtime.node import Node, Subscription
from mbot.ratelimit import LogLimiter
from mbot.runtime.validate import first_nonfinite_field

log = logging.getLogger("mbot.runtime")


@dataclass
class ChannelStats:
    """Counts for one channel: delivered messages, malformed ones, and handler failures."""

    received: int = 0
    malformed: int = 0
    handler_errors: int = 0


class Dispatcher:
    """Routes raw message bytes to the subscriptions of a set of nodes.

    A message that does not decode, holds a non-finite number, or makes its handler raise `MessageError`
    is counted as malformed. Any other exception from a handler or timer is a bug: with `strict` (tests,
    simulation) it propagates; otherwise it is counted and logged and the process goes on.
    """

    def __init__(self, strict: bool = False) -> None:
        self.strict = strict
        self._subs: dict[str, list[tuple[Node, Subscription]]] = defaultdict(list)
        self.stats: dict[str, ChannelStats] = defaultdict(ChannelStats)
        self._limiter = LogLimiter()
        self.timer_errors = 0

    def add(self, node: Node) -> None:
        for sub in node.subscriptions():
            self._subs[sub.channel].append((node, sub))

    def remove(self, node: Node) -> None:
        for channel in list(self._subs):
            subs = [(n, sub) for n, sub in self._subs[channel] if n is not node]
            if subs:
                self._subs[channel] = subs
            else:
                del self._subs[channel]

    def channels(self) -> list[str]:
        return sorted(self._subs)

    def subscribed(self, channel: str) -> bool:
        return channel in self._subs

    def deliver(self, channel: str, data: bytes, now_us: int) -> None:
        subs = self._subs.get(channel)
        if not subs:
            return
        stats = self.stats[channel]
        decoded: dict[type, Any] = {}
        for node, sub in subs:
            if sub.msg_type not in decoded:
                decoded[sub.msg_type] = self._decode(channel, sub, data, now_us)
            msg = decoded[sub.msg_type]
            if msg is None:
                continue
            try:
                sub.handler(msg)
            except MessageError as err:
                stats.malformed += 1
                self._rate_limited(channel, "malformed", now_us, "malformed message on %s (%s); %d so far",
                                   channel, err, stats.malformed)
            except Exception as err:
                if self.strict:
                    raise
                stats.handler_errors += 1
                self._rate_limited(channel, "handler", now_us,
                                   "%s: handler of %s failed: %r (%d so far)", node.name, channel, err,
                                   stats.handler_errors, exc_info=True)

    def run_timer(self, callback, now_us: int) -> None:
        """Fire one timer callback, under the same rules as handlers."""
        try:
            callback()
        except Exception as err:
            if self.strict:
                raise
            name = getattr(callback, "__qualname__", repr(callback))
            self.timer_errors += 1
            self._rate_limited(name, "timer", now_us, "timer %s failed: %r (%d timer failures so far)", name,
                               err, self.timer_errors, exc_info=True)

    def _decode(self, channel: str, sub: Subscription, data: bytes, now_us: int) -> Any:
        stats = self.stats[channel]
        try:
            msg = sub.msg_type.decode(data)
            bad = first_nonfinite_field(msg) if sub.check_finite else None
            reason = None if bad is None else f"non-finite {bad}"
        except Exception as err:  # lcm-gen raises ValueError, struct.error, and others on garbage
            msg, reason = None, f"cannot decode as {sub.msg_type.__name__}: {err or type(err).__name__}"
        if reason is not None:
            stats.malformed += 1
            self._rate_limited(channel, "malformed", now_us, "malformed message on %s (%s); %d so far",
                               channel, reason, stats.malformed)
            return None
        stats.received += 1
        return msg

    def _rate_limited(self, channel: str, kind: str, now_us: int, fmt: str, *args: Any,
                      exc_info: bool = False) -> None:
        if self._limiter.allow((channel, kind), now_us):
            log.warning(fmt, *args, extra={"limit_key": (channel, kind)})
            if exc_info:
                log.debug("traceback of the failure above", exc_info=True)
