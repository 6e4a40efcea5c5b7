"""Real transport: OS processes exchanging messages over LCM UDP multicast (ttl=0, a port of the test's own)."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import tool
from lcmtypes import pose_xyt_t, timestamp_t
from mbot.runtime import SimRunner
from mbot.runtime.live import DEFAULT_LCM_URL, resolve_lcm_url
from mbot.testkit.livebus import Listener

ECHO = str(Path(__file__).parent / "procs" / "echo_process.py")


def _ping(listener, utime, channel="PING"):
    msg = timestamp_t()
    msg.utime = utime
    listener.publish(channel, msg)


@pytest.fixture
def echo_process(lcm_url, children):
    return lambda *extra: children.start([sys.executable, ECHO, lcm_url, *extra], stdout=subprocess.PIPE,
                                         stderr=subprocess.STDOUT, text=True)


def test_two_processes_exchange_messages_and_survive_garbage(lcm_url, echo_process):
    proc = echo_process()
    listener = Listener(lcm_url)
    assert listener.spin_until(lambda: listener.on("HEARTBEAT"), 20), "echo process never came up"
    assert listener.spin_until(lambda: listener.on("PONG"), 5, action=lambda: _ping(listener, 11))
    for junk in (b"", b"garbage", pose_xyt_t().encode(), timestamp_t().encode()[:-2]):
        listener.lc.publish("PING", junk)
    answered_12 = lambda: any(pose_xyt_t.decode(d).utime == 12 for d in listener.on("PONG"))  # noqa: E731
    assert listener.spin_until(answered_12, 5, action=lambda: _ping(listener, 12))
    assert proc.poll() is None
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=10)
    assert proc.returncode == 0
    assert "malformed message on PING" in out and "stopped after" in out
    assert "Traceback" not in out


def test_sigint_stops_cleanly(lcm_url, echo_process):
    proc = echo_process()
    listener = Listener(lcm_url)
    assert listener.spin_until(lambda: listener.on("HEARTBEAT"), 20)
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=10)
    assert proc.returncode == 0, out
    assert "stopped after 0 pings" in out


def test_channel_prefix_applies_on_the_wire_only(lcm_url, echo_process):
    proc = echo_process("ROBOT2_")
    listener = Listener(lcm_url)
    assert listener.spin_until(lambda: listener.on("ROBOT2_HEARTBEAT"), 20)
    assert listener.spin_until(lambda: listener.on("ROBOT2_PONG"), 5,
                               action=lambda: _ping(listener, 5, "ROBOT2_PING"))
    _ping(listener, 6, "PING")  # unprefixed: not for this robot
    listener.spin(0.3)
    assert not listener.on("PONG") and not listener.on("HEARTBEAT")
    proc.terminate()
    proc.wait(timeout=10)


def test_simulated_log_replays_through_lcm_logplayer(tmp_path, lcm_url, children):
    from test_runtime_sim import Echo, Ticker

    path = tmp_path / "sim.log"
    with SimRunner([Ticker(0.02), Echo()], record=path) as sim:
        sim.run_for(1.0)
    listener = Listener(lcm_url)
    player = children.start([tool("lcm-logplayer"), f"--lcm-url={lcm_url}", "--speed=4", str(path)])
    listener.spin_until(lambda: player.poll() is not None, 30)
    listener.spin(0.3)
    assert len(listener.on("TICK")) == 50 and len(listener.on("ECHO")) == 50
    assert [pose_xyt_t.decode(d).x for d in listener.on("ECHO")] == [float(k) for k in range(1, 51)]


def test_default_url_is_ttl0_and_environment_overrides(monkeypatch):
    monkeypatch.delenv("LCM_DEFAULT_URL", raising=False)
    assert resolve_lcm_url() == DEFAULT_LCM_URL and "ttl=0" in DEFAULT_LCM_URL
    monkeypatch.setenv("LCM_DEFAULT_URL", "udpm://239.255.76.67:7700?ttl=1")
    assert resolve_lcm_url() == "udpm://239.255.76.67:7700?ttl=1"
    assert resolve_lcm_url("udpm://239.255.76.67:7701?ttl=0").endswith("7701?ttl=0")
