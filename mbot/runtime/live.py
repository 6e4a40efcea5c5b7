"""Run nodes in this OS process on real LCM with wall-clock time, until SIGINT or SIGTERM."""

from __future__ import annotations

import logging
import os
import re
import select
import signal
import time
from collections.abc import Iterable

import lcm

from mbot.errors import UserError
from mbot.runtime.dispatch import Dispatcher
from mbot.runtime.node import Node
from mbot.runtime.schedule import TimerSchedule

log = logging.getLogger("mbot.runtime")

DEFAULT_LCM_URL = "udpm://239.255.76.67:7667?ttl=0"
_MAX_WAIT_S = 0.05  # the loop wakes at least this often to notice a stop request


def resolve_lcm_url(url: str | None = None) -> str:
    """The URL to use: the one given, else $LCM_DEFAULT_URL, else SPEC section 3's ttl=0 default."""
    return url or os.environ.get("LCM_DEFAULT_URL") or DEFAULT_LCM_URL


def wall_clock_us() -> int:
    return time.time_ns() // 1000


class LiveRunner:
    """Hosts nodes on one `lcm.LCM`, firing their timers on a timed loop.

    Channel names get `channel_prefix` on the wire (several robots on one network), never in the nodes.
    """

    def __init__(self, nodes: Iterable[Node], lcm_url: str | None = None, channel_prefix: str = "") -> None:
        self.nodes = list(nodes)
        self.url = resolve_lcm_url(lcm_url)
        self.prefix = channel_prefix
        self.dispatcher = Dispatcher()
        self._stop_requested = False
        self._lcm: lcm.LCM | None = None
        self._schedule = TimerSchedule()
        self._start_us = 0

    def publish(self, channel: str, msg) -> None:
        assert self._lcm is not None
        self._lcm.publish(self.prefix + channel, msg.encode())

    def request_stop(self, *_args) -> None:
        self._stop_requested = True

    def run(self, duration_s: float | None = None, handle_signals: bool = True) -> None:
        """Run until stopped (signal, `request_stop`) or for `duration_s` seconds."""
        previous = {}
        if handle_signals:
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, self.request_stop)
        try:
            self.open()
            end_us = None if duration_s is None else self._start_us + round(duration_s * 1e6)
            while not self._stop_requested:
                now = wall_clock_us()
                if end_us is not None and now >= end_us:
                    break
                self.step(_MAX_WAIT_S if end_us is None else min(_MAX_WAIT_S, (end_us - now) / 1e6))
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
            self.close()

    def open(self) -> None:
        """Open LCM, attach and subscribe the nodes, schedule their timers and start them.

        `run` does this itself; a caller with its own event loop (a GUI timer) calls `open`, then `step`
        repeatedly, then `close`.
        """
        try:
            self._lcm = lcm.LCM(self.url)
        except Exception as err:  # lcm raises a bare RuntimeError/OSError for a bad URL or network
            raise UserError(f"cannot open LCM at '{self.url}': {err}") from None
        lc = self._lcm
        for node in self.nodes:
            node.attach(self.publish, wall_clock_us)
            self.dispatcher.add(node)
        prefix_len = len(self.prefix)
        for channel in self.dispatcher.channels():
            sub = lc.subscribe(re.escape(self.prefix + channel),
                               lambda ch, data: self.dispatcher.deliver(ch[prefix_len:], data, wall_clock_us()))
            sub.set_queue_capacity(1000)
        self._schedule = TimerSchedule()
        self._start_us = wall_clock_us()
        for node in self.nodes:
            for timer in node.timers():
                self._schedule.add(timer, self._start_us)
        for node in self.nodes:
            node.start()
        log.debug("live on %s with %d node(s), channels %s", self.url, len(self.nodes), self.dispatcher.channels())

    def step(self, max_wait_s: float = 0.0) -> bool:
        """One turn of the loop: fire the earliest due timer, or else wait at most `max_wait_s` (less when a
        timer falls due sooner) for one message and handle it. True when a timer or a message was handled."""
        assert self._lcm is not None, "step() before open()"
        now = wall_clock_us()
        callback = self._schedule.pop_due(now)
        if callback is not None:
            self.dispatcher.run_timer(callback, now)
            return True
        due = self._schedule.next_due_us()
        wait_s = max_wait_s if due is None else min(max_wait_s, (due - now) / 1e6)
        # select retries after a signal (PEP 475) where lcm's own handle_timeout fails with EINTR
        readable, _, _ = select.select([self._lcm.fileno()], [], [], max(0.0, wait_s))
        if readable:
            self._lcm.handle()
            return True
        return False

    def close(self) -> None:
        """Stop the nodes and release LCM (after `open`; `run` calls it itself)."""
        if self._lcm is None:
            return
        for node in self.nodes:
            node.stop()
        self._lcm = None
