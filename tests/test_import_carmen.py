"""`mbot import carmen`: CARMEN logs written here (offsets, RLASER, equal stamps, damage) and the real datasets."""

from __future__ import annotations

import gzip
import math
import subprocess
from pathlib import Path

import lcm
import numpy as np
import pytest

from conftest import DATASETS, subprocess_env, tool
from lcmtypes import lidar_t, odometry_t, pose_xyt_t
from mbot.cli import main
from mbot.geometry import Pose, compose
from mbot.runtime.logfeed import LogReader
from mbot.testkit.boxworld import cast, room
from mbot.testkit.livebus import Listener
from mbot.tools.carmen_log import CarmenLaser, CarmenLog, CarmenParams, between_anchors, distinct_stamps
from mbot.tools.import_carmen import convert as convert_log

ROOM = room(4.0, 3.0, x0=-1.0, y0=-1.0)   # convex inside: every return is visible from the robot's centre
BEAMS = 180


def drive(t_s: float) -> Pose:
    """The robot's true pose: a slow arc through the room, turning all along."""
    return Pose(0.4 * math.sin(0.1 * t_s), 0.3 * (1 - math.cos(0.1 * t_s)), 0.25 * t_s)


def odometry(t_s: float) -> Pose:
    """What the wheels say: the drive stretched by 5 % and turned, as drifting odometry is."""
    p = drive(t_s)
    return Pose(1.05 * p.x + 0.3, 1.05 * p.y - 0.2, p.theta + 0.1)


def laser_ranges(pose: Pose, offset_m: float, rear: bool = False) -> list[float]:
    """Ranges of a 180-beam laser `offset_m` ahead of the centre (behind it, facing back, when `rear`)."""
    laser = compose(pose, (-offset_m, 0.0, math.pi) if rear else (offset_m, 0.0, 0.0))
    angles = laser.theta - math.pi / 2 + math.pi / BEAMS * np.arange(BEAMS)
    return [float(r) for r in cast(ROOM, laser.x, laser.y, angles)]


def write_carmen(path: Path, duration_s: float = 20.0, offset_m: float = 0.25, stamp=lambda t: f"{t:.6f}",
                 rear: bool = False, no_return_every: int = 37, extra: list[str] = ()) -> Path:
    """A corrected CARMEN log of `drive`: ODOM at 5 Hz, a FLASER (and with `rear` an RLASER) line each second
    carrying the true laser pose, each FLASER followed by the correcting SLAM's echo ODOM line."""
    lines = ["# message formats defined: PARAM SYNC ODOM FLASER RLASER TRUEPOS",
             f"PARAM robot_frontlaser_offset {offset_m} nohost 0",
             f"PARAM robot_rearlaser_offset {offset_m} nohost 0", *extra]
    for k in range(int(duration_s * 5) + 1):
        t = k * 0.2
        o = odometry(t)
        lines.append(f"ODOM {o.x:.6f} {o.y:.6f} {o.theta:.6f} 0 0 0 {stamp(t)} host {stamp(t)}")
        if k % 5 == 0:
            p = drive(t)
            for name, is_rear in (("FLASER", False), ("RLASER", True)) if rear else (("FLASER", False),):
                ranges = laser_ranges(p, offset_m, is_rear)
                for i in range(0, BEAMS, no_return_every):
                    ranges[i] = 80.0
                laser = compose(p, (-offset_m, 0.0, math.pi) if is_rear else (offset_m, 0.0, 0.0))
                pose = f"{laser.x:.6f} {laser.y:.6f} {laser.theta:.6f}"
                lines.append(f"{name} {BEAMS} {' '.join(f'{r:.4f}' for r in ranges)} {pose} {pose} {stamp(t)} "
                             f"host {stamp(t)}")
            lines.append(f"ODOM {pose} 0 0 0 0 host 0")  # the echo of the corrected pose
            lines.append("NEFF 30")
    text = "\n".join(lines) + "\n"
    if path.suffix == ".gz":
        with gzip.open(path, "wt") as f:
            f.write(text)
    else:
        path.write_text(text)
    return path


def events(path: Path) -> list[tuple[int, str, object]]:
    types = {"LIDAR": lidar_t, "ODOMETRY": odometry_t, "TRUE_POSE": pose_xyt_t}
    return [(e.utime, e.channel, types[e.channel].decode(e.data)) for e in LogReader(path)]


def convert(src: Path, out: Path, *options: str) -> int:
    return main(["import", "carmen", str(src), str(out), *options])


