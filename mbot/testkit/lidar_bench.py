"""The RPLidar driver against the simulated RPLidar on a real pseudo-terminal, on one simulated clock, and bad
input for that line (for the lidar tests and the fuzz benchmark)."""

from __future__ import annotations

import math
import random
import time

import numpy as np
import serial

from mbot.robot.lidar import protocol as rp
from mbot.robot.lidar.driver import RplidarDriver, RplidarDriverParams
from mbot.robot.ptyport import PtyPort
from mbot.robot.sim.lidar import LidarParams
from mbot.robot.sim.robot import SimRobot
from mbot.robot.sim.rplidar_device import RplidarDevice, RplidarDeviceParams
from mbot.robot.sim.worlds import make_world

STEP_US = 10_000


class CountingSerial:
    """A pyserial port that counts what it has read, so the test knows when the line has drained; `unplug`
    makes it fail as pyserial does when a USB adapter is pulled out."""

    def __init__(self, path: str) -> None:
        self.serial = serial.Serial(path, rp.BAUD, timeout=0)
        self.bytes_read = 0
        self.unplugged = False

    def unplug(self) -> None:
        self.unplugged = True

    def read(self, n: int) -> bytes:
        if self.unplugged:
            raise serial.SerialException("device reports readiness to read but returned no data")
        data = self.serial.read(n)
        self.bytes_read += len(data)
        return data

    def __getattr__(self, name):
        return getattr(self.serial, name)

    def __setattr__(self, name, value):
        if name in ("serial", "bytes_read", "unplugged"):
            object.__setattr__(self, name, value)
        else:
            setattr(self.serial, name, value)


class Bench:
    """A simulated robot with its lidar on a pty and the driver on the other end, on one clock."""

    def __init__(self, device_params=RplidarDeviceParams(), driver_params=RplidarDriverParams(), robot_duty=(0.0, 0.0),
                 lidar_params=LidarParams()):
        world, start = make_world("boxes", 3)
        self.robot = SimRobot(world, start_pose=start, seed=0)
        self.robot.set_duty(*robot_duty)
        self.pty = PtyPort()
        self.device = RplidarDevice(self.pty, self.robot, lidar_params, device_params, seed=1)
        self.ports: list[CountingSerial] = []
        self._written_at_open = 0
        self.driver = RplidarDriver(self._open, driver_params)
        self.now_us = 0
        self.scans = []
        self.driver.start(self.now_us)

    def _open(self):
        self.ports.append(CountingSerial(self.pty.path))
        self._written_at_open = self.device.bytes_sent       # pyserial flushes what came before it opened
        return self.ports[-1]

    def _line_drained(self) -> bool:
        """Everything the device wrote since the port opened has reached the driver's side."""
        port = self.driver.port
        return port.bytes_read + port.in_waiting >= self.device.bytes_sent - self._written_at_open

    def run(self, seconds: float) -> list:
        new = []
        for _ in range(round(seconds * 1e6 / STEP_US)):
            self.now_us += STEP_US
            self.robot.step(STEP_US * 1e-6)
            self.device.service(self.now_us)
            deadline = time.monotonic() + 2.0
            while self.driver.port is not None and not self._line_drained() and time.monotonic() < deadline:
                time.sleep(0.0002)
            new += self.driver.poll(self.now_us)
        self.scans += new
        return new

    def close(self):
        self.driver.close()
        self.pty.close()


MAX_RANGE_M = 0xFFFF / 4 / 1000   # the protocol's largest distance


def junk(rng: random.Random) -> bytes:
    """One piece of bad input for the line, of a kind chosen at random."""
    kind = rng.randrange(6)
    if kind == 0:                      # noise
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 200)))
    if kind == 1:                      # descriptors, known and unknown, with any length
        word = rng.randrange(2**32)
        return bytes((rp.SYNC, rp.SYNC2)) + word.to_bytes(4, "little") + bytes((rng.choice([0x81, 0x04, 0x06, 0x00]),))
    if kind == 2:                      # nodes that pass the check bits, at angles and ranges of any value
        n = rng.randrange(1, 40)
        return rp.encode_nodes(np.array([rng.uniform(0, 360) for _ in range(n)]),
                               np.array([rng.choice([0.0, 1.0, 65535 / 4, rng.uniform(0, 16000)]) for _ in range(n)]),
                               np.array([rng.randrange(64) for _ in range(n)]),
                               np.array([rng.random() < 0.3 for _ in range(n)]))
    if kind == 3:                      # a health or info answer nobody asked for
        return rng.choice([rp.HEALTH_DESCRIPTOR.encode() + rp.Health(2, 7).encode(),
                           rp.INFO_DESCRIPTOR.encode() + rp.DeviceInfo().encode()])
    if kind == 4:                      # runs of sync bytes
        return bytes([rp.SYNC]) * rng.randrange(1, 30)
    return bytes([0x00] * rng.randrange(1, 50))


def assert_sane(scan) -> None:
    """Assert that a scan the driver made from a fuzzed line is still one sound rotation."""
    n = len(scan)
    assert scan.ranges_m.shape == scan.thetas_rad.shape == scan.times_us.shape == scan.intensities.shape == (n,)
    assert 100 <= n <= RplidarDriverParams().max_beams
    assert np.isfinite(scan.ranges_m).all() and (scan.ranges_m >= 0).all() and (scan.ranges_m <= MAX_RANGE_M).all()
    assert np.isfinite(scan.thetas_rad).all() and (scan.thetas_rad >= 0).all() and (scan.thetas_rad < 2 * math.pi).all()
    # one rotation's span (a junk node that passed for a beam may put its time a little out of order)
    assert scan.times_us.max() - scan.times_us.min() < 1_000_000 and scan.utime == scan.times_us[-1]
