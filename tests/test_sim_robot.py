"""Simulated robot physics: kinematics, motors, encoders, IMU, slip, collisions, determinism."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from mbot.geometry import Pose
from mbot.robot.params import RobotParams
from mbot.robot.sim.board import SimBoard
from mbot.robot.sim.encoders import EncoderParams
from mbot.robot.sim.motors import MotorParams
from mbot.robot.sim.robot import SimRobot, SimRobotParams
from mbot.robot.sim.slip import SlipParams
from mbot.robot.sim.world import CARPET, SurfacePatch, World

GEOMETRY = RobotParams()
IDEAL = SimRobotParams(
    motors=MotorParams(slope_spread=0.0, intercept_spread=0.0, time_constant_spread=0.0),
    slip=SlipParams(accel_slip_per_mps2=0.0, turn_slip_at_ref=0.0, wheel_spread=0.0),
    wheel_diameter_bias=0.0, wheel_diameter_spread=0.0, wheel_base_spread=0.0)
M, B, TAU = 0.95, 0.05, 0.08


def open_room(size_m=8.0, patches=()):
    """An empty square room of `size_m` with a one-cell wall around it, centred on (0, 0)."""
    n = round(size_m / 0.05)
    walls = np.zeros((n, n), bool)
    walls[0, :] = walls[-1, :] = walls[:, 0] = walls[:, -1] = True
    return World(walls, -size_m / 2, -size_m / 2, 0.05, patches)


def duty_for(speed_mps, slope=M, intercept=B):
    return math.copysign(slope * abs(speed_mps) + intercept, speed_mps) if speed_mps else 0.0


def lagged_distance(speed, t, tau=TAU):
    """Distance covered from rest by a first-order lag toward `speed`."""
    return speed * (t - tau * (1 - math.exp(-t / tau)))


def test_straight_line_distance_follows_the_wheel_speeds():
    robot = SimRobot(open_room(), IDEAL, Pose(-3.0, 0.5, 0.0), seed=1)
    robot.set_duty(duty_for(0.4), duty_for(0.4))
    robot.step(2.0)
    pose = robot.pose
    assert pose.x == pytest.approx(-3.0 + lagged_distance(0.4, 2.0), abs=1e-9)
    assert pose.y == pytest.approx(0.5, abs=1e-12) and pose.theta == pytest.approx(0.0, abs=1e-12)
    assert pose.utime == robot.time_us == 2_000_000
    assert robot.body_velocity[0] == pytest.approx(0.4, rel=1e-6)


def test_turning_in_place_and_on_an_arc():
    spin = SimRobot(open_room(), IDEAL, Pose(0.0, 0.0, 0.3), seed=1)
    spin.set_duty(duty_for(-0.2), duty_for(0.2))
    spin.step(1.0)
    rate = 0.4 / GEOMETRY.wheel_base_m
    assert spin.heading_change_rad == pytest.approx(lagged_distance(rate, 1.0), rel=1e-9)
    assert math.hypot(spin.pose.x, spin.pose.y) < 1e-9

    arc = SimRobot(open_room(), IDEAL, Pose(0.0, 0.0, 0.0), seed=1)
    arc.set_duty(duty_for(0.2), duty_for(0.4))
    radius = GEOMETRY.wheel_base_m / 2 * (0.4 + 0.2) / (0.4 - 0.2)   # same lag on both wheels: a true circle
    for _ in range(60):
        arc.step(0.05)
        assert math.hypot(arc.pose.x, arc.pose.y - radius) == pytest.approx(radius, abs=1e-9)
    assert arc.heading_change_rad > math.pi   # more than half way round


def test_motor_lag_dead_band_and_saturation():
    robot = SimRobot(open_room(), SimRobotParams(), Pose(0.0, 0.0, 0.0), seed=3)
    (left, right) = robot.left.motor, robot.right.motor
    assert left != right
    assert 0.9 < left.slope_duty_per_mps / M < 1.1 and 0.7 < left.intercept_duty / B < 1.3
    robot.set_duty(0.6, 0.6)
    robot.step(left.time_constant_s)
    lag = 1 - math.exp(-robot.time_us * 1e-6 / left.time_constant_s)       # 63% (to the microsecond)
    assert robot.wheel_speeds_mps[0] == pytest.approx(lag * left.steady_speed_mps(0.6), rel=1e-9)
    robot.step(1.0)
    assert robot.wheel_speeds_mps[1] == pytest.approx(right.steady_speed_mps(0.6), rel=1e-4)
    assert right.steady_speed_mps(0.6) == pytest.approx((0.6 - right.intercept_duty) / right.slope_duty_per_mps)

    still = SimRobot(open_room(), SimRobotParams(), Pose(0.0, 0.0, 0.0), seed=3)
    still.set_duty(0.9 * still.left.motor.intercept_duty, -0.9 * still.right.motor.intercept_duty)
    still.step(2.0)
    assert still.encoder_ticks == (0, 0) and still.pose.x == 0.0 and still.pose.theta == 0.0

    assert left.steady_speed_mps(1.7) == left.steady_speed_mps(1.0) == pytest.approx((1 - left.intercept_duty)
                                                                                     / left.slope_duty_per_mps)
    assert left.steady_speed_mps(-3.0) == -left.steady_speed_mps(1.0)
    robot.set_duty(float("nan"), 2.0)
    assert robot.duty == (0.0, 1.0)


def test_encoder_ticks_are_integers_consistent_with_the_distance_rolled():
    robot = SimRobot(open_room(), IDEAL, Pose(-3.0, 0.0, 0.0), seed=0)
    robot.set_duty(duty_for(0.5), duty_for(0.5))
    previous = robot.encoder_ticks
    for _ in range(50):
        robot.step(0.02)
        ticks = robot.encoder_ticks
        assert all(isinstance(t, int) for t in ticks) and ticks[0] >= previous[0]
        previous = ticks
    distance = robot.pose.x + 3.0
    expected = distance / GEOMETRY.meters_per_tick
    assert abs(previous[0] - expected) < 1.0 and previous[0] == previous[1]

    coarse = SimRobot(open_room(), replace(IDEAL, encoders=EncoderParams(ticks_per_wheel_rev=1520.0)),
                      Pose(-3.0, 0.0, 0.0), seed=0)
    coarse.set_duty(duty_for(0.5), duty_for(0.5))
    coarse.step(1.0)
    assert coarse.encoder_ticks[0] == pytest.approx(previous[0] * 1520 / 1560, abs=1.0)

    backward = SimRobot(open_room(), IDEAL, Pose(0.0, 0.0, 0.0), seed=0)
    backward.set_duty(duty_for(-0.3), duty_for(-0.3))
    backward.step(0.5)
    assert backward.encoder_ticks[0] < 0 and backward.pose.x < 0


def test_gyro_bias_shows_in_a_still_robot_and_drifts_the_integrated_heading():
    robot = SimRobot(open_room(), SimRobotParams(), Pose(0.0, 0.0, 1.0), seed=5)
    gyro_z, headings = [], []
    for _ in range(2000):               # 20 s at 100 Hz, motors off
        robot.step(0.01)
        sample = robot.imu_sample()
        gyro_z.append(sample.gyro_radps[2])
        headings.append(sample.tb_angles_rad[2])
    bias = robot.imu.bias_radps[2]
    assert abs(bias) > 3e-4                        # this robot's bias is well above what averaging leaves
    assert np.mean(gyro_z) == pytest.approx(bias, abs=3e-4)
    assert np.std(gyro_z) == pytest.approx(robot.params.imu.gyro_noise_sd_radps, rel=0.1)
    assert headings[-1] == pytest.approx(bias * 20.0, abs=0.01)
    assert robot.heading_change_rad == 0.0
    assert sample.accel_mps2[2] == pytest.approx(9.81, abs=0.2) and 20 < sample.temp_c < 45


def test_gyro_follows_a_turn_that_the_encoders_overstate():
    """The seed's rapid-turn test (Table VIII): 1 m at 0.55 m/s, then a quarter turn at pi rad/s."""
    half_base = GEOMETRY.wheel_base_m / 2
    errors_odometry, errors_gyro = [], []
    for seed in range(3):
        robot = SimRobot(open_room(), SimRobotParams(), Pose(-3.0, 0.0, 0.0), seed=seed)
        (ml, bl), (mr, br) = robot.true_calibration()
        robot.set_duty(duty_for(0.55, ml, bl), duty_for(0.55, mr, br))
        robot.step(1 / 0.55)
        ticks0, true0, gyro0 = robot.encoder_ticks, robot.heading_change_rad, robot.imu_sample().tb_angles_rad[2]
        robot.set_duty(duty_for(-math.pi * half_base, ml, bl), duty_for(math.pi * half_base, mr, br))
        robot.step(0.5)
        robot.set_duty(0.0, 0.0)
        robot.step(0.5)
        ticks1 = robot.encoder_ticks
        true_turn = robot.heading_change_rad - true0
        odometry_turn = ((ticks1[1] - ticks0[1]) - (ticks1[0] - ticks0[0])) * GEOMETRY.meters_per_tick \
            / GEOMETRY.wheel_base_m
        gyro_turn = robot.imu_sample().tb_angles_rad[2] - gyro0
        assert 1.2 < true_turn < 1.7
        errors_odometry.append(abs(odometry_turn - true_turn))
        errors_gyro.append(abs(gyro_turn - true_turn))
        assert odometry_turn > true_turn * 1.03              # slip: the encoders count more turn than happened
    assert np.mean(errors_odometry) > 5 * np.mean(errors_gyro)


