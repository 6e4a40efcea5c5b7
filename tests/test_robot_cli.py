"""The robot's commands as processes: one-line errors for bad input, and `mbot motion` live on LCM."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

from conftest import subprocess_env
from lcmtypes import mbot_motor_command_t, message_received_t, odometry_t
from mbot.geometry import Pose
from mbot.messages import path_to_msg, pose_to_msg
from mbot.testkit.livebus import Listener


def _mbot(*args):
    return subprocess.run([sys.executable, "-m", "mbot.cli", *args], capture_output=True, text=True,
                          env=subprocess_env(), timeout=120)


@pytest.mark.parametrize("args, words", [
    (["motion", "--k-beta", "0.5"], "k_beta = 0.5 must be < 0"),
    (["motion", "--k-alpha", "1.0"], "must be > 0 (eq 15"),
    (["motion", "--rate-hz", "10"], "below 20 Hz"),
    (["firmware", "--rate-hz", "20"], "outside 50..100 Hz"),
    (["firmware", "--controller", "bang-bang"], "invalid choice: 'bang-bang'"),
    (["sim", "--map", "/nonexistent.map"], "cannot read map file"),
    (["sim", "--start", "1,2"], "'1,2' is not x,y,theta"),
    (["sim", "--start=-50,0,0"], "in a wall or off the map"),
    (["scenario", "--drive", "waypoints"], "needs --waypoints"),
    (["scenario", "--waypoints", "1,x"], "is not x,y;x,y"),
    (["drive-square", "--calibration", "/nonexistent.json"], "cannot read calibration file"),
])
def test_bad_arguments_are_one_line_errors(args, words):
    result = _mbot(*args)
    assert result.returncode == 2, result.stderr
    assert result.stderr.count("\n") == 1 and words in result.stderr, result.stderr
    assert "Traceback" not in result.stderr


def test_motion_process_acknowledges_and_drives(lcm_url):
    proc = subprocess.Popen([sys.executable, "-m", "mbot.cli", "motion", "--lcm-url", lcm_url],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=subprocess_env())
    try:
        bus = Listener(lcm_url)
        assert bus.spin_until(lambda: bus.on("MBOT_TIMESYNC"), 30), "mbot motion never came up"
        path = path_to_msg([Pose(0, 0, 0), Pose(1, 0, 0)], utime=777)
        last = [0.0]

        def feed():  # odometry at 50 Hz standing at the start, and the path until acknowledged
            if time.monotonic() - last[0] > 0.02:
                last[0] = time.monotonic()
                bus.publish("ODOMETRY", pose_to_msg(Pose(0, 0, 0), odometry_t, int(time.time() * 1e6)))
                if not bus.on("MSG_CONFIRM"):
                    bus.publish("CONTROLLER_PATH", path)

        moving = lambda: any(mbot_motor_command_t.decode(d).trans_v > 0.1 for d in bus.on("MBOT_MOTOR_COMMAND"))  # noqa: E731
        assert bus.spin_until(moving, 20, action=feed)
        ack = message_received_t.decode(bus.on("MSG_CONFIRM")[0])
        assert ack.creation_time == 777 and ack.channel == "CONTROLLER_PATH"
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=10)
    assert proc.returncode == 0 and "Traceback" not in out


def test_a_map_world_starts_the_robot_at_the_free_place_nearest_its_middle(tmp_path):
    import numpy as np

    from mbot.grid import OccupancyGrid
    from mbot.maps.mapfile import write_map
    from mbot.robot.sim.cli import load_world

    cells = np.full((40, 40), -100, np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = 100
    cells[14:26, 14:26] = 100  # a pillar in the middle
    path = tmp_path / "pillar.map"
    write_map(OccupancyGrid(cells, -1.0, -1.0, 0.05), path)
    world, start = load_world("convex", str(path), 0, None)
    assert world.disc_is_free(start.x, start.y, 0.1)
    assert 0.3 < max(abs(start.x), abs(start.y)) < 0.5  # just beside the pillar, not in it
