"""The report's tools on the simulated robot: calibration recovers the truth, step test settles, the square
closes, a scenario is deterministic and records every sensor channel."""

from __future__ import annotations

import hashlib
import math
import subprocess
import sys

import lcm
import pytest

from conftest import subprocess_env
from mbot.robot.firmware.calibration import RobotCalibration
from mbot.motion.follower import MotionParams
from mbot.tools.calibrate import calibrate_simulated
from mbot.tools.drive_square import drive_simulated, distance_to_polyline
from mbot.tools.scenario import centred_world, circuit_path, circuit_world, square_path
from mbot.tools import step_test

import numpy as np


def _mbot(*args):
    return subprocess.run([sys.executable, "-m", "mbot.cli", *args], capture_output=True, text=True,
                          env=subprocess_env(), timeout=300)


@pytest.mark.parametrize("seed", [0, 3])
def test_calibration_fit_recovers_the_simulated_robots_true_lines(seed):
    cal = calibrate_simulated(seed, odometry=False)
    assert len(cal.result.duty) == 21 and cal.result.duty[-1] == 1.0
    for side in ("left", "right"):
        fit, true = getattr(cal.fit, side), getattr(cal.truth, side)
        assert fit.slope_duty_per_mps == pytest.approx(true.slope_duty_per_mps, rel=0.005)
        assert fit.intercept_duty == pytest.approx(true.intercept_duty, abs=0.002)
    assert cal.fit.left != cal.fit.right  # each wheel is measured on its own


def test_odometry_calibration_recovers_the_wheel_ratio_and_base():
    cal = calibrate_simulated(2)
    odo, true = cal.odometry, cal.odometry_truth
    assert odo.right_scale / odo.left_scale == pytest.approx(true.right_scale / true.left_scale, abs=2e-4)
    assert abs(true.right_scale / true.left_scale - 1) > 1e-3  # robot 2's wheels differ
    # the effective base is a little wider than the slip-free one: it includes the slip of 1 rad/s turns
    assert 1.0 < odo.wheel_base_m / true.wheel_base_m < 1.015


def test_calibrate_command_writes_a_file_the_firmware_loads(tmp_path):
    out, png = tmp_path / "cal.json", tmp_path / "fig5.png"
    result = _mbot("calibrate", "--seed", "1", "--out", str(out), "--png", str(png), "-q")
    assert result.returncode == 0, result.stderr
    assert "true slope" in result.stdout and png.stat().st_size > 10_000
    loaded = RobotCalibration.load(out)
    assert 0.8 < loaded.motors.left.slope_duty_per_mps < 1.2 and 0.02 < loaded.motors.right.intercept_duty < 0.08
    assert loaded.odometry is not None and 0.15 < loaded.odometry.wheel_base_m < 0.16
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    result = _mbot("firmware", "--calibration", str(bad))
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and "not JSON" in result.stderr


@pytest.mark.parametrize("controller", ["ff-pid", "robot-frame"])
def test_step_test_settles_on_each_step(controller):
    board, factory, calibration = step_test.simulated(seed=0)
    trace = step_test.run_step_test(board, controller, calibration, "forward", factory).arrays()
    t, (left, right) = trace["t_s"], trace["measured_mps"].T
    v = (left + right) / 2
    for t0, t1, target in ((1.5, 2.5, 0.25), (3.5, 4.5, 0.5)):
        window = (t > t0) & (t < t1)
        assert v[window].mean() == pytest.approx(target, abs=0.01)
    assert trace["odometry"][-1, 0] == pytest.approx(0.25 * 2 + 0.5 * 2 + 1.0, abs=0.15)


def test_step_test_png(tmp_path):
    png = tmp_path / "step.png"
    result = _mbot("step-test", "--sequence", "turn", "--png", str(png), "-q")
    assert result.returncode == 0, result.stderr
    assert "3.142 rad/s" in result.stdout and png.stat().st_size > 10_000