def test_a_carpet_patch_slows_the_motors_and_slips_the_wheels():
    carpet = SurfacePatch(-4.0, -4.0, 4.0, 4.0, CARPET)
    results = {}
    for name, patches in (("floor", ()), ("carpet", (carpet,))):
        robot = SimRobot(open_room(patches=patches), SimRobotParams(), Pose(-3.0, 0.0, 0.0), seed=2)
        robot.set_duty(0.4, 0.4)
        robot.step(1.0)
        start_ticks, path = sum(robot.encoder_ticks) / 2, 0.0
        for _ in range(300):
            before = robot.pose
            robot.step(0.01)
            path += before.distance_to(robot.pose)
        rolled = (sum(robot.encoder_ticks) / 2 - start_ticks) * GEOMETRY.meters_per_tick
        results[name] = path / rolled, rolled
    assert results["floor"][0] == pytest.approx(1.0, abs=0.01)
    assert results["carpet"][0] == pytest.approx(1.0 - CARPET.slip_fraction, abs=0.01)
    assert results["carpet"][1] == pytest.approx(CARPET.motor_gain * results["floor"][1], rel=0.01)


def test_collision_stops_the_robot_at_the_wall_and_counts_once_per_contact():
    robot = SimRobot(open_room(size_m=4.0), SimRobotParams(), Pose(1.0, 0.0, 0.0), seed=0)
    wall_x = 2.0 - 0.05                              # inner face of the east wall
    robot.set_duty(0.5, 0.5)
    robot.step(3.0)                                  # reaches the wall after ~0.5 s and keeps pushing
    assert robot.pose.x == pytest.approx(wall_x - GEOMETRY.robot_radius_m, abs=2e-3)
    assert robot.pose.x < wall_x - GEOMETRY.robot_radius_m
    assert robot.collisions == 1 and robot.in_contact
    assert robot.body_velocity[0] == pytest.approx(0.0, abs=1e-6)
    pushing_ticks = robot.encoder_ticks[0]
    robot.step(0.5)
    assert robot.encoder_ticks[0] > pushing_ticks + 500    # the wheels spin against the wall
    robot.set_duty(-0.4, -0.4)
    robot.step(1.0)
    assert not robot.in_contact and robot.pose.x < wall_x - 0.3
    robot.set_duty(0.5, 0.5)
    robot.step(2.0)
    assert robot.collisions == 2


