"""The simulated runner: deterministic timing, wire-exact messages, malformed input counted, logs recorded."""

from __future__ import annotations

import logging
import math
import struct

import lcm
import pytest

from lcmtypes import mbot_motor_command_t, pose_xyt_t, timestamp_t
from mbot.messages import MessageError
from mbot.runtime import Node, SimRunner, Subscription, Timer
from mbot.runtime.sim import DEFAULT_START_UTIME


class Ticker(Node):
    """Publishes a timestamp on TICK every period."""

    name = "ticker"

    def __init__(self, period_s=0.1, channel="TICK"):
        super().__init__()
        self.period_s, self.channel = period_s, channel

    def timers(self):
        return [Timer(self.period_s, self.tick)]

    def tick(self):
        msg = timestamp_t()
        msg.utime = self.now_us()
        self.publish(self.channel, msg)


class Echo(Node):
    """Answers every TICK with a pose on ECHO whose x counts the ticks seen."""

    name = "echo"

    def __init__(self):
        super().__init__()
        self.seen = []

    def subscriptions(self):
        return [Subscription("TICK", timestamp_t, self.on_tick)]

    def on_tick(self, msg):
        self.seen.append((msg.utime, self.now_us()))
        out = pose_xyt_t()
        out.utime, out.x = msg.utime, float(len(self.seen))
        self.publish("ECHO", out)


class Driver(Node):
    """Takes motor commands; refuses negative speeds as malformed content."""

    name = "driver"

    def __init__(self):
        super().__init__()
        self.commands = []

    def subscriptions(self):
        return [Subscription("CMD", mbot_motor_command_t, self.on_command)]

    def on_command(self, msg):
        if msg.trans_v < 0:
            raise MessageError("negative speed")
        self.commands.append(msg.trans_v)


def _command(v):
    msg = mbot_motor_command_t()
    msg.trans_v = v
    return msg


def test_timers_fire_at_their_simulated_times_and_messages_arrive_decoded():
    echo = Echo()
    with SimRunner([Ticker(0.1), echo]) as sim:
        echoes = sim.collect("ECHO", pose_xyt_t)
        sim.run_for(1.0)
    ticks = [t for t, _ in echo.seen]
    assert ticks == [DEFAULT_START_UTIME + 100_000 * k for k in range(1, 11)]
    assert all(sent == received for sent, received in echo.seen)  # zero latency: same simulated time
    assert [e.x for e in echoes] == [float(k) for k in range(1, 11)]
    assert sim.now_us() == DEFAULT_START_UTIME + 1_000_000


def test_each_subscriber_gets_its_own_decoded_copy():
    a, b = Echo(), Echo()
    with SimRunner([a, b]) as sim:
        sent = timestamp_t()
        sent.utime = 7
        sim.publish("TICK", sent)
        sim.run_for(0.001)
    assert [u for u, _ in a.seen] == [7] and [u for u, _ in b.seen] == [7]


def test_latency_delays_delivery():
    echo = Echo()
    with SimRunner([Ticker(0.1), echo], latency_us=2500) as sim:
        sim.run_for(0.35)
    assert [(received - sent) for sent, received in echo.seen] == [2500, 2500, 2500]


def test_a_removed_node_is_gone_at_once_without_stop_and_the_rest_runs_on():
    """As a process killed by SIGKILL: no more timers, no more messages, no `stop`; removed by an event of the
    running loop, every other node's events are kept."""
    echo, ticker = Echo(), Ticker(0.1)
    stopped = []
    echo.stop = lambda: stopped.append("echo")
    with SimRunner([ticker, echo]) as sim:
        echoes = sim.collect("ECHO", pose_xyt_t)
        sim.call_at(DEFAULT_START_UTIME + 350_000, lambda: sim.remove(echo))
        sim.run_for(1.0)
        assert len(echo.seen) == 3 and len(echoes) == 3 and stopped == []
        assert echo not in sim.nodes and not sim.dispatcher.subscribed("TICK")
        late = Echo()
        sim.add(late)                 # a new process in its place
        sim.run_for(0.5)
    assert len(late.seen) == 5 and len(echoes) == 8 and stopped == []


