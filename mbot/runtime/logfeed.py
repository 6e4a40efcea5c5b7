"""Push an LCM event log through nodes as fast as the CPU allows, deterministically."""

from __future__ import annotations

import logging
import mmap
import os
import struct
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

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


# An event of an LCM log (https://lcm-proj.github.io/lcm/content/log-file-format.html): a 28-byte header
# (sync word, event number, timestamp in us, channel length, data length; big-endian), the channel, the data.
_SYNC = b"\xed\xa1\xda\x01"
_HEADER = struct.Struct(">4sqqII")
_MAX_CHANNEL_BYTES = 256   # LCM allows 63; anything much longer is a corrupt header


class LogReader:
    """Iterates the events of an LCM log in file order, stepping over damage.

    An event counts only when its header is sound and the next event (or the end of the file) begins right
    after it; anything else (a corrupt event, a truncated tail, junk between events) is skipped up to the
    next sync word. `damaged` is then set, `skipped_bytes` and `damaged_places` say how much, and one
    warning is logged when the iteration ends (unless no event was found: a file of junk yields none).
    """

    def __init__(self, path: str | Path, progress: Callable[[float], None] | None = None) -> None:
        self.path = Path(path)
        self.progress = progress
        self.damaged = False
        self.skipped_bytes = 0
        self.damaged_places = 0
        if not self.path.is_file():
            raise UserError(f"{self.path}: no such LCM log file")

    def __iter__(self) -> Iterator[LogEvent]:
        try:
            with open(self.path, "rb") as f:
                size = os.fstat(f.fileno()).st_size
                data = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) if size else b""
        except (OSError, ValueError) as err:
            raise UserError(f"{self.path}: cannot open LCM log: {err}") from None
        count = pos = 0
        in_damage = False
        try:
            while pos < size:
                start = data.find(_SYNC, pos)
                event = None if start < 0 else _event_at(data, start, size)
                if event is None or start > pos:        # bytes that belong to no event
                    skip_to = size if start < 0 else start if event is not None else start + 1
                    self.skipped_bytes += skip_to - pos
                    self.damaged_places += not in_damage
                    self.damaged = in_damage = True
                    pos = skip_to
                    if event is None:
                        continue
                count += 1
                in_damage = False
                if self.progress is not None and count % 256 == 0:
                    self.progress(min(1.0, start / size))
                yield event[0]
                pos = event[1]
        finally:
            if isinstance(data, mmap.mmap):
                data.close()
            if self.damaged and count:  # a file with no event at all is for the caller to report
                log.warning("%s: log damaged: skipped %d bytes in %d places (%d events read)", self.path,
                            self.skipped_bytes, self.damaged_places, count)
            if self.progress is not None:
                self.progress(1.0)


def _event_at(data, start: int, size: int) -> tuple[LogEvent, int] | None:
    """The event whose header begins at `start` and the offset after it, or None when it is not sound."""
    body = start + _HEADER.size
    if body > size:
        return None
    _sync, _number, utime, channel_len, data_len = _HEADER.unpack_from(data, start)
    end = body + channel_len + data_len
    if not 0 < channel_len <= _MAX_CHANNEL_BYTES or end > size:
        return None
    if end < size and data[end:end + len(_SYNC)] != _SYNC:
        return None     # its lengths are wrong: what follows is not the next event
    try:
        channel = bytes(data[body:body + channel_len]).decode("utf-8")
    except UnicodeDecodeError:
        return None
    return LogEvent(utime, channel, bytes(data[body + channel_len:end])), end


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