def test_same_seed_same_robot_and_different_seed_different_robot():
    def run(seed):
        robot = SimRobot(open_room(), SimRobotParams(), Pose(0.0, 0.0, 0.0), seed=seed)
        readings = []
        for k in range(100):
            robot.set_duty(0.3 + 0.5 * math.sin(k / 10), 0.4)
            robot.step(0.01)
            readings.append(SimBoard(robot).read())
        return robot, readings

    a, ra = run(7)
    b, rb = run(7)
    c, _ = run(8)
    assert a.pose == b.pose and ra == rb
    assert a.left != c.left and a.pose != c.pose


def test_true_calibration_is_what_a_duty_sweep_measures():
    """The seed's calibration (section II.A.1): hold a duty, wait 1 s, count ticks for 1 s, fit a line."""
    for ticks_per_rev in (1560.0, 1520.0):
        params = replace(SimRobotParams(), encoders=EncoderParams(ticks_per_wheel_rev=ticks_per_rev))
        robot = SimRobot(open_room(), params, Pose(0.0, 0.0, 0.0), seed=11)
        duties, speeds = [], []
        for duty in np.arange(0.2, 1.0001, 0.1):
            robot.set_duty(duty, duty)
            robot.step(1.0)
            t0 = robot.encoder_ticks
            robot.step(1.0)
            t1 = robot.encoder_ticks
            duties.append(duty)
            speeds.append([(t1[k] - t0[k]) * GEOMETRY.meters_per_tick for k in (0, 1)])
            robot.set_duty(0.0, 0.0)
            robot.step(0.5)
            robot = SimRobot(open_room(), params, Pose(0.0, 0.0, 0.0), seed=11)   # back in the middle
        speeds = np.array(speeds)
        for k, (slope, intercept) in enumerate(robot.true_calibration()):
            fit_slope, fit_intercept = np.polyfit(speeds[:, k], duties, 1)
            assert fit_slope == pytest.approx(slope, rel=0.01)
            assert fit_intercept == pytest.approx(intercept, abs=0.005)


