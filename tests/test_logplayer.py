"""`mbot logplayer`: pacing, filters, start, loop, pause and step on a simulated clock; then against lcm-logplayer
on real LCM, and keyboard control through a real pseudo-terminal."""

from __future__ import annotations

import os
import pty
import subprocess
import sys
import termios
import time

import lcm
import pytest

from conftest import subprocess_env, tool
from lcmtypes import timestamp_t
from mbot.errors import UserError
from mbot.tools.logplayer import KeySource, PlaybackParams, Player
from mbot.testkit.livebus import Listener

T0 = 1_700_000_000_000_000


def _stamp(k: int) -> bytes:
    msg = timestamp_t()
    msg.utime = k
    return msg.encode()


def write_log(path, events):
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for utime, channel, data in events:
        log.write_event(utime, channel, data)
    log.close()
    return path


class SimClock:
    def __init__(self):
        self.t = 50.0

    def __call__(self):
        return self.t


class ScriptedKeys(KeySource):
    """Keys typed at given clock times; waiting moves the simulated clock on instead of sleeping."""

    def __init__(self, clock, script=()):
        self.clock, self.script = clock, sorted(script)

    def wait(self, timeout_s):
        if self.script and self.script[0][0] <= self.clock.t + timeout_s:
            at, key = self.script.pop(0)
            self.clock.t = max(self.clock.t, at)
            return key
        self.clock.t += timeout_s
        return None


def play(path, clock=None, script=(), **params):
    clock = clock or SimClock()
    sent = []
    player = Player(str(path), PlaybackParams(**params), lambda ch, data: sent.append((clock.t - 50.0, ch, data)),
                    ScriptedKeys(clock, [(50.0 + t, k) for t, k in script]), clock=clock)
    return player.run(), sent


@pytest.fixture
def log3(tmp_path):
    """Three channels every 0.5 s for 2 s."""
    return write_log(tmp_path / "three.log", [(T0 + k * 500_000, ch, _stamp(k)) for k in range(5)
                                              for ch in ("SLAM_POSE", "LIDAR", "SLAM_POSE_EXTRA")])


def test_events_go_out_at_their_log_times_divided_by_speed(log3):
    result, sent = play(log3, speed=2.0)
    assert result.published == 15 and result.passes == 1 and not result.quit
    assert [round(t, 6) for t, _ch, _d in sent[::3]] == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert [ch for _t, ch, _d in sent[:3]] == ["SLAM_POSE", "LIDAR", "SLAM_POSE_EXTRA"]


def test_filters_match_whole_channel_names_and_keep_the_timing(log3):
    _, sent = play(log3, include="SLAM_POSE")
    assert {ch for _t, ch, _d in sent} == {"SLAM_POSE"}
    _, sent = play(log3, include="SLAM_.*", exclude=".*EXTRA")
    assert {ch for _t, ch, _d in sent} == {"SLAM_POSE"}
    _, sent = play(log3, include="LIDAR|SLAM_POSE_EXTRA", exclude="LIDAR")
    assert [(round(t, 6), ch) for t, ch, _d in sent] == [(0.5 * k, "SLAM_POSE_EXTRA") for k in range(5)]


def test_start_offset_skips_the_beginning_and_plays_on_from_that_log_time(log3):
    _, sent = play(log3, start_s=1.2, include="LIDAR")
    assert [(round(t, 6), timestamp_t.decode(d).utime) for t, _ch, d in sent] == [(0.3, 3), (0.8, 4)]


def test_loop_replays_until_quit(log3):
    result, sent = play(log3, loop=True, include="LIDAR", script=[(6.6, "q")])
    assert result.quit and result.passes == 4
    assert [timestamp_t.decode(d).utime for _t, _ch, d in sent] == [0, 1, 2, 3, 4] * 3 + [0, 1]


def test_pause_holds_playback_and_resume_keeps_the_delays(log3):
    _, sent = play(log3, include="LIDAR", script=[(0.6, " "), (10.6, " ")])
    assert [round(t, 6) for t, _ch, _d in sent] == [0.0, 0.5, 11.0, 11.5, 12.0]


def test_step_sends_one_event_per_key_while_paused(log3):
    result, sent = play(log3, paused=True, include="LIDAR", script=[(1.0, "s"), (2.0, "s"), (3.0, "q")])
    assert result.quit and [(round(t, 6), timestamp_t.decode(d).utime) for t, _ch, d in sent] == [(1.0, 0), (2.0, 1)]
    _, sent = play(log3, include="LIDAR", script=[(0.7, "s"), (3.0, "s"), (4.0, " ")])
    assert [round(t, 6) for t, _ch, _d in sent] == [0.0, 0.5, 3.0, 4.5, 5.0]  # 's' while playing pauses first