def test_a_small_log_becomes_lidar_odometry_and_true_pose(tmp_path, capsys):
    out = tmp_path / "room.log"
    assert convert(write_carmen(tmp_path / "room.log.gz"), out) == 0
    said = capsys.readouterr().out
    assert said.startswith(f"wrote {out}: 101 ODOMETRY, 21 TRUE_POSE, 21 LIDAR") and "21 ODOM lines echoing" in said
    log = events(out)
    utimes = [u for u, _c, _m in log]
    assert utimes == sorted(utimes) and utimes[0] >= 1_000_000
    truth = {u: m for u, c, m in log if c == "TRUE_POSE"}
    odom = [(u, m) for u, c, m in log if c == "ODOMETRY"]
    assert len(truth) == 21 and all(c != "ODOMETRY" or u not in truth for u, c, _m in log)
    # TRUE_POSE is the drive moved so that at the first scan it equals the odometry there
    first = min(truth)
    start = next(m for u, m in odom if u == first - 1 or u >= first)
    assert (truth[first].x, truth[first].y, truth[first].theta) == pytest.approx((start.x, start.y, start.theta),
                                                                                abs=1e-5)
    scans = [(u, m) for u, c, m in log if c == "LIDAR"]
    for u, scan in scans:
        assert scan.utime == u and set(scan.times) == {u} and scan.num_ranges == BEAMS
        ranges, thetas = np.array(scan.ranges), np.array(scan.thetas)
        assert np.count_nonzero(ranges == 0) == len(range(0, BEAMS, 37))  # the 80 m readings: no-returns
        pose = drive((u - first) / 1e6)  # the true pose (the room's frame), the scan's beams from its centre
        returns = ranges > 0
        directions = pose.theta - thetas[returns]            # thetas clockwise (SPEC section 3)
        expected = cast(ROOM, pose.x, pose.y, directions)
        np.testing.assert_allclose(ranges[returns], expected, atol=2e-3)
    # beam 0 points to the robot's right: clockwise +90 degrees, less the 0.25 m offset's parallax
    assert 1.3 < scans[0][1].thetas[0] <= math.pi / 2 and -math.pi / 2 < scans[0][1].thetas[-1] < -1.3


def test_a_max_range_param_makes_farther_readings_no_returns(tmp_path):
    out = tmp_path / "short.log"
    src = write_carmen(tmp_path / "short.carmen", duration_s=2.0, extra=["PARAM robot_front_laser_max 2.0 nohost 0"])
    assert convert(src, out) == 0
    for _u, channel, msg in events(out):
        if channel == "LIDAR":
            ranges = np.array(msg.ranges)
            assert ranges.max() < 2.0 + 0.25 and np.count_nonzero(ranges == 0) > len(range(0, BEAMS, 37))


def test_rear_laser_scans_look_backward(tmp_path):
    out = tmp_path / "rear.log"
    assert convert(write_carmen(tmp_path / "rear.log", duration_s=4.0, rear=True), out) == 0
    log = events(out)
    first = min(u for u, c, _m in log if c == "TRUE_POSE")
    scans = [(u, m) for u, c, m in log if c == "LIDAR"]
    assert len(scans) == 10
    rear = scans[1::2]
    for u, scan in rear:
        ranges, thetas = np.array(scan.ranges), np.array(scan.thetas)
        pose = drive((u - first) / 1e6)
        returns = ranges > 0
        np.testing.assert_allclose(ranges[returns], cast(ROOM, pose.x, pose.y, pose.theta - thetas[returns]),
                                   atol=5e-3)
        # beam 0 of the rear laser points to the robot's left
        assert -math.pi / 2 - 0.1 < scan.thetas[0] < 0


def test_equal_stamps_are_spread_to_the_next_distinct_stamp():
    np.testing.assert_allclose(distinct_stamps([0.0, 10.0, 10.0, 10.0, 10.0, 20.0, 20.0]),
                               [0.0, 10.0, 12.5, 15.0, 17.5, 20.0, 25.0])  # the last run: the median step
    # a stamp older than the one before takes it; a burst counts as one stamp
    np.testing.assert_allclose(distinct_stamps([1.0, 0.5, 2.0, 2.001, 2.002, 3.0], same_s=0.02),
                               [1.0, 1.5, 2.0, 2 + 1 / 3, 2 + 2 / 3, 3.0])
    np.testing.assert_allclose(between_anchors(np.array([0.0, 0.1, 0.2, 3.0, 3.1, 6.0]),
                                               np.array([True, False, False, True, False, True])),
                               [0.0, 1.0, 2.0, 3.0, 4.5, 6.0])


