"""The lidar driver's serial input fuzzed on a real pty: garbage of every kind between the nodes, lost bytes,
fake descriptors, node-shaped junk, short silences; every scan it makes stays sane, it recovers when the
line is clean again, and a head that never comes round cannot grow a rotation without bound."""

from __future__ import annotations

import random

import numpy as np

from mbot.robot.lidar import protocol as rp
from mbot.robot.lidar.driver import RplidarDriverParams, State
from mbot.testkit.lidar_bench import Bench, assert_sane, junk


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