def test_bad_inputs_are_one_line_user_errors(tmp_path, log3):
    junk = tmp_path / "junk.log"
    junk.write_bytes(b"not a log at all\n" * 10)
    for path, params, words in [(tmp_path / "missing.log", {}, "no such LCM log"),
                                (junk, {}, "no LCM events"),
                                (log3, {"start_s": 5.0}, "past the end"),
                                (log3, {"include": "ODOMETRY"}, "its channels: LIDAR, SLAM_POSE, SLAM_POSE_EXTRA"),
                                (log3, {"exclude": "("}, "not a valid regular expression")]:
        with pytest.raises(UserError, match=words) as err:
            play(path, **params)
        assert "\n" not in str(err.value)


def _logplayer_cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "mbot.cli", "logplayer", *args], capture_output=True, text=True,
                          env=subprocess_env(), timeout=60, **kw)


def test_cli_errors_exit_2_with_one_line(tmp_path, lcm_url):
    for args in ([str(tmp_path / "none.log")], [str(tmp_path), "--speed", "0"], [str(tmp_path), "--start", "-1"]):
        done = _logplayer_cli(*args, "--lcm-url", lcm_url)
        assert done.returncode == 2 and done.stderr.strip().count("\n") == 0, done.stderr


# --- real LCM ---

def _receive_from(children, command, lcm_url):
    """What a real subscriber receives while `command` replays: (channel, payload, arrival s) in order."""
    listener = Listener(lcm_url)
    arrivals = []
    listener.lc.subscribe(".*", lambda ch, data: arrivals.append(time.monotonic()))
    proc = children.start(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    listener.spin_until(lambda: proc.poll() is not None, 60)
    listener.spin(0.3)  # the last datagrams
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    return [(ch, data, t) for (ch, data), t in zip(listener.received, arrivals)]


def test_same_result_as_lcm_logplayer(tmp_path, lcm_url, children):
    # 40 ms apart on three channels, with one long pause after event 12 (0.6 s of log time)
    events = []
    for k in range(24):
        utime = T0 + k * 40_000 + (600_000 if k > 12 else 0)
        events += [(utime, ch, _stamp(k) + bytes([k]) * k) for ch in ("SLAM_POSE", "LIDAR", "ODOMETRY")]
    path = write_log(tmp_path / "course.log", events)
    options = ["--speed", "2", "--regexp", "SLAM_.*|LIDAR"]
    theirs = _receive_from(children, [tool("lcm-logplayer"), *options, "--lcm-url", lcm_url, str(path)], lcm_url)
    ours = _receive_from(children, [sys.executable, "-m", "mbot.cli", "logplayer", *options, "--lcm-url", lcm_url,
                                    str(path)], lcm_url)
    assert [(ch, data) for ch, data, _t in ours] == [(ch, data) for ch, data, _t in theirs]
    assert len(ours) == 48 and {ch for ch, _d, _t in ours} == {"SLAM_POSE", "LIDAR"}
    for received in (ours, theirs):  # the long pause shows, at speed 2, as the longest gap in both
        gaps = [b[2] - a[2] for a, b in zip(received, received[1:])]
        assert gaps.index(max(gaps)) == 25  # between event 12's and event 13's messages


def test_keyboard_pause_step_quit_through_a_terminal(tmp_path, lcm_url, children):
    path = write_log(tmp_path / "steps.log", [(T0 + k * 100_000, "TICK", _stamp(k)) for k in range(50)])
    controller, terminal = pty.openpty()
    before = termios.tcgetattr(terminal)
    listener = Listener(lcm_url)
    proc = children.mbot("logplayer", "--paused", "--lcm-url", lcm_url, str(path), stdin=terminal,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    assert "space pauses" in proc.stderr.readline()  # the keyboard is live from here on
    for count in (1, 2, 3):
        os.write(controller, b"s")
        assert listener.spin_until(lambda: len(listener.received) >= count, 20)
    listener.spin(0.5)
    assert [timestamp_t.decode(d).utime for _ch, d in listener.received] == [0, 1, 2]  # paused between steps
    os.write(controller, b"q")
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    assert "published 3 events" in err and "(quit)" in err
    assert termios.tcgetattr(terminal) == before  # the terminal is left as it was found
    os.close(controller)
    os.close(terminal)
