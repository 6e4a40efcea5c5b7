"""Simulated RPLidar: ranges against known geometry, clockwise angles, beam timing, noise and dropouts,
and the in-process nodes publishing TRUE_POSE and LIDAR on the simulated runner."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from lcmtypes import lidar_t, pose_xyt_t
from mbot import channels
from mbot.geometry import Pose
from mbot.messages import pose_from_msg, scan_from_msg
from mbot.runtime import SimRunner
from mbot.robot.sim.board import SimBoard
from mbot.robot.sim.lidar import LidarParams, LidarSimulator, RotationAssembler
from mbot.robot.sim.nodes import SimLidarNode, SimRobotNode
from mbot.robot.sim.robot import SimRobot, SimRobotParams
from mbot.robot.sim.world import World

EXACT = LidarParams(range_noise_m=0.0, range_noise_fraction=0.0, dropout_probability=0.0)


def box_world(half_m=2.0):
    """A square room whose inner wall faces are at +-half_m around (0, 0)."""
    n = round(2 * half_m / 0.05) + 2
    walls = np.zeros((n, n), bool)
    walls[0, :] = walls[-1, :] = walls[:, 0] = walls[:, -1] = True
    return World(walls, -half_m - 0.05, -half_m - 0.05, 0.05)


def expected_box_range(x, y, world_angle, half_m=2.0):
    c, s = math.cos(world_angle), math.sin(world_angle)
    tx = (math.copysign(half_m, c) - x) / c if abs(c) > 1e-12 else math.inf
    ty = (math.copysign(half_m, s) - y) / s if abs(s) > 1e-12 else math.inf
    return min(tx, ty)


def scans_of(robot, params, seconds, seed=0):
    """Complete rotations while `robot` is stepped (by the caller's duty) for `seconds`."""
    lidar, assembler, scans = LidarSimulator(robot.world, params, seed), RotationAssembler(), []
    for _ in range(round(seconds / 0.01)):
        robot.step(0.01)
        scans += assembler.add(lidar.samples_until(robot.time_us, robot.poses_at))
    return scans


def test_ranges_match_the_geometry_and_angles_grow_clockwise():
    start = Pose(0.3, -0.4, 0.7)
    robot = SimRobot(box_world(), SimRobotParams(), start, seed=0)
    scans = scans_of(robot, EXACT, 1.0)
    assert len(scans) >= 5
    for scan in scans:
        assert np.all(np.diff(scan.thetas_rad) > 0) and 0 <= scan.thetas_rad[0] < 0.05
        assert scan.thetas_rad[-1] < 2 * math.pi
        for r, theta in zip(scan.ranges_m[::7], scan.thetas_rad[::7]):
            # world direction of a beam = pose.theta - theta (SPEC section 3)
            assert r == pytest.approx(expected_box_range(start.x, start.y, start.theta - theta), abs=1e-5)
    # the wall on the robot's left (+90 deg counter-clockwise) is seen a quarter turn before the end
    scan = scans[1]
    left = np.argmin(np.abs(scan.thetas_rad - 1.5 * math.pi))
    assert scan.thetas_rad[left] == pytest.approx(1.5 * math.pi, abs=0.02)
    assert scan.ranges_m[left] == pytest.approx(expected_box_range(start.x, start.y, start.theta + math.pi / 2),
                                                rel=0.03)


def test_beams_are_timed_across_the_rotation():
    params = LidarParams()
    robot = SimRobot(box_world(), SimRobotParams(), Pose(0.0, 0.0, 0.0), seed=0, start_time_us=5_000_000)
    scans = scans_of(robot, params, 3.0)
    counts = [len(s) for s in scans]
    assert 285 <= min(counts) and max(counts) <= 345            # ~2200 / 7 beams, varying a little
    assert len(set(counts)) > 1
    rates = []
    for scan in scans:
        gaps = np.diff(scan.times_us)
        assert scan.utime == scan.times_us[-1] and np.all(gaps > 0)
        assert np.mean(gaps) == pytest.approx(1e6 / params.sample_rate_hz, rel=0.03)
        assert np.std(np.diff(scan.thetas_rad)) > 0                # irregular angles, like a real unit
        rates.append(1e6 / (scan.times_us[-1] - scan.times_us[0]) * (len(scan) - 1) / len(scan))
    assert np.mean(rates) == pytest.approx(params.rotation_hz, rel=0.02)
    assert all(b.times_us[0] > a.times_us[-1] for a, b in zip(scans, scans[1:]))


def test_each_beam_is_cast_from_the_pose_at_its_time():
    # driving straight at the east wall: a beam ahead measures less the later it comes in the rotation
    robot = SimRobot(box_world(), SimRobotParams(), Pose(-1.0, 0.0, 0.0), seed=0)
    robot.set_duty(0.6, 0.6)
    robot.step(1.0)
    params = replace(EXACT, rotation_hz=5.0)
    scans = scans_of(robot, params, 0.6)
    scan = scans[1]
    poses = robot.poses_at(scan.times_us)
    for k in range(0, len(scan), 11):
        x, y, theta = poses[k]
        assert scan.ranges_m[k] == pytest.approx(expected_box_range(x, y, theta - scan.thetas_rad[k]), abs=1e-5)
    ahead_first = expected_box_range(*poses[0, :2], 0.0)
    ahead_last = expected_box_range(*poses[-1, :2], 0.0)
    assert ahead_first - ahead_last == pytest.approx((poses[-1, 0] - poses[0, 0]), abs=1e-6)
    assert ahead_first - ahead_last > 0.08


def test_range_noise_dropouts_and_limits():
    params = LidarParams(range_noise_m=0.003, range_noise_fraction=0.0, dropout_probability=0.05, max_range_m=2.2)
    start = Pose(0.0, 0.0, 0.0)
    robot = SimRobot(box_world(), SimRobotParams(), start, seed=0)
    scans = scans_of(robot, params, 4.0, seed=3)
    errors, returned, total, far = [], 0, 0, 0
    for scan in scans:
        truth = np.array([expected_box_range(0.0, 0.0, -t) for t in scan.thetas_rad])
        in_range = truth <= 2.2
        hit = scan.ranges_m > 0
        assert np.all(scan.intensities[hit] == params.quality) and np.all(scan.intensities[~hit] == 0)
        assert not np.any(hit & ~in_range)                    # corners beyond max range give no return
        far += int(np.sum(~in_range))
        errors += list(scan.ranges_m[hit] - truth[hit])
        returned += int(np.sum(hit))
        total += int(np.sum(in_range))
    assert far > 100
    assert np.mean(errors) == pytest.approx(0.0, abs=5e-4)
    assert np.std(errors) == pytest.approx(0.003, rel=0.1)
    assert 1 - returned / total == pytest.approx(0.05, abs=0.015)

    proportional = LidarParams(range_noise_m=0.0, range_noise_fraction=0.01, dropout_probability=0.0)
    near = SimRobot(box_world(), SimRobotParams(), Pose(1.5, 0.0, 0.0), seed=0)
    scan = scans_of(near, proportional, 0.5)[1]
    truth = np.array([expected_box_range(1.5, 0.0, -t) for t in scan.thetas_rad])
    relative = (scan.ranges_m - truth) / truth
    assert np.std(relative) == pytest.approx(0.01, rel=0.15)


def test_nothing_within_the_minimum_range_is_reported():
    cell = 0.01                     # a round wall 0.12 m away, inside the lidar's 0.15 m blind zone
    centres = (np.arange(40) + 0.5) * cell - 0.2
    walls = np.hypot(*np.meshgrid(centres, centres)) >= 0.12
    world = World(walls, -0.2, -0.2, cell)
    robot = SimRobot(world, SimRobotParams(), Pose(0.0, 0.0, 0.0), seed=0)
    scans = scans_of(robot, EXACT, 0.5)
    assert scans and all(np.all(s.ranges_m == 0) and np.all(s.intensities == 0) for s in scans)


def test_nodes_publish_true_pose_and_lidar_on_the_runners_clock():
    world = box_world()
    robot = SimRobot(world, SimRobotParams(), Pose(0.0, 0.0, 0.0), seed=0)
    robot.set_duty(0.3, 0.5)
    with SimRunner([SimRobotNode(robot), SimLidarNode(robot)]) as runner:
        poses = runner.collect(channels.TRUE_POSE, pose_xyt_t)
        scans = runner.collect(channels.LIDAR, lidar_t)
        start = runner.now_us()
        runner.run_for(2.0)
        reading = SimBoard(robot).read()
    assert len(poses) == 100                                   # 50 Hz
    assert poses[0].utime == start + 20_000 and poses[-1].utime == start + 2_000_000
    last = pose_from_msg(poses[-1])
    assert (last.x, last.y) == pytest.approx((robot.pose.x, robot.pose.y), abs=1e-6)
    assert reading.utime == robot.time_us == start + 2_000_000
    assert 12 <= len(scans) <= 15                             # 7 Hz
    first = scan_from_msg(scans[0])
    assert start <= first.times_us[0] and first.utime <= runner.now_us()
    for msg in scans:
        scan = scan_from_msg(msg)
        assert scan.utime == scan.times_us[-1]
