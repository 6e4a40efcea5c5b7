"""The bridge against the emulated MBot control board on a real pty: byte-exact frames both ways, every
drive mode, time sync, the watchdogs, and faults (garbage, a lost byte, a failed checksum, unknown topic
ids, oversized lengths, a silent board, a board that reboots): counted, never an exception."""

from __future__ import annotations

import logging
import subprocess
import sys

import pytest
from hypothesis import given
from hypothesis import strategies as st

from conftest import subprocess_env
from lcmtypes import mbot_encoder_t, mbot_imu_t, odometry_t, reset_odometry_t
from mbot import channels
from mbot.robot.bridge import protocol as p
from mbot.robot.bridge.node import BridgeNode, BridgeParams
from mbot.robot.firmware.serial_link import SerialLink
from mbot.geometry import Pose
from mbot.stack.headless import true_calibration
from mbot.messages import motor_command_to_msg
from mbot.robot.ptyport import PtyPort
from mbot.runtime import SimRunner
from mbot.robot.sim.nodes import SimRobotNode
from mbot.robot.sim.pico_board import PicoBoardNode
from mbot.robot.sim.robot import SimRobot
from mbot.robot.sim.worlds import make_world

BOARD_TOPICS = {p.ENCODERS, p.ODOMETRY, p.IMU, p.VEL, p.MOTOR_VEL, p.MOTOR_PWM}


class Tap:
    """A byte port that keeps a copy of everything read through it and written to it."""

    def __init__(self, port) -> None:
        self.port, self.got, self.sent = port, bytearray(), bytearray()

    def read(self) -> bytes:
        data = self.port.read()
        self.got += data
        return data

    def write(self, data: bytes) -> int:
        self.sent += data
        return self.port.write(data)


@pytest.fixture
def make_rig():
    opened = []

    def make(drive="body"):
        world, start = make_world("convex", 0)
        robot = SimRobot(world, start_pose=Pose(start.x - 1.0, start.y, 0.0), seed=0)
        pty = PtyPort()
        sim = SimRunner()
        link = SerialLink(pty.path, clock=lambda: sim.now_us() / 1e6)
        board_tap, host_tap = Tap(pty), Tap(link)
        board = PicoBoardNode(robot, board_tap, true_calibration(robot))
        bridge = BridgeNode(host_tap, BridgeParams(drive=drive), true_calibration(robot))
        for node in (SimRobotNode(robot), board, bridge):
            sim.add(node)
        sim.robot, sim.board, sim.bridge, sim.board_tap, sim.host_tap, sim.link = \
            robot, board, bridge, board_tap, host_tap, link
        sim.odometry = sim.collect(channels.ODOMETRY, odometry_t)
        sim.encoders = sim.collect(channels.MBOT_ENCODERS, mbot_encoder_t)
        sim.imu = sim.collect(channels.MBOT_IMU, mbot_imu_t)
        opened.append((sim, link, pty))
        return sim

    yield make
    for sim, link, pty in opened:
        sim.close()
        link.close()
        pty.close()


def _drive(sim, seconds, v, w=0.0):
    for _ in range(round(seconds / 0.05)):
        sim.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(v, w, sim.now_us()))
        sim.run_for(0.05)


def _frames(data: bytes) -> list[tuple[int, bytes]]:
    decoder = p.FrameDecoder()
    frames = decoder.feed(bytes(data))
    assert decoder.stats.drops == 0 and decoder.stats.skipped_bytes == 0
    return frames


def _reencoded(frames) -> bytes:
    return b"".join(p.encode(topic, p.decode(topic, payload)) for topic, payload in frames)


@pytest.mark.parametrize("drive, topic", [("body", p.VEL_CMD), ("wheels", p.MOTOR_VEL_CMD),
                                          ("pwm", p.MOTOR_PWM_CMD)])
def test_each_drive_mode_moves_the_robot_and_every_frame_round_trips_byte_exact(make_rig, drive, topic):
    rig = make_rig(drive)
    start = rig.robot.pose
    _drive(rig, 2.0, 0.3)
    _drive(rig, 0.5, 0.0)
    moved = rig.robot.pose.distance_to(start)
    assert moved == pytest.approx(0.6, abs=0.12 if drive == "pwm" else 0.06)
    assert rig.odometry[-1].x == pytest.approx(moved, abs=0.03) and abs(rig.odometry[-1].y) < 0.03
    # board -> host: what the board wrote arrived unchanged, and decoding then encoding gives it back
    assert bytes(rig.host_tap.got) == bytes(rig.board_tap.sent)
    board_frames = _frames(rig.host_tap.got)
    assert {t for t, _ in board_frames} == BOARD_TOPICS
    assert _reencoded(board_frames) == bytes(rig.host_tap.got)
    # host -> board: the same for timesync and the motor commands
    assert bytes(rig.board_tap.got) == bytes(rig.host_tap.sent)
    host_frames = _frames(rig.board_tap.got)
    assert {t for t, _ in host_frames} == {p.TIMESYNC, topic}
    assert _reencoded(host_frames) == bytes(rig.board_tap.got)
    assert rig.bridge.decoder.stats.drops == 0 and rig.board.stats.unknown_topics == 0


