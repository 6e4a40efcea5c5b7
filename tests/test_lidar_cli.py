"""`mbot lidar` as its own OS process on real LCM, reading the simulated RPLidar on a pseudo-terminal."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import numpy as np

from conftest import subprocess_env
from lcmtypes import lidar_t
from mbot.messages import scan_from_msg
from mbot.robot.ptyport import PtyPort
from mbot.robot.sim.robot import SimRobot
from mbot.robot.sim.rplidar_device import RplidarDevice
from mbot.robot.sim.worlds import make_world
from mbot.testkit.livebus import Listener


def test_lidar_process_publishes_one_scan_per_rotation(lcm_url, children):
    world, start = make_world("loop", 2)
    with PtyPort() as spare:  # compile the physics and ray-casting kernels before the clock matters
        warm = SimRobot(world, start_pose=start, seed=0)
        warm.step(0.01)
        RplidarDevice(spare, warm).service(200_000)
    robot = SimRobot(world, start_pose=start, seed=0)
    with PtyPort() as pty:
        device = RplidarDevice(pty, robot)
        t0 = time.monotonic()

        def serve():     # the device runs here on the wall clock, as it would in `mbot sim`
            now_us = round((time.monotonic() - t0) * 1e6)
            robot.step((now_us - robot.time_us) * 1e-6)
            device.service(now_us)

        listener = Listener(lcm_url, "LIDAR")
        proc = children.mbot("lidar", "--port", pty.path, "--lcm-url", lcm_url, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)
        assert listener.spin_until(lambda: len(listener.on("LIDAR")) >= 4, 30, action=serve), \
            "no scans from mbot lidar"
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=10)
        serve()                                     # hear what it said on its way out
    assert proc.returncode == 0, out
    assert "Traceback" not in out and "stopped after" in out
    scans = [scan_from_msg(lidar_t.decode(data)) for data in listener.on("LIDAR")]
    for scan in scans:
        assert 250 <= len(scan) <= 345
        assert np.all(np.diff(scan.thetas_rad) > 0) and np.all(np.diff(scan.times_us) > 0)
        assert scan.utime == scan.times_us[-1]
        hits = scan.ranges_m[scan.ranges_m > 0]
        assert hits.size > 0.8 * len(scan) and hits.max() < 7.0
    assert device.commands[-2:] == [0x25, 0xF0]       # it stopped the scan and the motor on its way out


def test_lidar_process_refuses_a_missing_port_in_one_line(tmp_path):
    result = subprocess.run([sys.executable, "-m", "mbot.cli", "lidar", "--port", str(tmp_path / "ttyNONE")],
                            capture_output=True, text=True, env=subprocess_env(), timeout=60)
    assert result.returncode == 2
    assert result.stderr.startswith("mbot lidar: error: cannot open the lidar's port") and \
        len(result.stderr.strip().splitlines()) == 1