def test_a_sagging_battery_slows_the_robot():
    sag = replace(SimRobotParams(), motors=replace(MotorParams(), battery_sag_per_s=0.01))
    fresh = SimRobot(open_room(), SimRobotParams(), Pose(0.0, 0.0, 0.0), seed=4)
    tired = SimRobot(open_room(), sag, Pose(0.0, 0.0, 0.0), seed=4)
    for robot in (fresh, tired):
        robot.set_duty(0.8, -0.8)                  # spin in place so that the room is big enough
        robot.step(30.0)
    assert tired.wheel_speeds_mps[0] == pytest.approx(0.7 * fresh.wheel_speeds_mps[0], rel=0.01)


def test_pose_history_interpolates_between_substeps():
    robot = SimRobot(open_room(), IDEAL, Pose(0.0, 0.0, 0.0), seed=0, start_time_us=1_000)
    robot.set_duty(-0.4, 0.4)
    robot.step(1.0)
    then = robot.pose
    robot.step(0.004)
    poses = robot.poses_at(np.array([then.utime, then.utime + 1_000, robot.time_us, robot.time_us + 10**6, 0]))
    assert poses[0, 0] == then.x and poses[0, 2] == pytest.approx(robot.heading_change_rad - 0.004 *
                                                                   robot.body_velocity[1], abs=1e-6)
    assert poses[1, 2] == pytest.approx(0.75 * poses[0, 2] + 0.25 * poses[2, 2], rel=1e-6)
    assert poses[3, 2] == poses[2, 2] == robot.heading_change_rad    # after the newest pose: the newest
    assert poses[4, 2] == 0.0                                        # before the oldest: the oldest
