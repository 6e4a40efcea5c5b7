"""The fuzz payload generator itself: it must produce each kind of bad input, deterministically."""

from __future__ import annotations

import math

import pytest

from lcmtypes import lidar_t, robot_path_t
from mbot.runtime import Node, SimRunner, Subscription
from mbot.runtime.validate import first_nonfinite_field
from mbot.testkit.fuzzing import fuzz_payloads


def test_payloads_are_deterministic_per_seed():
    assert list(fuzz_payloads(lidar_t, seed=3, count=50)) == list(fuzz_payloads(lidar_t, seed=3, count=50))
    assert list(fuzz_payloads(lidar_t, seed=3, count=50)) != list(fuzz_payloads(lidar_t, seed=4, count=50))


@pytest.mark.parametrize("msg_type", [lidar_t, robot_path_t])
def test_payloads_include_decodable_nasty_messages_and_undecodable_ones(msg_type):
    decodable, nonfinite, broken = 0, 0, 0
    for data in fuzz_payloads(msg_type, seed=1, count=600):
        try:
            msg = msg_type.decode(data)
        except Exception:
            broken += 1
            continue
        decodable += 1
        arrays = [v for v in vars_of(msg) if isinstance(v, (list, tuple))]
        if first_nonfinite_field(msg) or any(isinstance(x, float) and not math.isfinite(x) for a in arrays for x in a):
            nonfinite += 1
    assert broken > 200 and decodable > 50 and nonfinite > 10


def vars_of(msg):
    return [getattr(msg, s) for s in msg.__slots__]


def test_a_node_fed_every_payload_survives_and_counts_them():
    got = []

    class Scans(Node):
        def subscriptions(self):
            return [Subscription("LIDAR", lidar_t, got.append)]

    with SimRunner([Scans()]) as sim:
        payloads = list(fuzz_payloads(lidar_t, seed=9, count=300))
        for data in payloads:
            sim.publish_raw("LIDAR", data)
        sim.run_for(0.01)
    stats = sim.dispatcher.stats["LIDAR"]
    assert stats.received + stats.malformed == 300 and len(got) == stats.received
