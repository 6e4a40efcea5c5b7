"""The BeagleBone Blue backend on the fake rcpy package: channel map and polarities, rcpy's units, the IMU
configuration, a DMP that stops answering, and `mbot firmware --board beaglebone` as a real process (with
the fake rcpy on PYTHONPATH, and without rcpy: one line, status 2)."""

from __future__ import annotations

import math
import signal
import subprocess
import sys

import pytest

from conftest import subprocess_env
from lcmtypes import mbot_imu_t, odometry_t
from mbot import channels
from mbot.errors import UserError
from mbot.robot.firmware.beaglebone_board import RCPY_MISSING, BeagleboneBoard, BeagleboneParams
from mbot.robot.firmware.calibration import BoardWiring, RobotCalibration
from mbot.robot.firmware.controllers import make_controller
from mbot.robot.firmware.node import FirmwareNode
from mbot.geometry import Pose
from mbot.stack.headless import true_calibration
from mbot.messages import motor_command_to_msg
from mbot.runtime import SimRunner
from mbot.robot.sim.nodes import SimRobotNode
from mbot.robot.sim.robot import SimRobot
from mbot.robot.sim.worlds import make_world
from mbot.testkit.livebus import Listener
from rcpy_rig import FAKE_RCPY, fake_rcpy, make_sim_cape

CROSSED = BoardWiring(left_motor_channel=3, right_motor_channel=1, left_encoder_channel=4, right_encoder_channel=2,
                      left_motor_polarity=-1, right_motor_polarity=1, left_encoder_polarity=-1,
                      right_encoder_polarity=1, imu_yaw_polarity=-1)


def test_channels_polarities_and_units_follow_the_wiring():
    with fake_rcpy() as rcpy:
        rcpy.cape.counts.update({4: -120, 2: 75})
        rcpy.cape.imu_samples = [{"accel": (0.1, 0.2, 9.8), "gyro": (0.0, 0.0, 90.0), "quat": (1, 0, 0, 0),
                                  "tb": (0.01, 0.02, 0.5), "temp": 31.5}]
        board = BeagleboneBoard(BeagleboneParams(wiring=CROSSED), clock_us=lambda: 1234)
        reading = board.read()
        board.set_duty(0.25, -0.5)
        assert (reading.utime, reading.left_ticks, reading.right_ticks) == (1234, 120, 75)
        assert reading.gyro_radps == pytest.approx((0.0, 0.0, -math.pi / 2))
        assert reading.tb_angles_rad == pytest.approx((0.01, 0.02, -0.5))
        assert reading.accel_mps2 == pytest.approx((0.1, 0.2, 9.8)) and reading.temp_c == 31.5
        assert reading.mag == (0.0, 0.0, 0.0)       # magnetometer off by default
        assert rcpy.cape.duties == {3: -0.25, 1: -0.5}
        assert rcpy.cape.state == rcpy.RUNNING
        assert rcpy.cape.imu_config == {"enable_dmp": True, "dmp_sample_rate": 200, "enable_magnetometer": False}
        board.set_duty(float("nan"), 7.0)           # a corrupt command: NaN stops, the rest is clamped
        assert rcpy.cape.duties == {3: 0.0, 1: 1.0}
        board.close()
        assert rcpy.cape.duties == {3: 0.0, 1: 0.0}


def test_wiring_round_trips_through_the_calibration_file_and_is_checked(tmp_path):
    path = tmp_path / "cal.json"
    RobotCalibration(wiring=CROSSED).save(path)
    assert RobotCalibration.load(path).wiring == CROSSED
    path.write_text(path.read_text().replace('"left_motor_polarity": -1', '"left_motor_polarity": 2'))
    with pytest.raises(UserError, match="wiring.left_motor_polarity = 2"):
        RobotCalibration.load(path)
    with fake_rcpy(), pytest.raises(UserError, match="channels 1..4"):
        BeagleboneBoard(BeagleboneParams(wiring=BoardWiring(left_motor_channel=0)))


def test_a_dmp_that_stops_answering_stops_the_motors_until_it_answers_again():
    world, start = make_world("convex", 0)
    robot = SimRobot(world, start_pose=Pose(start.x - 1.0, start.y, 0.0), seed=0)
    with fake_rcpy() as rcpy:
        cape = rcpy.cape = make_sim_cape(rcpy, robot)
        board = BeagleboneBoard(BeagleboneParams(imu_timeout_s=0.02), clock_us=lambda: robot.time_us)
        firmware = FirmwareNode(board, make_controller("ff-pid", true_calibration(robot)))
        with SimRunner([SimRobotNode(robot), firmware]) as sim:
            odometry = sim.collect(channels.ODOMETRY, odometry_t)

            def drive(seconds):
                for _ in range(round(seconds / 0.05)):
                    sim.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(0.3, 0.0, sim.now_us()))
                    sim.run_for(0.05)

            drive(0.5)
            assert robot.duty != (0.0, 0.0)
            cape.hang.set()
            drive(0.3)
            count = len(odometry)
            drive(0.2)
            assert robot.duty == (0.0, 0.0) and len(odometry) == count
            assert firmware.stats.board_losses == 1 and board.imu_timeouts > 0
            cape.hang.clear()
            cape.released.set()
            drive(0.5)
            assert len(odometry) > count and robot.duty != (0.0, 0.0)
        board.close()


def _firmware(lcm_url, env):
    return subprocess.Popen([sys.executable, "-m", "mbot.cli", "firmware", "--board", "beaglebone",
                             "--lcm-url", lcm_url], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env)


def test_firmware_process_runs_on_the_fake_rcpy_and_stops_cleanly(lcm_url):
    proc = _firmware(lcm_url, subprocess_env(PYTHONPATH=f"{FAKE_RCPY}:{subprocess_env()['PYTHONPATH']}"))
    listener = Listener(lcm_url)
    try:
        assert listener.spin_until(lambda: len(listener.on("MBOT_IMU")) >= 5 or proc.poll() is not None, 60)
        assert proc.poll() is None
        imu = mbot_imu_t.decode(listener.on("MBOT_IMU")[-1])
        assert imu.temp == 25.0 and imu.accel[2] == pytest.approx(9.81)
        assert listener.on("ODOMETRY") and listener.on("MBOT_ENCODERS")
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    assert "Traceback" not in out


def test_without_rcpy_the_firmware_says_what_to_install_in_one_line(lcm_url):
    proc = _firmware(lcm_url, subprocess_env())
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert out.strip().splitlines() == [f"mbot firmware: error: {RCPY_MISSING}"]


def test_a_failing_imu_read_is_a_silent_board_counted_and_logged_once(caplog):
    with fake_rcpy() as rcpy:
        board = BeagleboneBoard(clock_us=lambda: 1)
        good = rcpy.cape.imu_read

        def failing():
            raise rcpy.mpu9250.error("Failed to read IMU")

        rcpy.cape.imu_read = failing
        assert board.read() is None and board.read() is None
        assert board.imu_errors == 2
        assert sum("IMU read failed" in r.message for r in caplog.records) == 1
        rcpy.cape.imu_read = good
        assert board.read() is not None