def test_call_at_fires_once_and_filters_change_or_withhold_messages_at_the_sender():
    echo, calls = Echo(), []
    with SimRunner([Ticker(0.1), echo]) as sim:
        echoes = sim.collect("ECHO", pose_xyt_t)
        sim.call_at(DEFAULT_START_UTIME + 250_000, lambda: calls.append(sim.now_us()))
        sim.add_filter(lambda channel, data, now: None if channel == "TICK" and now <= DEFAULT_START_UTIME + 300_000
                       else data)

        def double_x(channel, data, now):
            if channel != "ECHO":
                return data
            msg = pose_xyt_t.decode(data)
            msg.x *= 2
            return msg.encode()

        sim.add_filter(double_x)
        sim.run_for(1.0)
        assert sim.pending >= 1       # the ticker's next tick
    assert calls == [DEFAULT_START_UTIME + 250_000]
    assert len(echo.seen) == 7 and sim.withheld == {"TICK": 3}
    assert [e.x for e in echoes] == [2.0 * k for k in range(1, 8)]


def test_timer_order_is_deterministic_for_equal_times():
    order = []

    class Named(Node):
        def __init__(self, label):
            super().__init__()
            self.label = label

        def timers(self):
            return [Timer(0.05, lambda: order.append(self.label))]

    with SimRunner([Named("a"), Named("b"), Named("c")]) as sim:
        sim.run_for(0.1)
    assert order == ["a", "b", "c", "a", "b", "c"]


@pytest.mark.parametrize("payload", [
    b"",
    b"\x00" * 3,
    b"garbage that is no message at all",
    pose_xyt_t().encode(),                      # wrong fingerprint
    _command(0.5).encode()[:-3],                # truncated
    _command(float("nan")).encode(),            # NaN where a number is needed
    _command(float("inf")).encode(),
])
def test_malformed_messages_are_counted_and_the_node_keeps_working(payload):
    driver = Driver()
    with SimRunner([driver]) as sim:
        sim.publish_raw("CMD", payload)
        sim.publish("CMD", _command(0.25))
        sim.run_for(0.01)
    assert driver.commands == [0.25]
    stats = sim.dispatcher.stats["CMD"]
    assert (stats.malformed, stats.received) == (1, 1)


def test_message_error_from_a_handler_counts_as_malformed():
    driver = Driver()
    with SimRunner([driver]) as sim:
        sim.publish("CMD", _command(-1.0))
        sim.publish("CMD", _command(1.0))
        sim.run_for(0.01)
    assert driver.commands == [1.0]
    assert sim.dispatcher.stats["CMD"].malformed == 1


def test_malformed_messages_are_logged_at_most_once_per_channel_every_five_seconds(caplog):
    driver = Driver()
    caplog.set_level(logging.WARNING, logger="mbot.runtime")
    with SimRunner([driver]) as sim:
        for _ in range(100):  # 100 bad messages in 1 s: one line
            sim.publish_raw("CMD", b"junk")
            sim.run_for(0.01)
        sim.run_for(5.0)
        sim.publish_raw("CMD", b"junk")  # 6 s later: a second line
        sim.run_for(0.01)
    lines = [r for r in caplog.records if "malformed message on CMD" in r.getMessage()]
    assert len(lines) == 2
    assert "101 so far" in lines[1].getMessage()
    assert sim.dispatcher.stats["CMD"].malformed == 101


def test_a_bug_in_a_handler_is_raised_in_strict_mode_and_counted_otherwise():
    class Buggy(Node):
        def subscriptions(self):
            return [Subscription("CMD", mbot_motor_command_t, lambda m: 1 / 0)]

    with SimRunner([Buggy()], strict=True) as sim:
        sim.publish("CMD", _command(1.0))
        with pytest.raises(ZeroDivisionError):
            sim.run_for(0.01)
    with SimRunner([Buggy()], strict=False) as sim:
        for _ in range(3):
            sim.publish("CMD", _command(1.0))
        sim.run_for(0.01)
    assert sim.dispatcher.stats["CMD"].handler_errors == 3


