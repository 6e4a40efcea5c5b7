"""`mbot launch`: the live stack as separate OS processes on real LCM, prefixed output, clean stop."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys

from conftest import subprocess_env
from lcmtypes import exploration_status_t
from mbot.testkit.livebus import Listener


def _launch(lcm_url, *args):
    return subprocess.Popen([sys.executable, "-m", "mbot.cli", "launch", "--lcm-url", lcm_url, *args],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=subprocess_env())


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def test_simulated_stack_explores_and_stops_cleanly_on_ctrl_c(lcm_url):
    proc = _launch(lcm_url, "--no-gui", "--world", "convex")
    listener = Listener(lcm_url)
    try:
        def exploring():
            return any(exploration_status_t.decode(d).state == exploration_status_t.STATE_EXPLORING_MAP
                       for d in listener.on("EXPLORATION_STATUS"))
        assert listener.spin_until(lambda: exploring() or proc.poll() is not None, 120)
        assert proc.poll() is None and exploring()
        for channel in ("ODOMETRY", "LIDAR", "SLAM_POSE", "SLAM_MAP", "TRUE_POSE"):
            assert listener.on(channel), f"no {channel} from the stack"
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=90)
    assert proc.returncode == 0, out
    pids = [int(p) for p in re.findall(r"started \w+ \(pid (\d+)\)", out)]
    assert len(pids) == 7  # sim, firmware, lidar, slam, planner, motion, explore
    assert all(_gone(pid) for pid in pids)
    for name in ("sim", "firmware", "lidar", "slam", "planner"):
        assert re.search(rf"^ *{name} \| ", out, re.M), f"no prefixed line from {name}"
    assert "Traceback" not in out


def test_a_child_that_dies_stops_the_stack_and_is_named(lcm_url):
    proc = _launch(lcm_url, "--profile", "robot", "--board-port", "/nonexistent/board", "--no-gui",
                   "--without", "slam", "--without", "planner", "--without", "motion", "--without", "explore")
    out, _ = proc.communicate(timeout=90)
    assert proc.returncode == 1
    assert re.search(r"mbot launch: (firmware|lidar) exited with status \d+; stopped the stack", out)
    pids = [int(p) for p in re.findall(r"started \w+ \(pid (\d+)\)", out)]
    assert pids and all(_gone(pid) for pid in pids)


def test_sim_profile_needs_its_simulator(lcm_url):
    proc = _launch(lcm_url, "--without", "sim")
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2 and "needs its simulator" in out


def test_localize_profile_runs_global_localization_instead_of_exploration(lcm_url, tmp_path):
    from lcmtypes import slam_status_t
    from mbot.maps.mapfile import write_map
    from mbot.robot.sim.worlds import make_world

    world, _start = make_world("convex", 0)
    write_map(world.to_grid(), tmp_path / "world.map")
    proc = _launch(lcm_url, "--no-gui", "--localize", str(tmp_path / "world.map"))
    listener = Listener(lcm_url)
    try:
        assert listener.spin_until(lambda: listener.on("SLAM_STATUS") or proc.poll() is not None, 120)
        assert proc.poll() is None
        assert slam_status_t.decode(listener.on("SLAM_STATUS")[0]).mode == slam_status_t.MODE_GLOBAL
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=90)
    assert proc.returncode == 0, out
    assert "started localize" in out and "started explore" not in out
    assert "slam --map" in out and "--global" in out
