"""The simulated RPLidar on its own, spoken to through pyserial on a real pseudo-terminal."""

from __future__ import annotations

import time

import pytest
import serial

from mbot.robot.lidar import protocol as rp
from mbot.robot.ptyport import PtyPort
from mbot.runtime import SimRunner
from mbot.robot.sim.lidar import LidarParams
from mbot.robot.sim.nodes import SimRobotNode
from mbot.robot.sim.robot import SimRobot
from mbot.robot.sim.rplidar_device import BOOT_BANNER, RplidarDevice, RplidarDeviceNode, RplidarDeviceParams
from mbot.robot.sim.worlds import make_world


@pytest.fixture
def line():
    """(robot, pty, host-side pyserial port) in the boxes world."""
    world, start = make_world("boxes", 0)
    robot = SimRobot(world, start_pose=start, seed=0)
    pty = PtyPort()
    host = serial.Serial(pty.path, rp.BAUD, timeout=0)
    yield robot, pty, host
    host.close()
    pty.close()


def read_all(host, expected=1, timeout_s=2.0):
    """What the device has sent, waiting until at least `expected` bytes are there and the line is quiet."""
    data = b""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        chunk = host.read(65536)
        data += chunk
        if len(data) >= expected and not chunk:
            time.sleep(0.01)
            if not host.in_waiting:
                break
        time.sleep(0.002)
    return data


def serve(device, robot, start_us, seconds, step_us=5000):
    t = start_us
    for _ in range(round(seconds * 1e6 / step_us)):
        t += step_us
        robot.step(step_us * 1e-6)
        device.service(t)
    return t


def test_answers_info_and_health_and_boots_after_reset(line):
    robot, pty, host = line
    device = RplidarDevice(pty, robot, params=RplidarDeviceParams(health=rp.Health(rp.HEALTH_WARNING, 3)))
    host.write(rp.encode_request(rp.CMD_GET_INFO) + rp.encode_request(rp.CMD_GET_HEALTH))
    time.sleep(0.02)
    t = serve(device, robot, 0, 0.05)
    data = read_all(host, 37)
    assert data == (rp.INFO_DESCRIPTOR.encode() + rp.DeviceInfo().encode()
                    + rp.HEALTH_DESCRIPTOR.encode() + rp.Health(rp.HEALTH_WARNING, 3).encode())
    host.write(rp.encode_request(rp.CMD_RESET))
    time.sleep(0.02)
    serve(device, robot, t, 0.3)
    assert read_all(host, len(BOOT_BANNER)) == BOOT_BANNER


def test_streams_a_paced_scan_and_stops_on_request(line):
    robot, pty, host = line
    device = RplidarDevice(pty, robot, params=RplidarDeviceParams(spin_up_s=0.2))
    host.write(rp.encode_request(rp.CMD_SCAN))
    time.sleep(0.02)
    t = serve(device, robot, 0, 1.2)
    data = read_all(host, device.bytes_sent)
    assert len(data) == device.bytes_sent
    assert data.startswith(rp.SCAN_DESCRIPTOR.encode())
    nodes = [rp.decode_node(data, k) for k in range(7, len(data) - 4, 5)]
    assert all(n is not None for n in nodes)
    assert len(nodes) == pytest.approx(1.0 * LidarParams().sample_rate_hz, rel=0.05)
    assert 0 <= device.nodes_queued - len(nodes) <= 3         # the last ones may still be on their way
    assert sum(n.start for n in nodes) in (6, 7, 8)
    # never faster than the line: 1.2 s at 115200 baud 8N1 is at most 13824 bytes
    assert len(data) <= 1.2 * rp.BAUD / 10
    host.write(rp.encode_request(rp.CMD_STOP))
    time.sleep(0.02)
    serve(device, robot, t, 0.2)
    after = read_all(host, 0, timeout_s=0.2)
    assert len(after) < 200 and not device.scanning          # what was on its way, then quiet


def test_a_stopped_motor_gives_no_nodes_until_it_spins_up(line):
    robot, pty, host = line
    device = RplidarDevice(pty, robot, params=RplidarDeviceParams(motor_on_at_start=False, spin_up_s=0.5))
    host.write(rp.encode_request(rp.CMD_SCAN))
    time.sleep(0.02)
    t = serve(device, robot, 0, 1.0)
    assert device.nodes_queued == 0 and device.scanning
    host.write(rp.motor_pwm_request(660))
    time.sleep(0.02)
    t = serve(device, robot, t, 0.4)
    assert device.motor_on and device.nodes_queued == 0          # still spinning up
    serve(device, robot, t, 0.3)
    assert device.nodes_queued > 300


def test_refuses_a_sample_rate_the_line_cannot_carry(line):
    robot, pty, _ = line
    with pytest.raises(ValueError, match="do not fit 115200 baud"):
        RplidarDevice(pty, robot, LidarParams(sample_rate_hz=4000.0))


def test_device_node_serves_the_line_on_a_runner(line):
    robot, pty, host = line
    device = RplidarDevice(pty, robot)
    host.write(rp.encode_request(rp.CMD_SCAN))
    time.sleep(0.02)
    with SimRunner([SimRobotNode(robot), RplidarDeviceNode(device)]) as runner:
        runner.run_for(1.0)
    data = read_all(host, device.bytes_sent)
    assert data.startswith(rp.SCAN_DESCRIPTOR.encode()) and device.nodes_queued > 1000
    assert len(data) == device.bytes_sent