def test_recorded_log_has_simulated_utimes_channels_and_counts(tmp_path):
    path = tmp_path / "sim.log"
    with SimRunner([Ticker(0.1), Echo()], record=path) as sim:
        sim.run_for(2.0)
    events = list(lcm.EventLog(str(path), "r"))
    channels = [e.channel for e in events]
    assert channels.count("TICK") == 20 and channels.count("ECHO") == 20
    ticks = [e for e in events if e.channel == "TICK"]
    assert [e.timestamp for e in ticks] == [DEFAULT_START_UTIME + 100_000 * k for k in range(1, 21)]
    assert timestamp_t.decode(ticks[3].data).utime == ticks[3].timestamp


def test_two_identical_runs_record_identical_logs(tmp_path):
    for name in ("a.log", "b.log"):
        with SimRunner([Ticker(0.03), Echo(), Ticker(0.07, "OTHER")], record=tmp_path / name,
                       drop_probability=0.3, seed=5) as sim:
            sim.run_for(3.0)
    assert (tmp_path / "a.log").read_bytes() == (tmp_path / "b.log").read_bytes()


def test_lossy_bus_drops_about_the_asked_fraction_on_the_asked_channels():
    echo = Echo()
    with SimRunner([Ticker(0.001), echo], drop_probability=0.1, drop_channels=["TICK"], seed=1) as sim:
        echoes = sim.collect("ECHO", pose_xyt_t)
        sim.run_for(10.0)
    delivered = len(echo.seen)
    assert sim.published["TICK"] == 10_000
    assert delivered + sim.dropped["TICK"] == 10_000
    assert 0.08 < sim.dropped["TICK"] / 10_000 < 0.12
    assert len(echoes) == delivered  # ECHO is not on the lossy list


def test_run_while_stops_when_the_condition_fails():
    echo = Echo()
    with SimRunner([Ticker(0.1), echo]) as sim:
        assert sim.run_while(lambda: len(echo.seen) < 5, max_seconds=10)
        assert len(echo.seen) == 5
        assert not sim.run_while(lambda: True, max_seconds=1)


def test_nodes_added_while_running_start_their_timers_then():
    with SimRunner() as sim:
        sim.run_for(1.0)
        echo = sim.add(Echo())
        sim.add(Ticker(0.5))
        sim.run_for(1.0)
    assert [u - DEFAULT_START_UTIME for u, _ in echo.seen] == [1_500_000, 2_000_000]


def test_nonfinite_check_covers_nested_structs_and_fixed_arrays():
    from lcmtypes import mbot_imu_t, robot_path_t
    from mbot.runtime.validate import first_nonfinite_field

    imu = mbot_imu_t()
    assert first_nonfinite_field(imu) is None
    imu.gyro = [0.0, math.nan, 0.0]
    assert first_nonfinite_field(imu) == "gyro[1]"
    path = robot_path_t()
    path.path = [pose_xyt_t(), pose_xyt_t()]
    path.path_length = 2
    path.path[1].theta = math.inf
    assert first_nonfinite_field(path) == "path[1].theta"


def test_nonfinite_check_of_particles_and_sums_that_overflow():
    import numpy as np

    from lcmtypes import particles_t
    from mbot.messages import particles_to_msg
    from mbot.runtime.validate import first_nonfinite_field

    msg = particles_t.decode(particles_to_msg(np.zeros((50, 3)), np.full(50, 1e308), 1).encode())
    assert first_nonfinite_field(msg) is None  # the weights' sum overflows, yet every weight is finite
    msg.particles[31].parent_pose.y = math.nan
    assert first_nonfinite_field(msg) == "particles[31].parent_pose.y"


def test_huge_declared_length_is_refused_without_allocating():
    from lcmtypes import lidar_t
    data = lidar_t._get_packed_fingerprint() + struct.pack(">qi", 0, 2**31 - 1) + b"\x00" * 16

    class Scans(Node):
        def subscriptions(self):
            return [Subscription("LIDAR", lidar_t, lambda m: None)]

    with SimRunner([Scans()]) as sim:
        sim.publish_raw("LIDAR", data)
        sim.run_for(0.01)
    assert sim.dispatcher.stats["LIDAR"].malformed == 1
