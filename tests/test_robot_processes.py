"""The robot as separate OS processes on real LCM: `mbot sim` (board and RPLidar on ptys), `mbot firmware
--port`, `mbot lidar --port`; a motor command makes the odometry move forward; a frozen board is noticed."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time

import pytest

from lcmtypes import lidar_t, mbot_encoder_t, mbot_imu_t, odometry_t, pose_xyt_t
from mbot.messages import motor_command_to_msg
from mbot.testkit.livebus import Listener


@pytest.fixture
def robot_processes(tmp_path, lcm_url, children):
    procs = []

    def _start(args, log_path):
        return children.mbot(*args, stdout=open(log_path, "w"), stderr=subprocess.STDOUT, text=True)

    ports_file = tmp_path / "ports.json"
    procs.append(_start(["sim", "--lcm-url", lcm_url, "--ports-file", str(ports_file)], tmp_path / "sim.txt"))
    deadline = time.monotonic() + 30
    while not ports_file.exists() and time.monotonic() < deadline and procs[0].poll() is None:
        time.sleep(0.05)
    assert ports_file.exists(), (tmp_path / "sim.txt").read_text()
    ports = json.loads(ports_file.read_text())
    procs.append(_start(["firmware", "--port", ports["board"], "--lcm-url", lcm_url], tmp_path / "firmware.txt"))
    procs.append(_start(["lidar", "--port", ports["lidar"], "--lcm-url", lcm_url], tmp_path / "lidar.txt"))
    return procs, tmp_path


def test_three_processes_make_a_robot_that_drives(robot_processes, lcm_url):
    procs, logs = robot_processes
    bus = Listener(lcm_url)
    channels = ("ODOMETRY", "MBOT_ENCODERS", "MBOT_IMU", "LIDAR", "TRUE_POSE")
    assert bus.spin_until(lambda: all(bus.on(c) for c in channels), 60), \
        {c: len(bus.on(c)) for c in channels} | {p.args[3]: (logs / f"{p.args[3]}.txt").read_text() for p in procs}
    scan = lidar_t.decode(bus.on("LIDAR")[-1])
    assert 250 <= scan.num_ranges <= 400 and sum(r > 0.15 for r in scan.ranges) > 200
    mbot_encoder_t.decode(bus.on("MBOT_ENCODERS")[-1])
    mbot_imu_t.decode(bus.on("MBOT_IMU")[-1])
    start = odometry_t.decode(bus.on("ODOMETRY")[-1])
    true_start = pose_xyt_t.decode(bus.on("TRUE_POSE")[-1])

    last_sent = [0.0]

    def forward():  # a command every 50 ms, between handling the (many) incoming messages
        if time.monotonic() - last_sent[0] > 0.05:
            last_sent[0] = time.monotonic()
            bus.publish("MBOT_MOTOR_COMMAND", motor_command_to_msg(0.3, 0.0, int(time.time() * 1e6)))

    moved = lambda: odometry_t.decode(bus.on("ODOMETRY")[-1]).x - start.x > 0.2  # noqa: E731
    assert bus.spin_until(moved, 20, action=forward)
    bus.spin(1.0)  # no more commands: the watchdog stops the robot
    end = odometry_t.decode(bus.on("ODOMETRY")[-1])
    true_end = pose_xyt_t.decode(bus.on("TRUE_POSE")[-1])
    true_moved = ((true_end.x - true_start.x) ** 2 + (true_end.y - true_start.y) ** 2) ** 0.5
    assert end.x - start.x == pytest.approx(true_moved, rel=0.05)
    assert abs(end.y - start.y) < 0.05
    assert all(p.poll() is None for p in procs)


def test_a_frozen_board_is_reported_and_the_loop_recovers(robot_processes, lcm_url):
    procs, logs = robot_processes
    sim = procs[0]
    bus = Listener(lcm_url)
    assert bus.spin_until(lambda: bus.on("ODOMETRY"), 60), (logs / "firmware.txt").read_text()
    os.kill(sim.pid, signal.SIGSTOP)  # the board stops answering (and so does everything else of the sim)
    bus.spin(1.0)
    bus.received.clear()
    bus.spin(0.5)
    assert not bus.on("ODOMETRY")  # the firmware publishes nothing without board samples
    os.kill(sim.pid, signal.SIGCONT)
    assert bus.spin_until(lambda: bus.on("ODOMETRY"), 20)
    firmware = procs[1]
    firmware.terminate()
    firmware.wait(timeout=10)
    out = (logs / "firmware.txt").read_text()
    assert "board stopped answering: motors stopped" in out and "board answers again" in out
    assert "Traceback" not in out
