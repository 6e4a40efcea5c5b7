"""Push an LCM event log through nodes as fast as the CPU allows, deterministically."""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import lcm

from mbot.errors import UserError
from mbot.runtime.node import Node
from mbot.runtime.sim import SimRunner

log = logging.getLogger("mbot.runtime")


@dataclass(frozen=True)
class LogEvent:
    """One event of an LCM log: receive time (microseconds), channel and raw message bytes."""

    utime: int
    channel: str
    data: bytes


@dataclass
class FeedResult:
    """What a feed did: events delivered, first and last event time (us), and whether the log was damaged."""

    events: int = 0
    first_utime: int | None = None
    last_utime: int | None = None
    damaged: bool = False


class LogReader:
    """Iterates the events of a log in file order; a damaged tail ends it with a warning and sets `damaged`."""

    def __init__(self, path: str | Path, progress: Callable[[float], None] | None = None) -> None:
        self.path = Path(path)
        self.progress = progress
        self.damaged = False
        if not self.path.is_file():
            raise UserError(f"{self.path}: no such LCM log file")

    def __iter__(self) -> Iterator[LogEvent]:
        try:
            event_log = lcm.EventLog(str(self.path), "r")
        except (OSError, RuntimeError, ValueError) as err:
            raise UserError(f"{self.path}: cannot open LCM log: {err}") from None
        size = max(1, event_log.size())
        count = 0
        try:
            while True:
                try:
                    event = event_log.read_next_event()
                except (OSError, RuntimeError, ValueError) as err:
                    self.damaged = True
                    log.warning("%s: log damaged after %d events (%s); stopping there", self.path, count, err)
                    return
                if event is None:
                    return
                count += 1
                if self.progress is not None and count % 256 == 0:
                    self.progress(min(1.0, event_log.tell() / size))
                yield LogEvent(int(event.timestamp), event.channel, bytes(event.data))
        finally:
            event_log.close()
            if self.progress is not None:
                self.progress(1.0)


def feed_log(path: str | Path, nodes: Iterable[Node], channels: Iterable[str] | None = None,
             start_s: float | None = None, end_s: float | None = None,
             progress: Callable[[float], None] | None = None, record: str | Path | None = None,
             strict: bool = True) -> FeedResult:
    """Deliver the log's events to `nodes` in order on a simulated clock that follows the log's times.

    `channels` keeps only those channels; `start_s`/`end_s` keep events in that window, in seconds after the
    log's first event. Node timers fire at their simulated times between events, what the nodes publish
    reaches the other nodes, and `record` writes the delivered events and the nodes' messages to a new log.
    Times that go backwards in the log are delivered at the current time: the clock never runs back.
    """
    wanted = None if channels is None else set(channels)
    reader = LogReader(path, progress)
    result = FeedResult()
    sim: SimRunner | None = None
    base_utime = None
    for event in reader:
        if base_utime is None:
            base_utime = event.utime
        offset_s = (event.utime - base_utime) / 1e6
        if (wanted is not None and event.channel not in wanted) or (start_s is not None and offset_s < start_s):
            continue
        if end_s is not None and offset_s > end_s:
            break
        if sim is None:
            sim = SimRunner(nodes, start_utime=event.utime, record=record, strict=strict)
            result.first_utime = event.utime
        sim.run_until_us(event.utime)
        sim.publish_raw(event.channel, event.data)
        result.events += 1
        result.last_utime = event.utime
    result.damaged = reader.damaged
    if sim is not None:
        sim.run_until_us(sim.now_us())  # deliver what the last event caused
        sim.close()
    return result
