"""Run many nodes in one process on a deterministic in-process bus with a simulated clock."""

from __future__ import annotations

import heapq
import random
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import lcm

from mbot.runtime.dispatch import Dispatcher
from mbot.runtime.node import Node, Subscription

# 2023-11-14T22:13:20Z: simulated time starts at a plausible wall-clock epoch, so utimes look like a robot's.
DEFAULT_START_UTIME = 1_700_000_000_000_000


class _Probe(Node):
    """Collects every message of one channel, decoded and checked like any node's input."""

    name = "probe"

    def __init__(self, channel: str, msg_type: type, sink: list) -> None:
        super().__init__()
        self._sub = Subscription(channel, msg_type, sink.append)

    def subscriptions(self) -> Iterable[Subscription]:
        return (self._sub,)


class SimRunner:
    """A deterministic event loop: timers and messages ordered by simulated time, then by arrival.

    Every published message is encoded, optionally written to an LCM event log (with simulated utimes, so
    `lcm-logplayer` replays it), and decoded again for each subscriber, exactly as on the wire. The bus
    can drop messages (`drop_probability`, on `drop_channels` or all) and delay them (`latency_us`);
    filters (`add_filter`) change or withhold messages at their sender, as a faulty sender would.
    """

    def __init__(self, nodes: Iterable[Node] = (), start_utime: int = DEFAULT_START_UTIME,
                 record: str | Path | None = None, strict: bool = True, drop_probability: float = 0.0,
                 drop_channels: Iterable[str] | None = None, latency_us: int = 0, seed: int = 0) -> None:
        self._now = int(start_utime)
        self._heap: list[tuple[int, int, Any, Any]] = []   # (due, seq, period: None message, 0 once, else timer)
        self._seq = 0
        self.dispatcher = Dispatcher(strict=strict)
        self.nodes: list[Node] = []
        self._timer_callbacks: dict[int, list[Callable[[], None]]] = {}   # id(node) -> its running timers
        self._filters: list[Callable[[str, bytes, int], bytes | None]] = []
        self._started = False
        self._log = lcm.EventLog(str(record), "w", overwrite=True) if record is not None else None
        self.drop_probability = drop_probability
        self.drop_channels = None if drop_channels is None else set(drop_channels)
        self.latency_us = int(latency_us)
        self._rng = random.Random(seed)
        self.published: dict[str, int] = {}
        self.dropped: dict[str, int] = {}
        self.withheld: dict[str, int] = {}
        for node in nodes:
            self.add(node)

    def now_us(self) -> int:
        return self._now

    def add(self, node: Node) -> Node:
        """Host another node; added while running, its timers start now."""
        node.attach(self.publish, self.now_us)
        self.dispatcher.add(node)
        self.nodes.append(node)
        if self._started:
            self._start_node(node)
        return node

    def remove(self, node: Node) -> None:
        """Take a node off the bus at once, as if its process were killed: its subscriptions and timers end,
        and its `stop` is not called."""
        self.nodes.remove(node)
        self.dispatcher.remove(node)
        callbacks = {id(c) for c in self._timer_callbacks.pop(id(node), ())}
        # in place: a node removed by an event is removed while `run_until_us` holds the heap
        self._heap[:] = [e for e in self._heap if not (e[2] is not None and id(e[3]) in callbacks)]
        heapq.heapify(self._heap)

    def call_at(self, utime: int, callback: Callable[[], None]) -> None:
        """Call `callback()` once at simulated time `utime` (now, if that has passed)."""
        self._push(max(int(utime), self._now), 0, callback)

    def add_filter(self, fault: Callable[[str, bytes, int], bytes | None]) -> None:
        """`fault(channel, data, now_us)` sees every message as it is published and returns the bytes to send
        instead, or None to withhold it (counted in `withheld`; neither logged nor delivered)."""
        self._filters.append(fault)

    @property
    def pending(self) -> int:
        """Events waiting: messages in flight, one-shot calls and timers."""
        return len(self._heap)

    def collect(self, channel: str, msg_type: type) -> list:
        """A list that fills with every message later published on `channel`, decoded as `msg_type`."""
        sink: list = []
        self.add(_Probe(channel, msg_type, sink))
        return sink

    def publish(self, channel: str, msg: Any) -> None:
        self.publish_raw(channel, msg.encode())

    def publish_raw(self, channel: str, data: bytes) -> None:
        """Put bytes on the bus as they are (what a faulty or foreign sender would send)."""
        self.published[channel] = self.published.get(channel, 0) + 1
        for fault in self._filters:
            changed = fault(channel, data, self._now)
            if changed is None:
                self.withheld[channel] = self.withheld.get(channel, 0) + 1
                return
            data = changed
        if self._log is not None:
            self._log.write_event(self._now, channel, data)
        if not self.dispatcher.subscribed(channel):
            return
        if self.drop_probability > 0 and (self.drop_channels is None or channel in self.drop_channels):
            if self._rng.random() < self.drop_probability:
                self.dropped[channel] = self.dropped.get(channel, 0) + 1
                return
        self._push(self._now + self.latency_us, None, (channel, data))

    def run_for(self, seconds: float) -> None:
        self.run_until_us(self._now + round(seconds * 1e6))

    def run_until_us(self, end_us: int) -> None:
        """Process every event due up to `end_us`; the clock then reads `end_us` (it never goes back)."""
        self._start()
        heap = self._heap
        while heap and heap[0][0] <= end_us:
            due, _seq, period_us, payload = heapq.heappop(heap)
            self._now = due
            if period_us is None:
                self.dispatcher.deliver(payload[0], payload[1], due)
            elif period_us == 0:
                self.dispatcher.run_timer(payload, due)
            else:
                self._push(due + period_us, period_us, payload)
                self.dispatcher.run_timer(payload, due)
        self._now = max(self._now, end_us)

    def run_while(self, condition: Callable[[], bool], max_seconds: float, step_s: float = 0.01) -> bool:
        """Run in steps while `condition()` holds, at most `max_seconds`; True when it stopped holding."""
        end = self._now + round(max_seconds * 1e6)
        step = max(1, round(step_s * 1e6))
        while condition():
            if self._now >= end:
                return False
            self.run_until_us(min(end, self._now + step))
        return True

    def close(self) -> None:
        for node in self.nodes:
            node.stop()
        if self._log is not None:
            self._log.close()
            self._log = None

    def __enter__(self) -> SimRunner:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _push(self, due: int, period_us: int | None, payload: Any) -> None:
        heapq.heappush(self._heap, (due, self._seq, period_us, payload))
        self._seq += 1

    def _start(self) -> None:
        if self._started:
            return
        self._started = True
        for node in self.nodes:
            self._start_node(node)

    def _start_node(self, node: Node) -> None:
        callbacks = self._timer_callbacks.setdefault(id(node), [])
        for timer in node.timers():
            period_us = max(1, round(timer.period_s * 1e6))
            self._push(self._now + period_us, period_us, timer.callback)
            callbacks.append(timer.callback)
        node.start()
