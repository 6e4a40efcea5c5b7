"""The RPLidar driver against the simulated RPLidar on a real pseudo-terminal, through pyserial.

Both ends run on one simulated clock: each step the device writes what its line carried, the test waits
until the kernel has moved those bytes to the driver's side, then the driver polls. So the tests see the
real byte stream (garbage, lost bytes, silences) without depending on wall-clock timing.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np
import pytest
import serial

from mbot.robot.lidar import protocol as rp
from mbot.robot.lidar.driver import RplidarDriver, RplidarDriverParams, State
from mbot.robot.sim.rplidar_device import RplidarDeviceParams
from mbot.testkit.lidar_bench import STEP_US, Bench


@pytest.fixture
def bench():
    made = []

    def make(**kwargs):
        made.append(Bench(**kwargs))
        return made[-1]

    yield make
    for b in made:
        b.close()


def _true_samples(device):
    """All samples the device streamed: (times, angles in degrees as sent, ranges in mm as sent)."""
    times = np.concatenate([s.times_us for s in device.sent_samples])
    angles = np.concatenate([np.round(np.degrees(s.angles_rad) * 64) % 23040 / 64 for s in device.sent_samples])
    ranges = np.concatenate([np.round(s.ranges_m * 4000) / 4 for s in device.sent_samples])
    return times, angles, ranges


def test_handshake_then_one_scan_per_rotation_matching_what_the_device_sent(bench):
    b = bench()
    b.run(2.5)
    assert b.device.commands[:5] == [rp.CMD_SET_MOTOR_PWM, rp.CMD_STOP, rp.CMD_GET_INFO, rp.CMD_GET_HEALTH,
                                     rp.CMD_SCAN]
    assert b.driver.info == rp.DeviceInfo() and b.driver.health == rp.Health()
    assert b.driver.state == State.SCANNING and b.device.motor_on
    assert 13 <= len(b.scans) <= 16                           # 7 Hz after a 0.3 s spin-up
    times, angles, ranges = _true_samples(b.device)
    for scan in b.scans:
        assert 290 <= len(scan) <= 345 and scan.utime == scan.times_us[-1]
        assert np.all(np.diff(scan.thetas_rad) > 0) and scan.thetas_rad[0] < math.radians(3)
        first = int(np.argmin(np.abs(times - scan.times_us[0])))
        index = first + np.arange(len(scan))                     # no loss: the beams are the device's, in order
        assert np.allclose(np.degrees(scan.thetas_rad), angles[index], atol=1e-3)
        assert np.allclose(scan.ranges_m * 1000, ranges[index], atol=1e-3)
        timing_error_us = scan.times_us - times[index]
        assert np.max(np.abs(timing_error_us)) < 1500            # beam times from byte arrival: within 1.5 ms
    assert b.driver.nodes.resyncs == 0


def test_garbage_and_lost_bytes_cost_a_few_beams_not_the_scan(bench, caplog):
    b = bench()
    b.run(1.5)
    before = len(b.scans)
    b.device.inject_garbage(b"\x00\xff\xa5\x5a garbage \x13\x37" * 3)
    b.run(0.3)
    b.device.drop_bytes(1)
    b.run(0.3)
    b.device.drop_bytes(7)
    b.run(0.6)
    assert b.driver.nodes.resyncs >= 2
    assert len(b.scans) - before >= 8                          # 1.2 s at 7 Hz: no rotation lost
    lengths = [len(s) for s in b.scans[before:]]
    assert min(lengths) >= 280
    assert b.driver.stats.silences == 0


def test_a_silent_lidar_is_reported_once_and_recovers_when_it_talks_again(bench, caplog):
    caplog.set_level(logging.INFO, logger="mbot.lidar")
    b = bench()
    b.run(1.5)
    b.device.go_silent(3.0)
    b.run(2.9)
    silent_scans = len(b.scans)
    assert b.driver.state == State.WAIT_SCAN
    assert [r.message for r in caplog.records].count(
        "the lidar is silent (no data for 1.0 s while scanning); asking again every 1.0 s") == 1
    assert b.device.commands.count(rp.CMD_SCAN) == 1            # the requests went unheard
    b.run(1.5)
    assert b.driver.state == State.SCANNING and len(b.scans) >= silent_scans + 8
    assert any("talking again" in r.message for r in caplog.records)
    assert b.driver.stats.silences == 1


def test_a_lidar_that_comes_back_not_scanning_is_started_again(bench):
    b = bench()
    b.run(1.0)
    b.device.go_silent(1.5, forget=True)
    b.run(3.0)
    assert b.device.commands.count(rp.CMD_SCAN) >= 2           # the driver re-sent SCAN after the silence
    assert b.driver.state == State.SCANNING
    assert b.scans[-1].utime > b.now_us - 300_000


def test_a_health_error_resets_the_lidar(bench):
    b = bench(device_params=RplidarDeviceParams(health=rp.Health(rp.HEALTH_ERROR, 7)))
    b.run(0.3)
    assert b.driver.health == rp.Health(rp.HEALTH_ERROR, 7) and rp.CMD_RESET in b.device.commands
    b.device.health = rp.Health()
    b.run(2.5)
    assert b.driver.state == State.SCANNING and b.scans


def test_the_motor_is_switched_by_request_on_a_port_without_dtr(bench):
    b = bench(device_params=RplidarDeviceParams(motor_on_at_start=False))
    b.run(1.5)
    assert b.device.motor_on and b.scans
    b.driver.close()
    time.sleep(0.05)
    b.device.service(b.now_us + STEP_US)
    assert b.device.commands[-2:] == [rp.CMD_STOP, rp.CMD_SET_MOTOR_PWM]
    assert not b.device.motor_on and not b.device.scanning


def test_beams_follow_the_moving_robot(bench):
    b = bench(robot_duty=(-0.6, 0.6))                          # spinning in place
    b.run(1.5)
    scan = b.scans[-1]
    poses = b.robot.poses_at(scan.times_us)
    for k in range(0, len(scan), 23):
        if scan.ranges_m[k] == 0:
            continue
        x, y, theta = poses[k]
        truth = b.robot.world.raycast(np.array([x]), np.array([y]), np.array([theta - scan.thetas_rad[k]]), 12.0)
        # the beam's time is within 1.5 ms, the robot turns ~8 rad/s: allow the range change that makes
        assert scan.ranges_m[k] == pytest.approx(truth[0], abs=0.02 + 0.03 * truth[0])


def test_an_unopenable_port_is_retried(caplog):
    attempts = []

    def refuse():
        attempts.append(1)
        raise serial.SerialException("no such device")

    driver = RplidarDriver(refuse, RplidarDriverParams(retry_period_s=0.5))
    driver.start(0)
    for t in range(0, 2_100_000, 10_000):
        assert driver.poll(t) == []
    assert len(attempts) == 5 and driver.state == State.CLOSED
    assert sum("cannot open the lidar's port" in r.message for r in caplog.records) == 1


def test_a_slow_motor_spin_up_is_not_taken_for_silence(bench):
    b = bench(device_params=RplidarDeviceParams(spin_up_s=2.0))
    b.run(3.0)
    assert b.driver.stats.silences == 0 and b.device.commands.count(rp.CMD_SCAN) == 1
    assert b.scans and b.scans[0].times_us[0] > 2_000_000


def test_a_failed_port_is_reopened_and_the_scan_restarted(bench, caplog):
    b = bench()
    b.run(1.0)
    b.ports[-1].unplug()
    b.run(0.5)
    assert b.driver.state == State.CLOSED and b.driver.stats.port_failures == 1
    failed_at = len(b.scans)
    b.run(2.0)
    assert len(b.ports) == 2 and b.driver.state == State.SCANNING and len(b.scans) >= failed_at + 8
    assert b.device.commands.count(rp.CMD_SCAN) == 2
    assert sum("port failed" in r.message for r in caplog.records) == 1
