"""The MBot control board's framing: layout of a frame, byte-exact round trips of every topic's message,
and resynchronisation after garbage, a lost byte, a failed checksum and an oversized length."""

from __future__ import annotations

import random
import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mbot.robot.bridge import protocol as p

MESSAGES = {
    p.TIMESYNC: p.Timestamp(1_700_000_000_123_456),
    p.ODOMETRY: p.Pose2D(5, 1.5, -2.25, 0.75),
    p.ODOMETRY_RESET: p.Pose2D(6, 0.0, 0.0, 3.0),
    p.VEL_CMD: p.Twist2D(7, 0.25, 0.0, -1.5),
    p.VEL: p.Twist2D(8, -0.5, 0.0, 0.125),
    p.IMU: p.Imu(9, (0.5, -0.25, 1.0), (0.0, 0.125, 9.75), (22.0, 0.5, -45.0), (0.0, 0.0, 3.0),
                 (1.0, 0.0, 0.0, 0.5), 31.5),
    p.ENCODERS: p.Encoders(10, (123456789012, -42, 0), (7, -3, 0), 40_000),
    p.ENCODERS_RESET: p.Encoders(11, (0, 0, 0), (0, 0, 0), 0),
    p.MOTOR_VEL_CMD: p.MotorVel(12, (10.5, -10.5, 0.0)),
    p.MOTOR_VEL: p.MotorVel(13, (1.0, 2.0, 3.0)),
    p.MOTOR_PWM_CMD: p.MotorPwm(14, (0.5, -0.25, 0.0)),
    p.MOTOR_PWM: p.MotorPwm(15, (-1.0, 1.0, 0.0)),
}


def test_every_topic_has_a_message_here():
    assert set(MESSAGES) == set(p.LAYOUTS)


def test_frame_layout_is_sync_version_length_checksum_topic_payload_checksum():
    frame = p.encode(p.TIMESYNC, p.Timestamp(1))
    payload = struct.pack("<q", 1)
    assert frame[:2] == b"\xff\xfe" and frame[2:4] == (8).to_bytes(2, "little")
    assert frame[4] == 255 - (8 + 0) % 256
    assert frame[5:7] == (201).to_bytes(2, "little") and frame[7:15] == payload
    assert frame[15] == 255 - (201 + 0 + sum(payload)) % 256 and len(frame) == 16


@pytest.mark.parametrize("topic", sorted(MESSAGES))
def test_every_message_round_trips_byte_exact(topic):
    frame = p.encode(topic, MESSAGES[topic])
    [(got_topic, payload)] = p.FrameDecoder().feed(frame)
    assert got_topic == topic and p.decode(topic, payload) == MESSAGES[topic]
    assert p.encode(topic, p.decode(topic, payload)) == frame
    assert len(payload) == {p.TIMESYNC: 8, p.IMU: 76, p.ENCODERS: 48, p.ENCODERS_RESET: 48}.get(topic, 20)


def _stream():
    return b"".join(p.encode(t, m) for t, m in MESSAGES.items())


def test_frames_split_at_every_byte_are_reassembled():
    decoder, data = p.FrameDecoder(), _stream()
    frames = [f for b in data for f in decoder.feed(bytes((b,)))]
    assert [t for t, _ in frames] == list(MESSAGES) and decoder.stats.drops == 0


def test_a_lost_byte_costs_only_its_frame():
    frames = [p.encode(t, m) for t, m in MESSAGES.items()]
    broken = frames[3][:10] + frames[3][11:]
    decoder = p.FrameDecoder()
    got = decoder.feed(b"".join(frames[:3]) + broken + b"".join(frames[4:]))
    assert [t for t, _ in got] == [t for k, t in enumerate(MESSAGES) if k != 3]
    assert decoder.stats.bad_checksum >= 1


def test_a_flipped_payload_bit_fails_the_checksum_and_the_next_frame_survives():
    a, b = p.encode(p.VEL, MESSAGES[p.VEL]), p.encode(p.IMU, MESSAGES[p.IMU])
    bad = bytearray(a)
    bad[9] ^= 0x04
    decoder = p.FrameDecoder()
    assert [t for t, _ in decoder.feed(bytes(bad) + b)] == [p.IMU]
    assert decoder.stats.bad_checksum == 1


def test_an_oversized_length_with_a_good_header_checksum_is_dropped():
    length = (p.MAX_PAYLOAD_BYTES + 1).to_bytes(2, "little")
    fake = b"\xff\xfe" + length + bytes((p.checksum(length),)) + b"\x01\x02"
    decoder = p.FrameDecoder()
    assert [t for t, _ in decoder.feed(fake + p.encode(p.VEL, MESSAGES[p.VEL]))] == [p.VEL]
    assert decoder.stats.oversized == 1


def test_payloads_that_do_not_fit_their_topic_are_refused():
    with pytest.raises(p.ProtocolError, match="unknown topic id 99"):
        p.decode(99, b"")
    with pytest.raises(p.ProtocolError, match="expected 20"):
        p.decode(p.ODOMETRY, bytes(19))
    with pytest.raises(p.ProtocolError, match="non-finite"):
        p.decode(p.VEL, struct.pack("<qfff", 1, float("nan"), 0.0, 0.0))


@given(st.lists(st.binary(max_size=40), max_size=12), st.integers(0, 10_000))
def test_garbage_between_frames_never_hides_a_good_frame(garbage, seed):
    rng = random.Random(seed)
    frames = [p.encode(t, m) for t, m in MESSAGES.items()]
    cleaned = [g.replace(b"\xff", b"\x00") for g in garbage]   # no sync byte: it could eat a frame's start
    data = b"".join(g + f for g, f in zip(cleaned + [b""] * len(frames), frames))
    decoder, got, k = p.FrameDecoder(), [], 0
    while k < len(data):
        n = rng.randint(1, 50)
        got += decoder.feed(data[k:k + n])
        k += n
    assert [t for t, _ in got] == list(MESSAGES)
    assert decoder.stats.skipped_bytes == sum(len(g) for g in cleaned[:len(frames)])
