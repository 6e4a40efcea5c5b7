"""The log feeder: logs from lcm.EventLog or the simulated runner pushed through nodes deterministically."""

from __future__ import annotations

import lcm
import pytest

from lcmtypes import pose_xyt_t, timestamp_t
from mbot.errors import UserError
from mbot.runtime import Node, Subscription, Timer, feed_log
from test_runtime_sim import Echo


def _write_log(path, events):
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for utime, channel, data in events:
        log.write_event(utime, channel, data)
    log.close()


def _tick(utime):
    msg = timestamp_t()
    msg.utime = utime
    return msg.encode()


T0 = 1_000_000_000


class Clocked(Node):
    """Records each TICK with the feed clock, and counts a 1 Hz timer."""

    name = "clocked"

    def __init__(self):
        super().__init__()
        self.ticks, self.beats = [], []

    def subscriptions(self):
        return [Subscription("TICK", timestamp_t, lambda m: self.ticks.append((m.utime, self.now_us())))]

    def timers(self):
        return [Timer(1.0, lambda: self.beats.append(self.now_us()))]


def test_events_arrive_in_order_on_the_log_clock_with_timers_between(tmp_path):
    path = tmp_path / "in.log"
    _write_log(path, [(T0 + k * 500_000, "TICK", _tick(k)) for k in range(9)] + [(T0 + 4_100_000, "OTHER", b"x")])
    node = Clocked()
    result = feed_log(path, [node])
    assert [u for u, _ in node.ticks] == list(range(9))
    assert [t for _, t in node.ticks] == [T0 + k * 500_000 for k in range(9)]
    assert node.beats == [T0 + 1_000_000 * k for k in (1, 2, 3, 4)]
    assert result.events == 10 and result.first_utime == T0 and not result.damaged


def test_channel_filter_and_time_window(tmp_path):
    path = tmp_path / "in.log"
    _write_log(path, [(T0 + k * 100_000, "TICK" if k % 2 else "TOCK", _tick(k)) for k in range(50)])
    node = Clocked()
    result = feed_log(path, [node], channels=["TICK"], start_s=1.0, end_s=3.0)
    assert [u for u, _ in node.ticks] == [k for k in range(10, 31) if k % 2]
    assert result.events == 10


def test_times_that_go_backwards_are_delivered_without_turning_the_clock_back(tmp_path):
    path = tmp_path / "in.log"
    _write_log(path, [(T0, "TICK", _tick(0)), (T0 + 200, "TICK", _tick(1)), (T0 + 100, "TICK", _tick(2))])
    node = Clocked()
    feed_log(path, [node])
    assert node.ticks == [(0, T0), (1, T0 + 200), (2, T0 + 200)]


def test_node_output_reaches_other_nodes_and_the_recording(tmp_path):
    src, out = tmp_path / "in.log", tmp_path / "out.log"
    _write_log(src, [(T0 + k * 1000, "TICK", _tick(k)) for k in range(5)])
    echo = Echo()
    echoes = []

    class Sink(Node):
        def subscriptions(self):
            return [Subscription("ECHO", pose_xyt_t, echoes.append)]

    feed_log(src, [echo, Sink()], record=out)
    assert [e.x for e in echoes] == [1.0, 2.0, 3.0, 4.0, 5.0]
    channels = [e.channel for e in lcm.EventLog(str(out), "r")]
    assert channels == ["TICK", "ECHO"] * 5


def test_feeding_twice_gives_identical_results(tmp_path):
    src = tmp_path / "in.log"
    _write_log(src, [(T0 + k * 37_000, "TICK", _tick(k)) for k in range(200)])
    for name in ("a.log", "b.log"):
        feed_log(src, [Echo(), Clocked()], record=tmp_path / name)
    assert (tmp_path / "a.log").read_bytes() == (tmp_path / "b.log").read_bytes()


def test_truncated_log_delivers_what_it_holds(tmp_path):
    path = tmp_path / "in.log"
    _write_log(path, [(T0 + k * 1000, "TICK", _tick(k)) for k in range(100)])
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 7])
    node = Clocked()
    feed_log(path, [node])
    assert [u for u, _ in node.ticks] == list(range(99))


def test_corrupt_event_in_the_middle_costs_only_the_events_it_damaged(tmp_path, caplog):
    path = tmp_path / "in.log"
    _write_log(path, [(T0 + k * 1000, "TICK", _tick(k)) for k in range(100)])
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle:middle + 40] = b"\xee" * 40
    path.write_bytes(bytes(data))
    node = Clocked()
    result = feed_log(path, [node])
    got = [u for u, _ in node.ticks]
    assert 96 <= len(got) < 100 and got == sorted(got) and got[:40] == list(range(40)) and got[-1] == 99
    assert result.damaged and "log damaged" in caplog.text


def test_missing_or_foreign_file_is_a_one_line_error(tmp_path):
    with pytest.raises(UserError, match="no such LCM log"):
        feed_log(tmp_path / "absent.log", [])
    (tmp_path / "text.log").write_text("this is not an LCM log\n" * 10)
    result = feed_log(tmp_path / "text.log", [Clocked()])
    assert result.events == 0