def test_square_closes_in_odometry_and_tracks_its_sides():
    result = drive_simulated(1.0, 1, MotionParams(), seed=0)
    assert result.trace.reached
    assert result.odometry.final_error_m < 0.05 and result.odometry.rms_cross_track_m < 0.01
    assert result.truth.rms_cross_track_m < 0.05  # the real robot drifts, a little
    assert 20 < result.odometry.duration_s < 35


def test_distance_to_polyline():
    square = np.array([[0, 0], [1, 0], [1, 1]], float)
    d = distance_to_polyline(np.array([[0.5, 0.1], [1.2, 0.5], [2, 2]]), square)
    assert d == pytest.approx([0.1, 0.2, math.hypot(1, 1)])


def test_square_path_and_circuit_path_close_on_themselves():
    square = square_path(1.0, loops=2)
    assert len(square) == 9 and (square[-1].x, square[-1].y, square[-1].theta) == (0.0, 0.0, 0.0)
    assert square[1].theta == pytest.approx(math.pi / 2)
    circuit = circuit_path()
    assert (circuit[0].x, circuit[0].y) == (circuit[-1].x, circuit[-1].y) == (0.0, 0.0)
    world, start = circuit_world()
    assert all(world.disc_is_free(p.x, p.y, 0.35) for p in circuit)  # 25 cm of room either side


def test_centred_world_puts_the_start_at_the_origin():
    from mbot.robot.sim.worlds import make_world
    world, start = make_world("boxes", 1)
    moved, origin = centred_world(world, start)
    assert (origin.x, origin.y) == (0.0, 0.0) and origin.theta == start.theta
    assert moved.walls.shape == (200, 200) and moved.walls.sum() == world.walls.sum()
    for dx, dy in ((0.3, 0.0), (0.0, -0.7), (1.1, 0.4)):
        assert moved.disc_is_free(dx, dy, 0.1) == world.disc_is_free(start.x + dx, start.y + dy, 0.1)


def test_scenario_is_deterministic_and_records_the_sensor_channels(tmp_path):
    digests, counts = [], {}
    for k in range(2):
        log = tmp_path / f"run{k}.log"
        result = _mbot("scenario", "--drive", "waypoints", "--waypoints", "0.5,0", "--seed", "4", "--duration", "8",
                       "--log", str(log), "-q")
        assert result.returncode == 0, result.stderr
        assert "goal reached" in result.stdout
        digests.append(hashlib.sha256(log.read_bytes()).hexdigest())
    for event in lcm.EventLog(str(log), "r"):
        counts[event.channel] = counts.get(event.channel, 0) + 1
    assert digests[0] == digests[1]
    for channel in ("LIDAR", "ODOMETRY", "MBOT_ENCODERS", "MBOT_IMU", "TRUE_POSE", "MBOT_MOTOR_COMMAND"):
        assert counts.get(channel, 0) > 10, counts


def test_odometry_solve_recovers_exact_geometry_and_refuses_nonsense():
    from mbot.tools.odometry_calibration import ImplausibleCalibration, solve

    k_l, k_r, base = 0.996, 1.004, 0.158  # true rolling scales and base

    def motion(left_m, right_m):  # the gyro's heading change for wheel distances (nominal ticks)
        return left_m, right_m, (k_r * right_m - k_l * left_m) / base

    found = solve([motion(1.0, 1.0), motion(-1.2, 1.2), motion(1.2, -1.2)], nominal_base_m=0.156)
    assert found.right_scale / found.left_scale == pytest.approx(k_r / k_l)
    assert found.wheel_base_m == pytest.approx(base / ((k_l + k_r) / 2))
    stuck_left_encoder = [(0.0, 1.0, 0.0), (0.0, 1.2, 0.0), (0.0, -1.2, 0.0)]
    with pytest.raises(ImplausibleCalibration):
        solve(stuck_left_encoder, nominal_base_m=0.156)
    with pytest.raises(ImplausibleCalibration, match="implausible"):
        solve([motion(1.0, 1.0), motion(-1.2, 1.2), (1.2, -1.2, -3.0)], nominal_base_m=0.156)
