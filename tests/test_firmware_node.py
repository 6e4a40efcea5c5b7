"""The firmware loop on the simulated robot: odometry, watchdog, reset, timesync, a board that goes silent,
and the same loop over the serial protocol on a real pty. The loop's tests run on two boards: the simulated
board, and the BeagleBone backend on the fake rcpy package whose cape is the same simulated robot."""

from __future__ import annotations

import array
import fcntl
import logging
import os
import termios
import time
from contextlib import nullcontext

import pytest

from lcmtypes import mbot_encoder_t, mbot_imu_t, odometry_t, reset_odometry_t, timestamp_t
from mbot import channels
from mbot.robot.firmware.calibration import MotorCalibration
from mbot.robot.firmware.controllers import make_controller
from mbot.robot.firmware.node import FirmwareNode
from mbot.robot.firmware.board_server import BoardServerNode
from mbot.robot.firmware.serial_board import SerialBoard
from mbot.geometry import Pose
from mbot.stack.headless import true_calibration
from mbot.messages import motor_command_to_msg
from mbot.robot.ptyport import PtyPort
from mbot.runtime import SimRunner
from mbot.robot.sim.board import SimBoard
from mbot.robot.sim.nodes import SimRobotNode
from mbot.robot.sim.robot import SimRobot
from mbot.robot.sim.worlds import make_world
from rcpy_rig import fake_rcpy, make_sim_cape


def _robot(seed=0):
    world, start = make_world("convex", seed)
    return SimRobot(world, start_pose=Pose(start.x - 1.0, start.y, 0.0), seed=seed)


def _command(sim, v, w=0.0):
    sim.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(v, w, sim.now_us()))


def _drive(sim, seconds, v, w=0.0):
    for _ in range(round(seconds / 0.05)):
        _command(sim, v, w)
        sim.run_for(0.05)


class _Silentable:
    """A board with a switch that makes it stop answering, as a board whose link died."""

    silent = False

    def __init__(self, board) -> None:
        self.inner = board

    def read(self):
        return None if self.silent else self.inner.read()

    def set_duty(self, left, right):
        self.inner.set_duty(left, right)


@pytest.fixture(params=["sim", "beaglebone"])
def rig(request):
    robot = _robot()
    with fake_rcpy() if request.param == "beaglebone" else nullcontext() as rcpy:
        if rcpy is None:
            board = _Silentable(SimBoard(robot))
        else:
            from mbot.robot.firmware.beaglebone_board import BeagleboneBoard
            rcpy.cape = make_sim_cape(rcpy, robot)
            board = _Silentable(BeagleboneBoard(clock_us=lambda: robot.time_us))
        firmware = FirmwareNode(board, make_controller("ff-pid", true_calibration(robot)))
        with SimRunner([SimRobotNode(robot), firmware]) as sim:
            sim.robot, sim.board, sim.firmware = robot, board, firmware
            sim.odometry = sim.collect(channels.ODOMETRY, odometry_t)
            sim.encoders = sim.collect(channels.MBOT_ENCODERS, mbot_encoder_t)
            sim.imu = sim.collect(channels.MBOT_IMU, mbot_imu_t)
            yield sim


def test_publishes_at_the_loop_rate_with_pi_time(rig):
    rig.run_for(1.0)
    assert 48 <= len(rig.odometry) <= 50 and len(rig.encoders) == len(rig.odometry) == len(rig.imu)
    assert rig.odometry[-1].utime <= rig.now_us() and rig.now_us() - rig.odometry[-1].utime < 20_000
    assert (rig.odometry[-1].x, rig.odometry[-1].y) == (0.0, 0.0)  # no command: the robot stays put


def test_forward_command_drives_odometry_and_matches_the_truth(rig):
    start = rig.robot.pose
    _drive(rig, 2.0, 0.3)
    _drive(rig, 0.5, 0.0)
    true_distance = rig.robot.pose.distance_to(start)
    assert true_distance == pytest.approx(0.6, abs=0.05)
    assert rig.odometry[-1].x == pytest.approx(true_distance, rel=0.02)
    assert sum(e.left_delta for e in rig.encoders) == rig.encoders[-1].leftticks - rig.encoders[0].leftticks + \
        rig.encoders[0].left_delta


def test_watchdog_stops_the_motors_half_a_second_after_the_last_command(rig):
    _drive(rig, 1.0, 0.4)
    assert rig.robot.duty != (0.0, 0.0)
    rig.run_for(0.4)
    assert rig.robot.duty != (0.0, 0.0)
    rig.run_for(0.2)
    assert rig.robot.duty == (0.0, 0.0) and rig.firmware.stats.watchdog_stops == 1
    rig.run_for(1.0)
    assert rig.robot.wheel_speeds_mps == pytest.approx((0.0, 0.0), abs=1e-3)


