"""Every file the stack reads, damaged in every way `fuzzing.file_variants` knows: each reader either gives
back something sound or raises a UserError of one line naming the file; nothing else escapes."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import lcm
import numpy as np
import pytest

from conftest import REPO, subprocess_env
from fuzzing import file_variants
from mbot.stack import launch
from mbot.errors import UserError
from mbot.robot.firmware.calibration import OdometryCalibration, RobotCalibration
from mbot.geometry import Pose
from mbot.grid import MAX_METERS_PER_CELL, MIN_METERS_PER_CELL, OccupancyGrid
from mbot.maps.mapfile import read_map, write_map
from mbot.maps.load import load_map
from mbot.maps.rosmap import write_ros_map
from mbot.runtime.logfeed import LogEvent, LogReader
from planner.astar_test import read_poses
from slam import autosave

FILE_CASES = 150   # random variants per file, after the truncations at every few bytes


def small_grid() -> OccupancyGrid:
    cells = np.array([[-100, -100, 0, 5], [100, 0, -7, 127], [-128, 3, 3, 0]], np.int8)
    return OccupancyGrid(cells, -0.25, 1.5, 0.05)


def check_reader(path: Path, good: bytes, read, sound, seed: int) -> dict[str, int]:
    """Write each variant of `good` to `path` and read it: `sound(result)` must hold, or a one-line
    UserError naming the file must be raised. Returns how many variants were read and refused."""
    counts = {"variants": 0, "refused": 0}
    for data in file_variants(good, seed, FILE_CASES):
        path.write_bytes(data)
        counts["variants"] += 1
        try:
            result = read(path)
        except UserError as err:
            counts["refused"] += 1
            message = str(err)
            assert "\n" not in message and str(path.with_suffix("")) in message, message
            continue
        assert sound(result), (data, result)
    return counts


def test_map_files(tmp_path):
    good = tmp_path / "good.map"
    write_map(small_grid(), good)

    def sound(grid):
        return (grid.cells.dtype == np.int8 and grid.cells.ndim == 2 and math.isfinite(grid.origin_x_m)
                and math.isfinite(grid.origin_y_m)
                and MIN_METERS_PER_CELL <= grid.meters_per_cell <= MAX_METERS_PER_CELL)

    counts = check_reader(tmp_path / "bad.map", good.read_bytes(), read_map, sound, seed=1)
    assert counts["refused"] > counts["variants"] // 2


def test_ros_map_yaml_and_pgm_files(tmp_path):
    """The YAML damaged beside a sound image, then the image (P5, 16-bit P5 and P2) beside a sound YAML."""
    good = tmp_path / "good.yaml"
    write_ros_map(small_grid(), good)
    text = good.read_text().replace("good.pgm", "bad.pgm")
    (tmp_path / "bad.pgm").write_bytes((tmp_path / "good.pgm").read_bytes())

    def sound(grid):
        return grid.cells.dtype == np.int8 and grid.cells.shape[0] >= 1 and grid.meters_per_cell == 0.05

    def sound_yaml(grid):
        return grid.cells.dtype == np.int8 and MIN_METERS_PER_CELL <= grid.meters_per_cell <= MAX_METERS_PER_CELL

    counts = check_reader(tmp_path / "bad.yaml", text.encode(), load_map, sound_yaml, seed=2)
    assert counts["refused"] > counts["variants"] // 2
    (tmp_path / "bad.yaml").write_text(text)
    wide = b"P5\n4 3\n65535\n" + (np.arange(12) * 5000).astype(">u2").tobytes()
    plain = b"P2\n# plain\n4 3\n255\n" + b" ".join(b"%d" % v for v in range(0, 240, 20)) + b"\n"
    for seed, image in enumerate([(tmp_path / "good.pgm").read_bytes(), wide, plain], start=3):
        counts = check_reader(tmp_path / "bad.pgm", image, lambda p: load_map(p.with_suffix(".yaml")), sound, seed)
        assert counts["refused"] > counts["variants"] // 4


@pytest.mark.parametrize("header", ["0 0 20000 20000 0.05", "0 0 99999999999 1 0.05", "0 0 -3 2 0.05",
                                    "0 0 2 2 1e-300", "1e308 0 2 2 0.05"])
def test_huge_or_impossible_map_headers_are_refused_at_once(tmp_path, header):
    path = tmp_path / "huge.map"
    path.write_text(header + "\n0 0\n0 0\n")
    with pytest.raises(UserError, match=r"huge.map:\d+: "):
        read_map(path)


def test_calibration_files(tmp_path):
    good = RobotCalibration(odometry=OdometryCalibration(1.01, 0.99, 0.16)).to_json({"duty": [0.1, 0.2]}).encode()

    def sound(cal):
        wheels = (cal.motors.left, cal.motors.right)
        return all(w.slope_duty_per_mps > 0 and 0 <= w.intercept_duty < 1 for w in wheels)

    counts = check_reader(tmp_path / "bad.json", good, RobotCalibration.load, sound, seed=2)
    assert counts["refused"] > counts["variants"] // 2


def test_slam_autosave_files(tmp_path):
    prefix = tmp_path / "state"
    autosave.save(prefix, small_grid(), Pose(1.0, 2.0, 0.5, 10), Pose(0.1, 0.2, 0.3, 10))
    map_path, pose_path = autosave.paths(prefix)
    good_map, good_pose = map_path.read_bytes(), pose_path.read_bytes()

    def sound(state):
        return state.pose.is_finite() and state.odometry.is_finite() and state.grid.cells.dtype == np.int8

    counts = check_reader(pose_path, good_pose, lambda _: autosave.load(prefix), sound, seed=3)
    pose_path.write_bytes(good_pose)
    counts_map = check_reader(map_path, good_map, lambda _: autosave.load(prefix), sound, seed=4)
    assert counts["refused"] > counts["variants"] // 2 and counts_map["refused"] > counts_map["variants"] // 2


def test_astar_test_poses_files(tmp_path):
    good = b"3\n0.5 0.5 2.0 1.0 1\n-1 -1 3 3 0\n0 0 0.1 0.1 1\n"

    def sound(pairs):
        return all(p.start.is_finite() and p.goal.is_finite() for p in pairs)

    counts = check_reader(tmp_path / "bad_poses.txt", good, read_poses, sound, seed=5)
    assert counts["refused"] > counts["variants"] // 2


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

def write_small_log(path: Path, count: int = 40) -> list[tuple[int, str, bytes]]:
    events = [(1_700_000_000_000_000 + k * 10_000, ("TICK", "ODOMETRY", "LIDAR")[k % 3], bytes([k]) * (k % 17 + 1))
              for k in range(count)]
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for utime, channel, data in events:
        log.write_event(utime, channel, data)
    log.close()
    return events


def test_lcm_logs_read_every_sound_event_and_step_over_damage(tmp_path):
    good_path = tmp_path / "good.log"
    events = write_small_log(good_path)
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
    events = write_small_log(path)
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
