"""Our stack behind a client that behaves like the course's pygame simulator, every quirk included, over real
LCM with real processes: utime 0, perf_counter beam times newest first, unwrapped angles, 8.0 m no-returns,
scans seconds late and at 1-5 Hz, no TRUE_POSE, no motor watchdog."""

from __future__ import annotations

import subprocess
import sys
import time

import lcm
import numpy as np
import pytest

from conftest import REPO, subprocess_env
from course_stack import CourseStack
from lcmtypes import exploration_status_t, lidar_t, occupancy_grid_t, odometry_t
from mbot import channels
from mbot.maps.mapfile import read_map
from mbot.messages import grid_from_msg, motor_command_to_msg
from mbot.robot.sim.course_client import with_slits
from mbot.robot.sim.worlds import make_world
from mbot.stack.processes import SlamOptions, StackOptions, launch_process, slam_process
from mbot.testkit.livebus import Listener
from slam.scan_sync import Drop


SLITS = 1   # slits in the left wall of the exploration's world
EXPLORED = ("convex", 0)   # the world the external profile explores


@pytest.fixture
def stack(lcm_url, tmp_path):
    rig = CourseStack(lcm_url, tmp_path)
    yield rig
    rig.stop_all()


def test_the_client_sends_what_the_course_simulator_sends(lcm_url, tmp_path):
    listener = Listener(lcm_url, "LIDAR|ODOMETRY|TRUE_POSE")
    proc = subprocess.Popen([sys.executable, "-m", "mbot.robot.sim.course_client", "--lcm-url", lcm_url, "--duration", "6"],
                            env=subprocess_env(), cwd=REPO, stdout=subprocess.DEVNULL)
    try:
        listener.spin_until(lambda: len(listener.on(channels.LIDAR)) >= 12, 30)
    finally:
        proc.terminate()
        proc.wait(timeout=20)
    scans = [lidar_t.decode(d) for d in listener.on(channels.LIDAR)]
    odometry_us = [odometry_t.decode(d).utime for d in listener.on(channels.ODOMETRY)]
    assert len(scans) >= 12 and not listener.on(channels.TRUE_POSE)
    for scan in scans:
        times = np.array(scan.times)
        assert scan.utime == 0 and set(scan.intensities) == {0.0}
        assert np.all(np.diff(times) < 0) and 90_000 <= times[0] - times[-1] <= 100_000   # newest first
        assert odometry_us[0] - 1_000_000 < times[-1] < odometry_us[-1]                     # the odometry's clock
    thetas = np.concatenate([s.thetas for s in scans])
    ranges = np.concatenate([s.ranges for s in scans])
    assert thetas.max() > 2 * np.pi and len({round(s.thetas[-1], 3) for s in scans}) == len(scans)
    assert np.any(ranges == np.float32(8.0)) and ranges.max() == np.float32(8.0)


def test_the_external_profile_explores_a_world_and_a_replay_of_it_gives_the_same_map(stack, tmp_path):
    stack.start_logger(tmp_path / "run.log")
    stack.start_mbot(launch_process(StackOptions(profile="external", max_range_m=8.0, left_out=frozenset({"botgui"}))))
    # slam, planner, motion and explore are up (the last two say so) before the robot starts: SLAM sees every scan
    assert stack.listener.spin_until(lambda: stack.listener.on(channels.CONTROLLER_STATUS)
                                     and stack.listener.on(channels.EXPLORATION_STATUS), 60)
    stack.listener.spin(2.0)
    # one slit for the no-returns: the frontiers seen through a slit are tried three times and given up (a
    # second slit made the run ~30 s longer); a convex room, as a whole exploration of boxes seed 2 (the
    # quickest boxes world) took 129 s of the suite's time against 55 s
    stack.start_client("--world", EXPLORED[0], "--seed", str(EXPLORED[1]), "--slits", str(SLITS))
    assert stack.listener.spin_until(stack.finished, 400), stack.output("launch")[-3000:]
    assert stack.states()[-1] == exploration_status_t.STATE_COMPLETED_EXPLORATION
    stack.stop("client")
    assert stack.driven_m() > 1.0           # it explored: toward the slit's frontiers, and home
    stack.settle()                        # the last late scans are in and processed ...
    maps = len(stack.listener.on(channels.SLAM_MAP))
    assert stack.listener.spin_until(lambda: len(stack.listener.on(channels.SLAM_MAP)) > maps, 10)   # ... and mapped
    status = stack.last_status()
    processed = status.scans_processed
    assert processed > 100 and status.scans_dropped == 0 and status.main_drop_reason == ""
    # the test's socket takes every datagram on the URL (scans, odometry, particles, maps), so on a loaded
    # machine it may miss some of SLAM's poses (once 94 of 493, in a suite at load 5): the poses heard are judged
    rms_m, rms_rad, poses = stack.slam_errors()
    assert 100 < poses <= processed
    assert rms_m <= 0.02 and rms_rad <= 0.02
    stack.stop("launch")
    stack.stop("logger")
    assert f"{processed} scans, {processed} processed, 0 dropped" in stack.output("launch")   # every one it got
    live = grid_from_msg(occupancy_grid_t.decode(stack.listener.on(channels.SLAM_MAP)[-1]))
    # no phantom walls from the 8.0 m no-returns through the slits: every occupied cell is near a real wall
    world, start = make_world(*EXPLORED)
    assert live.occupied().sum() > 100 and _cells_off_walls(live, with_slits(world, SLITS), start) == []

    replay = subprocess.run([sys.executable, "-m", "mbot.cli", "slam", "--log", str(tmp_path / "run.log"),
                             "--max-range-m", "8", "--out", str(tmp_path / "replay"), "--no-progress"],
                            env=subprocess_env(), cwd=REPO, capture_output=True, text=True, timeout=600)
    assert replay.returncode == 0, replay.stderr
    logged = sum(event.channel == channels.LIDAR for event in lcm.EventLog(str(tmp_path / "run.log")))
    assert f"{logged} scans, {logged} processed, 0 dropped" in replay.stdout
    replayed = read_map(tmp_path / "replay" / "slam.map")
    assert replayed.cells.shape == live.cells.shape
    if logged == processed:
        assert np.array_equal(replayed.cells, live.cells)
    else:   # the logger or SLAM missed a datagram (UDP, a loaded machine): the maps differ by those scans at most
        known = (replayed.cells != 0) | (live.cells != 0)
        assert np.mean(np.sign(replayed.cells[known]) == np.sign(live.cells[known])) > 0.98