def test_reset_odometry_sets_the_pose(rig):
    _drive(rig, 1.0, 0.3)
    msg = reset_odometry_t()
    msg.x, msg.y, msg.theta = 1.0, 2.0, 0.5
    rig.publish(channels.RESET_ODOMETRY, msg)
    rig.run_for(0.1)
    assert rig.odometry[-1].x == pytest.approx(1.0, abs=0.05) and rig.odometry[-1].theta == pytest.approx(0.5, abs=0.01)


def test_timesync_shifts_utimes_to_the_pi_clock(rig):
    rig.run_for(0.2)
    msg = timestamp_t()
    msg.utime = rig.now_us() + 5_000_000  # the Pi's clock is 5 s ahead
    rig.publish(channels.MBOT_TIMESYNC, msg)
    rig.run_for(0.2)
    assert rig.odometry[-1].utime - rig.now_us() == pytest.approx(5_000_000, abs=20_000)


def test_silent_board_stops_the_motors_and_is_logged_once(rig, caplog):
    caplog.set_level(logging.INFO, logger="mbot.firmware")
    _command(rig, 0.4)
    rig.run_for(0.3)
    rig.board.silent = True
    count = len(rig.odometry)
    for _ in range(10):
        _command(rig, 0.4)
        rig.run_for(0.05)
    assert rig.robot.duty == (0.0, 0.0) and len(rig.odometry) == count
    assert rig.firmware.stats.board_losses == 1
    assert sum("board stopped answering" in r.message for r in caplog.records) == 1
    rig.board.silent = False
    _drive(rig, 0.5, 0.4)
    assert len(rig.odometry) > count and rig.robot.duty != (0.0, 0.0)
    assert any("board answers again" in r.message for r in caplog.records)


class _ClockedLine:
    """The pty between the board server (its master end) and the SerialBoard (pyserial on its slave) served
    on the simulated clock: before either end reads, wait (in real time, at most `patience_s`) until every
    byte the other end has written so far has reached it. A pty hands bytes over through a kernel worker
    that lags under load; with this, what each step reads depends on the simulated time alone."""

    def __init__(self, pty: PtyPort, link, patience_s: float = 2.0) -> None:
        self.patience_s = patience_s
        self.lags = 0                      # reads that had to wait for the kernel
        self.late = 0                      # reads that waited out `patience_s` (the line lost bytes)
        self._probe = os.open(pty.path, os.O_RDONLY | os.O_NOCTTY | os.O_NONBLOCK)   # counts the slave's input
        self._sent = {"board": 0, "link": 0}
        self._read = {"board": 0, "link": 0}
        pty.read = self._reader("board", pty.read, pty.master_fd)
        pty.write = self._writer("link", pty.write)
        link.read = self._reader("link", link.read, self._probe)
        link.write = self._writer("board", link.write)

    def _reader(self, end: str, read, fd: int):
        def delivered(*args):
            def arrived() -> bool:
                return self._read[end] + _queued(fd) >= self._sent[end]
            if not arrived():
                self.lags += 1
                deadline = time.monotonic() + self.patience_s
                while not arrived() and time.monotonic() < deadline:
                    time.sleep(0.0002)
                self.late += not arrived()
            data = read(*args)
            self._read[end] += len(data)
            return data
        return delivered

    def _writer(self, end: str, write):
        def counted(data: bytes) -> int:
            accepted = write(data)
            self._sent[end] += accepted
            return accepted
        return counted

    def close(self) -> None:
        os.close(self._probe)


def _queued(fd: int) -> int:
    """Bytes waiting to be read on a tty file descriptor."""
    count = array.array("i", [0])
    fcntl.ioctl(fd, termios.FIONREAD, count)
    return count[0]


def test_the_same_loop_drives_the_robot_over_the_serial_protocol_on_a_pty():
    robot = _robot()
    with PtyPort() as pty, SimRunner() as sim:
        board = SerialBoard(pty.path, clock=lambda: sim.now_us() / 1e6)
        line = _ClockedLine(pty, board.link)
        firmware = FirmwareNode(board, make_controller("ff-pid", MotorCalibration()))
        for node in (SimRobotNode(robot), BoardServerNode(SimBoard(robot), pty), firmware):
            sim.add(node)
        odometry = sim.collect(channels.ODOMETRY, odometry_t)
        start = robot.pose
        _drive(sim, 2.0, 0.3)
        board.close()
        line.close()
    # every byte reached the other end before it read (the pty's worker was waited for, never timed out), so
    # the board never looked silent and the loop ran on every sample the board streamed
    assert line.late == 0 and firmware.stats.board_losses == 0
    assert 0 < firmware.stats.steps <= board.decoder.stats.frames
    assert odometry[-1].x == pytest.approx(robot.pose.distance_to(start), rel=0.03)
    assert odometry[-1].x > 0.45