def test_resets_sent_to_the_board_round_trip_and_take_effect(make_rig):
    rig = make_rig()
    _drive(rig, 1.0, 0.3)
    _drive(rig, 1.0, 0.0)       # standing still: the ticks stay where the reset puts them
    before = len(rig.board_tap.got)
    reset_odom = p.encode(p.ODOMETRY_RESET, p.Pose2D(rig.now_us(), 1.0, -2.0, 0.5))
    reset_enc = p.encode(p.ENCODERS_RESET, p.Encoders(rig.now_us(), (1000, -1000, 0), (0, 0, 0), 0))
    rig.link.write(reset_odom + reset_enc)
    rig.run_for(0.01)
    got = bytes(rig.board_tap.got[before:])
    assert reset_odom + reset_enc in got
    assert rig.board.odometry[:2] == pytest.approx((1.0, -2.0), abs=0.02)
    rig.run_for(0.1)
    last = p.decode(p.ENCODERS, _frames_of(rig.host_tap.got, p.ENCODERS)[-1])
    assert abs(last.ticks[0] - 1000) < 5 and abs(last.ticks[1] + 1000) < 5


def _frames_of(data, topic):
    return [payload for t, payload in p.FrameDecoder().feed(bytes(data)) if t == topic]


def test_published_values_are_on_the_pi_clock_and_in_our_conventions(make_rig):
    rig = make_rig()
    _drive(rig, 1.0, 0.0, 1.0)   # turn counter-clockwise in place
    assert rig.now_us() - rig.odometry[-1].utime < 50_000
    assert rig.odometry[-1].theta > 0.5 and rig.imu[-1].tb_angles[2] > 0.5 and rig.imu[-1].gyro[2] > 0.3
    e = rig.encoders[-1]
    assert e.leftticks < 0 < e.rightticks    # left wheel backward, right forward
    assert 24 <= len(rig.odometry) <= 26     # the board's 25 Hz


def test_watchdog_stops_the_robot_and_a_lost_host_stops_the_board(make_rig, caplog):
    rig = make_rig()
    _drive(rig, 1.0, 0.4)
    rig.run_for(0.3)
    assert rig.robot.duty != (0.0, 0.0)
    rig.run_for(0.6)
    assert rig.bridge.stats.watchdog_stops == 1
    rig.run_for(0.5)
    assert rig.robot.wheel_speeds_mps == pytest.approx((0.0, 0.0), abs=0.02)
    _drive(rig, 0.5, 0.4)
    rig.remove(rig.bridge)       # the host process died: no timesync, no commands
    rig.run_for(0.8)
    assert rig.board.comms_ok and rig.robot.duty != (0.0, 0.0)   # it holds the last command ...
    rig.run_for(0.5)
    assert not rig.board.comms_ok and rig.robot.duty == (0.0, 0.0)  # ... until 1 s without timesync


def test_garbage_lost_bytes_bad_checksums_unknown_topics_and_oversized_lengths_are_counted(make_rig):
    rig = make_rig()
    _drive(rig, 0.5, 0.3)
    board, stats = rig.board, rig.bridge.decoder.stats
    board.inject_garbage(bytes(range(0, 250, 3)) * 3)
    _drive(rig, 0.2, 0.3)
    board.drop_bytes(1)
    _drive(rig, 0.2, 0.3)
    board.corrupt_next_frame()
    _drive(rig, 0.2, 0.3)
    board.inject_garbage(p.encode_frame(250, b"hello") + p.encode_frame(p.ODOMETRY, bytes(5)))
    _drive(rig, 0.2, 0.3)
    length = (5000).to_bytes(2, "little")
    board.inject_garbage(b"\xff\xfe" + length + bytes((p.checksum(length),)) + b"\xd2\x00")
    count = len(rig.odometry)
    _drive(rig, 0.5, 0.3)
    # the lost byte fails its checksum, or (a lost 0xFF before a sync byte) passes it with a shifted payload
    # that the bridge finds implausible
    assert stats.skipped_bytes > 0 and stats.bad_checksum + rig.bridge.stats.implausible_frames >= 2
    assert stats.oversized == 1
    assert rig.bridge.stats.unknown_topics == 1 and rig.bridge.stats.bad_payloads == 1
    assert len(rig.odometry) - count >= 11           # frames kept coming, 25 Hz
    steps = [abs(b.x - a.x) for a, b in zip(rig.odometry, rig.odometry[1:])]
    assert max(steps) < 0.05                          # no odometry jump from a damaged frame


