"""Every file the stack reads, damaged in every way `fuzzing.file_variants` knows: each reader either gives
back something sound or raises a UserError of one line naming the file; nothing else escapes."""

from __future__ import annotations

import subprocess
import sys

import pytest

from conftest import REPO, subprocess_env
from mbot.stack import launch
from mbot.errors import UserError
from mbot.maps.mapfile import read_map
from mbot.runtime.logfeed import LogEvent, LogReader
from mbot.testkit import file_fuzz
from mbot.testkit.fuzzing import file_variants

FILE_CASES = 150   # random variants per file, after the truncations at every few bytes


def mostly_refused(counts: file_fuzz.Counts, share: int = 2) -> bool:
    """More than 1/`share` of the variants read were refused (the rest read back sound)."""
    return counts["refused"] > counts["variants"] // share


def test_map_files(tmp_path):
    assert all(mostly_refused(c) for c in file_fuzz.map_files(tmp_path, FILE_CASES))


def test_ros_map_yaml_and_pgm_files(tmp_path):
    """The YAML damaged beside a sound image, then the image (P5, 16-bit P5 and P2) beside a sound YAML."""
    yaml, *images = file_fuzz.ros_map_files(tmp_path, FILE_CASES)
    assert mostly_refused(yaml) and len(images) == 3 and all(mostly_refused(c, 4) for c in images)


@pytest.mark.parametrize("header", ["0 0 20000 20000 0.05", "0 0 99999999999 1 0.05", "0 0 -3 2 0.05",
                                    "0 0 2 2 1e-300", "1e308 0 2 2 0.05"])
def test_huge_or_impossible_map_headers_are_refused_at_once(tmp_path, header):
    path = tmp_path / "huge.map"
    path.write_text(header + "\n0 0\n0 0\n")
    with pytest.raises(UserError, match=r"huge.map:\d+: "):
        read_map(path)


def test_calibration_files(tmp_path):
    assert all(mostly_refused(c) for c in file_fuzz.calibration_files(tmp_path, FILE_CASES))


def test_slam_autosave_files(tmp_path):
    pose, grid = file_fuzz.slam_autosave_files(tmp_path, FILE_CASES)
    assert mostly_refused(pose) and mostly_refused(grid)


def test_astar_test_poses_files(tmp_path):
    assert all(mostly_refused(c) for c in file_fuzz.astar_test_poses_files(tmp_path, FILE_CASES))


def test_launch_ports_files(tmp_path, monkeypatch):
    """The simulator's ports file, read by `mbot launch` while it appears: junk is waited out, then refused."""
    monkeypatch.setattr(launch, "PORTS_TIMEOUT_S", 0.02)
    path = tmp_path / "ports.json"
    stop = launch.threading.Event()
    with subprocess.Popen(["sleep", "30"]) as sim:
        try:
            good = b'{"board": "/dev/pts/7", "lidar": "/dev/pts/8"}\n'
            variants = [b'[1, 2]', b'42', b'"board"', b'{"board": 1, "lidar": null}', b'{"board": ""}',
                        *list(file_variants(good, 6, 20))[::3]]   # each refusal waits out the timeout
            for data in variants:
                path.write_bytes(data)
                try:
                    ports = launch._wait_for_ports(path, sim, stop)
                except UserError as err:
                    assert "did not announce its ports" in str(err)
                    continue
                assert isinstance(ports["board"], str) and isinstance(ports["lidar"], str) and ports["board"]
        finally:
            sim.kill()


# ---- LCM logs

def test_lcm_logs_read_every_sound_event_and_step_over_damage(tmp_path):
    good_path = tmp_path / "good.log"
    events = file_fuzz.write_small_log(good_path)
    reader = LogReader(good_path)
    assert [(e.utime, e.channel, e.data) for e in reader] == events and not reader.damaged
    bad = tmp_path / "bad.log"
    recovered = 0
    for data in file_variants(good_path.read_bytes(), 7, FILE_CASES):
        bad.write_bytes(data)
        reader = LogReader(bad)
        got = list(reader)
        assert all(isinstance(e, LogEvent) and isinstance(e.channel, str) and isinstance(e.data, bytes) for e in got)
        recovered += len(set((e.utime, e.channel, e.data) for e in got) & set(events))
    assert recovered > 0.8 * len(events) * FILE_CASES  # damage costs the events it touches, not the rest


def test_an_lcm_log_damaged_in_the_middle_loses_only_the_damaged_event(tmp_path):
    path = tmp_path / "mid.log"
    events = file_fuzz.write_small_log(path)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    data[len(data) // 3:len(data) // 3 + 10] = b""
    path.write_bytes(bytes(data))
    reader = LogReader(path)
    got = [(e.utime, e.channel, e.data) for e in reader]
    assert len(got) >= len(events) - 3 and got[-1] == events[-1] and reader.damaged and reader.damaged_places == 2


def test_lcm_log_commands_on_damaged_empty_and_foreign_files(tmp_path):
    """`mbot slam --log` and `mbot logplayer` as real processes: a damaged log still replays (with a
    warning), an empty or foreign file is one line and status 2."""
    source = REPO / "logs" / "stationary_convex_10mx10m_5cm.log"
    damaged = tmp_path / "damaged.log"
    data = bytearray(source.read_bytes()[:150_000])
    for k in range(3):
        data[50_000 * k + 1234] ^= 0x5A
    damaged.write_bytes(bytes(data))
    (tmp_path / "empty.log").write_bytes(b"")
    (tmp_path / "foreign.log").write_text("this is not an LCM log\n" * 50)

    def mbot(*args):
        return subprocess.run([sys.executable, "-m", "mbot.cli", *args], cwd=tmp_path, capture_output=True,
                              text=True, timeout=120, env=subprocess_env())

    done = mbot("slam", "--log", str(damaged), "--no-progress", "--out", str(tmp_path / "out"), "-q")
    assert done.returncode == 0 and "Traceback" not in done.stderr and "log damaged" in done.stderr
    assert (tmp_path / "out" / "slam.map").is_file()
    for name in ("empty.log", "foreign.log"):
        for command in (("slam", "--log", name, "--no-progress"), ("logplayer", name)):
            result = mbot(*command, "-q")
            lines = result.stderr.strip().splitlines()
            assert result.returncode == 2 and len(lines) == 1 and name in lines[0] and "error" in lines[0], result