def _cells_off_walls(grid, world, start) -> list[tuple[float, float, int]]:
    """(x, y, log-odds) in the world of the occupied map cells more than 20 cm from every wall of the world (a phantom wall of no-returns would lie
    up to 8 m out); the map's frame is the robot's start pose (its odometry's), so the cells are moved into
    the world's frame first."""
    rows, cols = np.nonzero(grid.occupied())
    mx = grid.origin_x_m + (cols + 0.5) * grid.meters_per_cell
    my = grid.origin_y_m + (rows + 0.5) * grid.meters_per_cell
    c, s = np.cos(start.theta), np.sin(start.theta)
    wx, wy = start.x + c * mx - s * my, start.y + s * mx + c * my
    pad = 4   # 20 cm beyond the world's edge count as its edge (the walls of the slits end there)
    near = np.pad(world.swept(world.walls.astype(bool), 0.2), pad, mode="edge")
    i = np.floor((wx - world.origin_x_m) / world.meters_per_cell).astype(int) + pad
    j = np.floor((wy - world.origin_y_m) / world.meters_per_cell).astype(int) + pad
    inside = (i >= 0) & (i < near.shape[1]) & (j >= 0) & (j < near.shape[0])
    off = ~inside
    off[inside] = ~near[j[inside], i[inside]]
    return list(zip(wx[off].round(2), wy[off].round(2), grid.cells[rows[off], cols[off]]))


def test_slam_at_1_hz_with_scans_3_s_late_places_every_scan(stack):
    stack.start_mbot(slam_process(SlamOptions(max_range_m=8.0)))
    stack.start_client("--world", "boxes", "--seed", "2", "--scan-hz", "1", "--late", "3")
    # the robot stands until SLAM has placed a scan: SLAM is up whatever the load, and the scans after it, 3 s
    # late, were taken standing too, so its first map is not made of scans 0.5 rad apart while turning (which
    # left every later pose 0.01-0.03 rad off)
    stack.wait_for_poses(1, 120)
    drive = stack.listener
    # turns and short drives, clear of the walls; the last 3 s of scans are still on their way at the end
    for v, w, seconds in ((0.0, 0.5, 4.0), (0.1, 0.0, 3.0), (0.0, -0.6, 3.0), (0.1, 0.2, 3.0), (0.0, 0.0, 5.0)):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            drive.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(v, w, 0))
            drive.spin(0.1)
    stack.stop("client")
    stack.settle()   # SLAM's last pose and status are in
    status = stack.last_status()
    rms_m, rms_rad, poses = stack.slam_errors()
    # the client starts while SLAM's process may still be importing: a scan taken before SLAM first heard the
    # odometry cannot be placed and is counted as such (once 1 of 20, in a fresh clone's suite); every scan
    # after that is placed, 3 s late as they all are
    startup = status.scans_dropped if status.main_drop_reason == Drop.BEFORE_FIRST_POSE.value else 0
    assert poses >= 10 and status.scans_processed == poses and status.scans_dropped == startup <= 3
    assert rms_m <= 0.02 and rms_rad <= 0.02