def test_a_silent_board_is_logged_once_and_noticed_again(make_rig, caplog):
    caplog.set_level(logging.INFO, logger="mbot.bridge")
    rig = make_rig()
    _drive(rig, 0.5, 0.2)
    rig.board.go_silent(1.5)
    count = len(rig.odometry)
    _drive(rig, 1.4, 0.2)
    assert len(rig.odometry) == count and rig.bridge.stats.board_losses == 1
    assert sum("no frame from the board" in r.message for r in caplog.records) == 1
    _drive(rig, 0.5, 0.2)
    assert len(rig.odometry) > count and any("board answers again" in r.message for r in caplog.records)


def test_a_board_that_reboots_costs_no_odometry_jump(make_rig):
    rig = make_rig()
    start = rig.robot.pose
    _drive(rig, 1.5, 0.3)
    rig.board.reboot(boot_s=2.0)
    _drive(rig, 2.5, 0.3)
    _drive(rig, 0.5, 0.0)
    assert rig.board.stats.reboots == 1
    assert rig.bridge.stats.odometry_rebases == 1 and rig.bridge.stats.encoder_rebases == 1
    steps = [abs(b.x - a.x) for a, b in zip(rig.odometry, rig.odometry[1:])]
    assert max(steps) < 0.05
    moved = rig.robot.pose.distance_to(start)
    assert moved > 0.55 and rig.odometry[-1].x == pytest.approx(moved, abs=0.06)
    ticks = [e.leftticks for e in rig.encoders]
    assert all(b >= a for a, b in zip(ticks, ticks[1:]))   # cumulative ticks carried on


def test_reset_odometry_moves_the_published_frame(make_rig):
    rig = make_rig()
    _drive(rig, 1.0, 0.3)
    _drive(rig, 1.0, 0.0)
    msg = reset_odometry_t()
    msg.x, msg.y, msg.theta = 1.0, 2.0, 0.5
    rig.publish(channels.RESET_ODOMETRY, msg)
    rig.run_for(0.1)
    assert (rig.odometry[-1].x, rig.odometry[-1].y, rig.odometry[-1].theta) == \
        pytest.approx((1.0, 2.0, 0.5), abs=0.02)


def test_bridge_on_a_missing_port_is_one_line():
    out = subprocess.run([sys.executable, "-m", "mbot.cli", "bridge", "--port", "/nonexistent/ttyACM0"],
                         capture_output=True, text=True, env=subprocess_env(), timeout=60)
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1
    assert "cannot open board port /nonexistent/ttyACM0" in out.stderr


class _Bytes:
    """An in-memory byte port: what the test puts in is read by the bridge; what it writes is kept."""

    def __init__(self) -> None:
        self.incoming, self.sent = bytearray(), bytearray()

    def read(self) -> bytes:
        data, self.incoming[:] = bytes(self.incoming), b""
        return data

    def write(self, data: bytes) -> int:
        self.sent += data
        return len(data)


@given(st.lists(st.one_of(st.binary(max_size=60), st.sampled_from(sorted(p.LAYOUTS)).map(
    lambda t: p.encode_frame(t, bytes(p.LAYOUTS[t].fmt.size)))), max_size=40))
def test_any_byte_soup_from_the_board_is_counted_never_raised(pieces):
    port = _Bytes()
    with SimRunner() as sim:       # strict: any exception in the bridge fails the test
        bridge = BridgeNode(port)
        sim.add(bridge)
        for piece in pieces:
            port.incoming += piece
            sim.run_for(0.01)
    assert bridge.decoder.stats.frames <= len(pieces)


def test_a_clock_that_steps_back_is_followed_after_a_second():
    port = _Bytes()
    with SimRunner() as sim:
        bridge = BridgeNode(port)
        sim.add(bridge)
        odometry = sim.collect(channels.ODOMETRY, odometry_t)

        def feed(utimes):
            for utime in utimes:
                port.incoming += p.encode(p.ODOMETRY, p.Pose2D(utime, 0.0, 0.0, 0.0))
                sim.run_for(0.04)

        feed(range(10_000_000, 10_400_000, 40_000))           # 10 frames
        feed(range(5_000_000, 5_000_000 + 30 * 40_000, 40_000))   # the clock went back 5 s
    assert bridge.stats.stale_frames == 25
    assert [m.utime for m in odometry[10:]] == list(range(5_000_000 + 24 * 40_000, 5_000_000 + 30 * 40_000, 40_000))