def test_a_log_stamped_in_10_s_steps_converts_and_maps(tmp_path, capsys):
    src = write_carmen(tmp_path / "coarse.log", duration_s=40.0, stamp=lambda t: f"{10 * (t // 10):.6g}")
    out = tmp_path / "coarse_lcm.log"
    assert convert(src, out) == 0
    log = events(out)
    odom_utimes = np.array([u for u, c, _m in log if c == "ODOMETRY"])
    steps = np.diff(odom_utimes)
    assert steps.min() > 100_000  # 200 ms apart on average: never bunched 1 us apart
    capsys.readouterr()
    assert main(["slam", "--log", str(out), "--mapping-only", "--out", str(tmp_path / "slam"), "--no-progress",
                 "-q"]) == 0
    assert "41 scans" in capsys.readouterr().out


def test_bursty_odometry_stamps_are_timed_between_the_scans():
    # ODOM lines 10 cm apart (0.5 m/s at 5 Hz) whose stamps came in bursts of five 30 ms apart each second
    log = CarmenLog()
    for k in range(50):
        log.odometry.append((k // 5 + 0.03 * (k % 5), Pose(0.1 * k, 0.0, 0.0), 2 * k))
        if k % 5 == 4:
            log.lasers.append(CarmenLaser(k // 5 + 0.9, np.ones(BEAMS), "FLASER", Pose(0.1 * k, 0, 0), 2 * k + 1))
    for mode, between in (("auto", True), ("scans", True), ("stamps", False)):
        evented, summary = convert_log(log, CarmenParams(odometry_times=mode))
        assert summary.odometry_between_scans is between
        odom = [(e.utime, odometry_t.decode(e.data).x) for e in evented if e.channel == "ODOMETRY"]
        fastest = max((b - a) / ((v - u) / 1e6) for (u, a), (v, b) in zip(odom, odom[1:]))
        assert (fastest < 1.0) is between  # about 0.5 m/s evenly, else 3.3 m/s within the bursts


@pytest.mark.parametrize("line, words", [
    ("FLASER 3 1.0 2.0 0 0 0 0 0 0 5.0 host 5.0", "line 4: FLASER: 3 beams need 14 fields, got 13"),
    ("FLASER 2 1.0 x 0 0 0 0 0 0 5.0 host 5.0", "line 4: FLASER: a field is not a number"),
    ("FLASER 2 1.0 -2.0 0 0 0 0 0 0 5.0 host 5.0", "line 4: FLASER: a negative range"),
    ("ODOM 1 2 3 0 0 0 5.0 host", "line 4: ODOM: expected 10 fields, got 9"),
    ("ODOM 1 nan 3 0 0 0 5.0 host 5.0", "line 4: ODOM: a field is not finite"),
    ("PARAM robot_frontlaser_offset abc nohost 0", "line 4: PARAM robot_frontlaser_offset: a field is not a number"),
])
def test_a_damaged_line_is_a_one_line_error_and_nothing_is_written(tmp_path, line, words):
    src = write_carmen(tmp_path / "bad.log", duration_s=2.0, extra=[line])
    out = tmp_path / "out.log"
    out.write_bytes(b"before")
    result = subprocess.run([tool("mbot"), "import", "carmen", str(src), str(out)], capture_output=True, text=True,
                            env=subprocess_env())
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and str(src) in lines[0], result.stderr
    assert out.read_bytes() == b"before" and sorted(p.name for p in tmp_path.iterdir()) == ["bad.log", "out.log"]


def test_not_a_carmen_log(tmp_path):
    src = tmp_path / "empty.log"
    src.write_text("# nothing\nNEFF 3\n")
    result = subprocess.run([tool("mbot"), "import", "carmen", str(src), str(tmp_path / "o.log")],
                            capture_output=True, text=True, env=subprocess_env())
    assert result.returncode == 2 and "no FLASER or RLASER line" in result.stderr
    assert not (tmp_path / "o.log").exists()


def test_lcm_logplayer_replays_the_converted_log(tmp_path, lcm_url):
    out = tmp_path / "played.log"
    assert convert(write_carmen(tmp_path / "played.carmen", duration_s=4.0), out) == 0
    listener = Listener(lcm_url)
    player = subprocess.Popen([tool("lcm-logplayer"), f"--lcm-url={lcm_url}", "--speed=4", str(out)])
    try:
        listener.spin_until(lambda: player.poll() is not None, 30)
        listener.spin(0.3)
    finally:
        if player.poll() is None:
            player.kill()
    assert player.returncode == 0
    channels = [ch for ch, _d in listener.received]
    assert (channels.count("LIDAR"), channels.count("TRUE_POSE"), channels.count("ODOMETRY")) == (5, 5, 21)
    assert len(lidar_t.decode(listener.on("LIDAR")[0]).ranges) == BEAMS


@pytest.mark.parametrize("name, scans, odom_lines, path_m", [("intel", 910, 14541, 500.0),
                                                              ("aces", 440, 7814, 323.0)])
def test_the_real_datasets(tmp_path, capsys, name, scans, odom_lines, path_m):
    src = DATASETS / f"{name}-corrected.log.gz"
    if not src.is_file():
        pytest.skip(f"{src} is not present")
    out = tmp_path / f"{name}.log"
    assert convert(src, out) == 0
    log = events(out)
    truth = [m for _u, c, m in log if c == "TRUE_POSE"]
    odom = [(u, m) for u, c, m in log if c == "ODOMETRY"]
    lidar = [m for _u, c, m in log if c == "LIDAR"]
    assert len(truth) == len(lidar) == scans and len(odom) == odom_lines - scans  # less the echoes
    assert all(m.num_ranges == 180 for m in lidar)
    utimes = [u for u, c, _m in log if c != "TRUE_POSE"]
    assert all(b > a for a, b in zip(utimes, utimes[1:]))
    at_first = next(m for u, m in odom if u >= truth[0].utime)
    assert math.hypot(truth[0].x - at_first.x, truth[0].y - at_first.y) < 0.1
    length = sum(math.hypot(b.x - a.x, b.y - a.y) for a, b in zip(truth, truth[1:]))
    assert 0.85 * path_m < length < 1.15 * path_m
    speeds = [math.hypot(b.x - a.x, b.y - a.y) / ((v - u) / 1e6) for (u, a), (v, b) in zip(odom, odom[1:])]
    assert sum(s > 3.0 for s in speeds) <= 2  # no bursts that the SLAM would take for odometry jumps


def test_slam_on_events_1us_apart_with_metres_of_odometry_finishes(tmp_path, capsys):
    # what a converter that kept 10 s stamps would write: runs of events 1 us apart, the odometry moving
    # metres between them (here the small log's drive at 10x scale)
    spread = tmp_path / "spread.log"
    assert convert(write_carmen(tmp_path / "drive.carmen", duration_s=40.0), spread) == 0
    bunched = tmp_path / "bunched.log"
    writer = lcm.EventLog(str(bunched), "w", overwrite=True)
    last = 0
    for event in LogReader(spread):
        data = event.data
        if event.channel in ("ODOMETRY", "TRUE_POSE"):
            msg = (odometry_t if event.channel == "ODOMETRY" else pose_xyt_t).decode(data)
            msg.x, msg.y = 10 * msg.x, 10 * msg.y
            data = msg.encode()
        last = max(10_000_000 * (event.utime // 10_000_000), last + 1)
        if event.channel == "LIDAR":
            scan = lidar_t.decode(data)
            scan.utime, scan.times = last, [last] * scan.num_ranges
            data = scan.encode()
        elif event.channel in ("ODOMETRY", "TRUE_POSE"):
            msg.utime = last
            data = msg.encode()
        writer.write_event(last, event.channel, data)
    writer.close()
    capsys.readouterr()
    for mode in ([], ["--mapping-only"]):
        assert main(["slam", "--log", str(bunched), *mode, "--particles", "100", "--out", str(tmp_path / "slam"),
                     "--no-progress", "-q"]) == 0
        said = capsys.readouterr().out
        assert " scans, " in said and "41 scans" in said


def test_a_truncated_gzip_is_a_one_line_error(tmp_path):
    whole = write_carmen(tmp_path / "whole.log.gz", duration_s=20.0).read_bytes()
    src = tmp_path / "cut.log.gz"
    src.write_bytes(whole[:len(whole) // 2])
    result = subprocess.run([tool("mbot"), "import", "carmen", str(src), str(tmp_path / "o.log")],
                            capture_output=True, text=True, env=subprocess_env())
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1 and "unreadable" in lines[0] and ": line " in lines[0]
    assert not (tmp_path / "o.log").exists()
