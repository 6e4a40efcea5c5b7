"""`mbot launch --profile robot --board pico`: the whole stack as OS processes on real LCM, the robot being
`mbot sim --board pico` (the emulated MBot control board on a pty, the simulated RPLidar on another),
reached only through `mbot bridge` and `mbot lidar`: it explores a small maze completely and returns home,
then stops cleanly. And the launcher's plan for each board."""

from __future__ import annotations

import argparse
import json
import math
import re
import signal
import subprocess
import sys
import time

import pytest

from conftest import subprocess_env
from lcmtypes import exploration_status_t, pose_xyt_t
from mbot.errors import UserError
from mbot.maps.mapfile import write_map
from mbot.robot.sim.worlds import maze
from mbot.stack.launch import add_arguments, plan, run
from mbot.testkit.livebus import Listener


def _mbot(*args):
    return subprocess.Popen([sys.executable, "-m", "mbot.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=subprocess_env())


def _wait_for_ports(path, proc):
    for _ in range(600):
        if proc.poll() is not None:
            pytest.fail(f"mbot sim exited: {proc.communicate()[0]}")
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            time.sleep(0.1)
    pytest.fail("mbot sim announced no ports")


def test_the_emulated_control_board_through_the_bridge_explores_a_world_completely(lcm_url, tmp_path):
    # a maze of 2 x 2 cells whose far cells lie out of sight of the start: 16 s of exploring on the simulated
    # runner, 1.9 m driven (the quickest boxes world, seed 2, took 37 s)
    world, start = maze(1, rows=2, cols=2)
    write_map(world.to_grid(), tmp_path / "maze.map")
    robot = _mbot("sim", "--board", "pico", "--map", str(tmp_path / "maze.map"), "--start",
                  f"{start.x},{start.y},{start.theta}", "--seed", "1", "--ports-file", str(tmp_path / "ports.json"),
                  "--lcm-url", lcm_url)
    launch = None
    try:
        ports = _wait_for_ports(tmp_path / "ports.json", robot)
        listener = Listener(lcm_url)
        launch = _mbot("launch", "--profile", "robot", "--board", "pico", "--board-port", ports["board"],
                       "--lidar-port", ports["lidar"], "--no-gui", "--lcm-url", lcm_url)

        def states():
            return {exploration_status_t.decode(d).state for d in listener.on("EXPLORATION_STATUS")}

        done = exploration_status_t.STATE_COMPLETED_EXPLORATION
        ended = {done, exploration_status_t.STATE_FAILED_EXPLORATION, exploration_status_t.STATE_INCOMPLETE_EXPLORATION}
        assert listener.spin_until(lambda: states() & ended or launch.poll() is not None, 400)
        assert launch.poll() is None and done in states()
        truth = [pose_xyt_t.decode(d) for d in listener.on("TRUE_POSE")]
        start = truth[0]
        assert max(math.hypot(p.x - start.x, p.y - start.y) for p in truth) > 0.5   # it drove around
        assert math.hypot(truth[-1].x - start.x, truth[-1].y - start.y) < 0.3      # and came home
        for channel in ("ODOMETRY", "MBOT_ENCODERS", "MBOT_IMU", "LIDAR", "SLAM_MAP"):
            assert listener.on(channel), f"no {channel} from the stack"
    finally:
        if launch is not None:
            launch.send_signal(signal.SIGINT)
            out, _ = launch.communicate(timeout=90)
        robot.send_signal(signal.SIGINT)
        robot_out, _ = robot.communicate(timeout=60)
    assert launch.returncode == 0 and robot.returncode == 0, out + robot_out
    assert "started bridge" in out and "started firmware" not in out
    assert re.search(r"^ *bridge \| .*stopped after \d+ frames \(0 dropped", out, re.M), out
    assert "Traceback" not in out + robot_out


def _args(*argv):
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return parser.parse_args(list(argv))


def test_the_launch_plan_starts_the_boards_process():
    commands = {spec.name: spec.command for spec in plan(_args("--profile", "robot", "--board", "pico"), None)}
    assert commands["bridge"] == ("bridge", "--port", "/dev/ttyACM0") and "firmware" not in commands
    commands = {spec.name: spec.command for spec in plan(_args("--profile", "robot", "--board", "beaglebone",
                                                               "--calibration", "c.json"), None)}
    assert commands["firmware"] == ("firmware", "--board", "beaglebone", "--calibration", "c.json")
    commands = {spec.name: spec.command for spec in plan(_args("--profile", "robot"), None)}
    assert commands["firmware"] == ("firmware", "--port", "/dev/ttyS1")


def test_the_sim_profile_has_no_beaglebone():
    with pytest.raises(UserError, match="not a BeagleBone"):
        run(_args("--board", "beaglebone"))
