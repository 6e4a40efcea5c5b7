"""The RPLidar protocol module: request framing, descriptors, payloads, nodes, and the resyncing node parser."""

from __future__ import annotations

import numpy as np
import pytest

from mbot.robot.lidar import protocol as rp


def test_requests_and_the_request_parser_round_trip():
    assert rp.encode_request(rp.CMD_SCAN) == b"\xa5\x20"
    pwm = rp.motor_pwm_request(660)
    assert pwm[:5] == bytes((0xA5, 0xF0, 0x02, 660 & 0xFF, 660 >> 8))
    assert pwm[5] == 0xA5 ^ 0xF0 ^ 0x02 ^ (660 & 0xFF) ^ (660 >> 8)
    with pytest.raises(ValueError):
        rp.encode_request(rp.CMD_STOP, b"\x01")
    parser = rp.RequestParser()
    corrupt = bytearray(rp.motor_pwm_request(0))
    corrupt[-1] ^= 0xFF
    stream = b"junk" + rp.encode_request(rp.CMD_GET_HEALTH) + bytes(corrupt) + pwm + rp.encode_request(rp.CMD_STOP)
    requests = []
    for k in range(0, len(stream), 3):                 # arriving in pieces
        requests += parser.feed(stream[k:k + 3])
    assert [r.command for r in requests] == [rp.CMD_GET_HEALTH, rp.CMD_SET_MOTOR_PWM, rp.CMD_STOP]
    assert requests[1].payload == (660).to_bytes(2, "little")
    assert parser.bad_checksums == 1 and parser.skipped_bytes >= 4


def test_descriptors_and_payloads_are_the_spec_bytes():
    assert rp.SCAN_DESCRIPTOR.encode() == bytes.fromhex("a55a0500004081")
    assert rp.HEALTH_DESCRIPTOR.encode() == bytes.fromhex("a55a0300000006")
    assert rp.INFO_DESCRIPTOR.encode() == bytes.fromhex("a55a1400000004")
    for descriptor in rp.KNOWN_DESCRIPTORS.values():
        assert rp.Descriptor.decode(descriptor.encode()) == descriptor
    assert rp.Descriptor.decode(b"\xa5\x5b" + bytes(5)) is None
    health = rp.Health(rp.HEALTH_WARNING, 0x1234)
    assert health.encode() == b"\x01\x34\x12" and rp.Health.decode(health.encode()) == health
    info = rp.DeviceInfo(serial_number=bytes(range(100, 116)))
    assert len(info.encode()) == 20 and rp.DeviceInfo.decode(info.encode()) == info
    buffer = b"\x00\xa5\x5a" + rp.HEALTH_DESCRIPTOR.encode() + b"xyz"
    assert rp.find_descriptor(buffer, rp.TYPE_HEALTH) == 3 and rp.find_descriptor(buffer, rp.TYPE_SCAN) == -1


def test_nodes_round_trip_with_the_protocols_resolution():
    rng = np.random.default_rng(0)
    n = 500
    angles = rng.uniform(0, 360, n)
    mm = rng.uniform(0, 12000, n)
    mm[::17] = 0.0
    quality = rng.integers(0, 64, n)
    starts = rng.random(n) < 0.1
    data = rp.encode_nodes(angles, mm, quality, starts)
    assert len(data) == 5 * n
    for k in range(n):
        node = rp.decode_node(data, 5 * k)
        assert node.start == starts[k] and node.quality == quality[k]
        assert node.angle_deg == pytest.approx(angles[k] % 360, abs=1 / 128 + 1e-9) or angles[k] > 359.99
        assert node.distance_mm == pytest.approx(mm[k], abs=0.125 + 1e-9)
        b0, b1 = data[5 * k], data[5 * k + 1]
        assert (b0 & 1) != ((b0 >> 1) & 1) and b1 & 1       # S and !S differ; the check bit is set
    broken = bytearray(data[:5])
    broken[1] &= 0xFE
    assert rp.decode_node(broken) is None
    broken = bytearray(data[:5])
    broken[0] ^= 0x02
    assert rp.decode_node(broken) is None


def _rotations(count=3, beams=300):
    angles = np.concatenate([np.linspace(0.3, 359.0, beams) for _ in range(count)])
    starts = np.zeros(angles.size, bool)
    starts[::beams] = True
    mm = 1000 + 500 * np.sin(np.radians(angles))
    return angles, mm, starts, rp.encode_nodes(angles, mm, np.full(angles.size, 47), starts)


def test_parser_reads_a_clean_stream_in_any_chunks():
    angles, mm, starts, data = _rotations()
    parser = rp.NodeStreamParser()
    nodes = []
    rng = np.random.default_rng(1)
    k = 0
    while k < len(data):
        step = int(rng.integers(1, 40))
        chunk = data[k:k + step]
        got = parser.feed(chunk)
        # a node's last byte is in this chunk, or (while the lock was being confirmed) in an earlier one
        assert all(-20 < index < len(chunk) for _, index in got)
        nodes += [n for n, _ in got]
        k += step
    assert len(nodes) == angles.size and parser.resyncs == 0
    assert [n.start for n in nodes] == list(starts)
    assert np.allclose([n.distance_mm for n in nodes], mm, atol=0.13)


def test_parser_resynchronises_after_garbage_and_a_lost_byte():
    angles, mm, _, data = _rotations()
    garbage = bytes(np.random.default_rng(2).integers(0, 256, 37, dtype=np.uint8))
    cut = 5 * 200
    lost = 5 * 500 + 2
    stream = data[:cut] + garbage + data[cut:lost] + data[lost + 1:]
    parser = rp.NodeStreamParser()
    nodes = [n for n, _ in parser.feed(stream)]
    assert parser.resyncs >= 1
    assert angles.size - 6 <= len(nodes) <= angles.size
    good = {(round(a * 64) % 23040, round(d * 4)) for a, d in zip(angles, mm)}
    fake = [n for n in nodes if (round(n.angle_deg * 64), round(n.distance_mm * 4)) not in good]
    assert len(fake) <= 1                                    # at most a node faked at the seam


def test_random_bytes_almost_never_look_like_a_scan():
    noise = bytes(np.random.default_rng(3).integers(0, 256, 200_000, dtype=np.uint8))
    parser = rp.NodeStreamParser()
    nodes = parser.feed(noise)
    assert len(nodes) < 10                                    # of 40000 node-sized slices
