"""`mbot slam`: log replays and their files, every mode, resuming, argument errors, and live behind lcm-logplayer."""

from __future__ import annotations

import subprocess
import sys

import lcm
import numpy as np
import pytest

from conftest import subprocess_env
from lcmtypes import occupancy_grid_t, pose_xyt_t
from mbot.cli import main
from mbot.geometry import Pose
from mbot.maps.mapfile import read_map
from mbot.maps.load import load_map
from mbot.testkit.boxworld import Drive, room, write_log
from mbot.testkit.livebus import Listener

ROOM = room(4.0, 3.0, x0=-1.0, y0=-1.0) + [(1.5, 0.5, 1.8, 0.8)]
DRIVE = Drive(Pose(0.0, 0.0, 0.0), [(0.3, 0.0, 2.0), (0.0, 1.2, 1.3), (0.3, 0.0, 2.0)])
SCANS = int(DRIVE.duration_s / 0.1)


@pytest.fixture(scope="module")
def drive_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("logs") / "drive.log"
    write_log(path, ROOM, DRIVE, odometry_scale=1.04, noise_m=0.005, beams=200)
    return path


def slam(*args):
    return main(["slam", *map(str, args), "--particles", "200", "--no-progress", "-q"])


def test_log_replay_writes_map_trajectory_errors_and_plots(drive_log, tmp_path, capsys):
    assert slam("--log", drive_log, "--out", tmp_path, "--record", tmp_path / "with_slam.log") == 0
    out = capsys.readouterr().out
    assert "RMS error in x" in out and "x real time" in out
    grid = read_map(tmp_path / "slam.map")
    assert grid.occupied().sum() > 100
    ros = load_map(tmp_path / "slam.yaml")  # the ROS map_saver pair beside it: each cell's class kept
    assert ros.same_geometry(grid) and np.array_equal(np.sign(ros.cells), np.sign(grid.cells))
    lines = (tmp_path / "slam_trajectory.tum").read_text().splitlines()
    assert len(lines) == SCANS and all(len(line.split()) == 8 for line in lines)
    rms = [float(line.split()[-2]) for line in (tmp_path / "slam_rms.txt").read_text().splitlines()[:3]]
    assert rms[0] < 0.03 and rms[1] < 0.03 and rms[2] < 0.03
    for name in ("slam_map.png", "slam_vs_true.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "true_trajectory.tum").exists()
    recorded = {e.channel for e in lcm.EventLog(str(tmp_path / "with_slam.log"), "r")}
    assert {"LIDAR", "ODOMETRY", "SLAM_POSE", "SLAM_MAP", "SLAM_PARTICLES"} <= recorded


def test_replays_are_deterministic_for_a_seed(drive_log, tmp_path):
    for name in ("a", "b"):
        assert slam("--log", drive_log, "--out", tmp_path / name, "--seed", "5") == 0
    assert (tmp_path / "a" / "slam_trajectory.tum").read_text() == (tmp_path / "b" / "slam_trajectory.tum").read_text()


def test_every_mode_runs_on_a_log(drive_log, tmp_path, capsys):
    assert slam("--log", drive_log, "--out", tmp_path / "m", "--mapping-only", "--pose-source", "TRUE_POSE") == 0
    assert "RMS error in x      0.0000 m" in capsys.readouterr().out
    assert slam("--log", drive_log, "--out", tmp_path / "l", "--map", tmp_path / "m" / "slam.map") == 0
    assert read_map(tmp_path / "l" / "slam.map") == read_map(tmp_path / "m" / "slam.map")
    assert slam("--log", drive_log, "--out", tmp_path / "y", "--map", tmp_path / "m" / "slam.yaml") == 0
    assert read_map(tmp_path / "y" / "slam.map") == load_map(tmp_path / "m" / "slam.yaml")
    assert slam("--log", drive_log, "--out", tmp_path / "a", "--action-only") == 0
    assert slam("--log", drive_log, "--out", tmp_path / "s", "--sensor-model", "simplified",
                "--map-size", "3", "2", "--cell-size", "0.1") == 0
    small = read_map(tmp_path / "s" / "slam.map")
    assert small.meters_per_cell == 0.1 and small.width_m > 3.0  # grew to hold the room
    capsys.readouterr()


def test_resume_from_an_autosave(drive_log, tmp_path):
    prefix = tmp_path / "state"
    assert slam("--log", drive_log, "--out", tmp_path / "first", "--autosave", prefix) == 0
    assert (tmp_path / "state.map").exists() and (tmp_path / "state.pose").exists()
    assert slam("--log", drive_log, "--out", tmp_path / "again", "--resume", prefix) == 0


@pytest.mark.parametrize("args, words", [
    (["--map", "/nonexistent.map"], "cannot read map file"),
    (["--resume", "/nonexistent/state"], "cannot read map file"),
    (["--log", "/nonexistent.log"], "no such LCM log file"),
    (["--record", "x.log"], "only apply with --log"),
    (["--particles", "0"], "is not at least 1"),
    (["--min-particles", "600", "--max-particles", "500"], "exceeds --max-particles"),
    (["--mapping-only", "--action-only"], "not allowed with"),
])
def test_bad_arguments_are_one_line_errors(args, words):
    result = subprocess.run([sys.executable, "-m", "mbot.cli", "slam", *args], capture_output=True, text=True,
                            env=subprocess_env(), timeout=120)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], result.stderr


def test_live_behind_lcm_logplayer(drive_log, lcm_url, children):
    listener = Listener(lcm_url, "SLAM_.*")
    children.slam_behind_logplayer(
        listener, lcm_url, drive_log, 2, ["--particles", "200"],
        lambda player: player.poll() is not None and len(listener.on("SLAM_POSE")) >= SCANS - 3, 60)
    poses = [pose_xyt_t.decode(d) for d in listener.on("SLAM_POSE")]
    assert len(poses) >= SCANS - 3  # one per scan (the last may wait for odometry; a loaded machine may lose one)
    assert listener.on("SLAM_MAP") and occupancy_grid_t.decode(listener.on("SLAM_MAP")[-1]).width > 0
    assert listener.on("SLAM_PARTICLES")
