"""The lidar driver's serial input fuzzed on a real pty: garbage of every kind between the nodes, lost bytes,
fake descriptors, node-shaped junk, short silences; every scan it makes stays sane, it recovers when the
line is clean again, and a head that never comes round cannot grow a rotation without bound."""

from __future__ import annotations

import math
import random

import numpy as np

from mbot.robot.lidar import protocol as rp
from mbot.robot.lidar.driver import RplidarDriverParams, State
from test_lidar_driver import Bench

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
    n = len(scan)
    assert scan.ranges_m.shape == scan.thetas_rad.shape == scan.times_us.shape == scan.intensities.shape == (n,)
    assert 100 <= n <= RplidarDriverParams().max_beams
    assert np.isfinite(scan.ranges_m).all() and (scan.ranges_m >= 0).all() and (scan.ranges_m <= MAX_RANGE_M).all()
    assert np.isfinite(scan.thetas_rad).all() and (scan.thetas_rad >= 0).all() and (scan.thetas_rad < 2 * math.pi).all()
    # one rotation's span (a junk node that passed for a beam may put its time a little out of order)
    assert scan.times_us.max() - scan.times_us.min() < 1_000_000 and scan.utime == scan.times_us[-1]


def test_every_scan_stays_sane_under_a_fuzzed_line_and_the_driver_recovers():
    rng = random.Random(5)
    bench = Bench()
    try:
        bench.run(2.0)
        assert bench.driver.state is State.SCANNING
        faults = 0
        for step in range(300):   # 3 s of a bad line
            roll = rng.random()
            if roll < 0.3:
                bench.device.inject_garbage(junk(rng))
            elif roll < 0.4:
                bench.device.drop_bytes(rng.randrange(1, 12))
            elif roll < 0.41:
                bench.device.go_silent(rng.uniform(0.05, 0.3))
            faults += roll < 0.41
            bench.run(0.01)
        for scan in bench.scans:
            assert_sane(scan)
        during = len(bench.scans)
        clean = bench.run(2.0)
        assert faults > 100 and len(clean) >= 8 and all(len(s) > 250 for s in clean[-3:])
        for scan in clean:
            assert_sane(scan)
        assert bench.driver.nodes.resyncs > 10 and during > 0
    finally:
        bench.close()


def test_a_head_that_never_comes_round_cannot_grow_a_rotation_without_bound():
    bench = Bench(driver_params=RplidarDriverParams(max_beams=1500))
    try:
        bench.run(2.0)
        bench.device.scanning = False   # the device's own nodes stop; the stalled head's take over
        n = 4000
        stuck = rp.encode_nodes(np.where(np.arange(n) % 2, 10.5, 10.0), np.full(n, 1000.0), np.full(n, 40),
                                np.zeros(n, bool))
        for k in range(40):
            bench.device.inject_garbage(stuck[k * 500:(k + 1) * 500])
            bench.run(0.05)
            assert len(bench.driver.rotation.beams or []) <= 1500
        assert bench.driver.stats.dropped_rotations >= 2
    finally:
        bench.close()
