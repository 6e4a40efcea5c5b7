"""The board link's framing: round trips, CRC, and resynchronisation after garbage or a lost byte."""

from __future__ import annotations

import random

from hypothesis import given, strategies as st

from mbot.robot.firmware.serial_protocol import (READING, SET_DUTY, FrameDecoder, crc16, decode_duty, decode_reading,
                                           encode_duty, encode_reading)
from mbot.robot.board import BoardReading


def _reading(k: int) -> BoardReading:
    return BoardReading(utime=1_000_000 + k, left_ticks=-5 * k, right_ticks=7 * k, gyro_radps=(0.0, 0.5, -1.25),
                        accel_mps2=(9.75, 0.0, 0.25), mag=(1.0, 2.0, 3.0), tb_angles_rad=(0.0, 0.0, 0.5 * k),
                        temp_c=25.5)


def test_crc_is_ccitt_false():
    assert crc16(b"123456789") == 0x29B1
    assert crc16(b"") == 0xFFFF


def test_reading_and_duty_round_trip():
    frames = FrameDecoder().feed(encode_reading(_reading(3)) + encode_duty(0.25, -1.0))
    assert [t for t, _ in frames] == [READING, SET_DUTY]
    assert decode_reading(frames[0][1]) == _reading(3)
    assert decode_duty(frames[1][1]) == (0.25, -1.0)


def test_frames_split_across_reads_are_reassembled():
    data = b"".join(encode_reading(_reading(k)) for k in range(5))
    decoder, out = FrameDecoder(), []
    for i in range(0, len(data), 3):
        out += decoder.feed(data[i:i + 3])
    assert [decode_reading(p).utime for _, p in out] == [1_000_000 + k for k in range(5)]


def test_lost_byte_costs_only_its_frame():
    frames = [encode_reading(_reading(k)) for k in range(6)]
    damaged = frames[2][:30] + frames[2][31:]
    decoder = FrameDecoder()
    out = decoder.feed(b"".join(frames[:2]) + damaged + b"".join(frames[3:]))
    assert [decode_reading(p).utime - 1_000_000 for _, p in out] == [0, 1, 3, 4, 5]
    assert decoder.stats.frames == 5


def test_flipped_bit_fails_the_crc():
    frame = bytearray(encode_duty(0.5, 0.5))
    frame[6] ^= 0x10
    decoder = FrameDecoder()
    assert decoder.feed(bytes(frame) + encode_duty(0.1, 0.2)) == [(SET_DUTY, encode_duty(0.1, 0.2)[4:-2])]
    assert decoder.stats.bad_crc == 1


@given(st.lists(st.binary(max_size=40), min_size=4, max_size=4), st.integers(0, 2**32))
def test_garbage_between_frames_never_hides_a_good_frame(garbage, seed):
    rng = random.Random(seed)
    frames = [encode_reading(_reading(k)) for k in range(4)]
    # a false start inside the garbage costs one byte, so it can never swallow the real frame after it
    data = b"".join(g + f for g, f in zip(garbage, frames))
    decoder, out = FrameDecoder(), []
    cut = sorted(rng.sample(range(len(data)), min(5, len(data))))
    for a, b in zip([0, *cut], [*cut, len(data)]):
        out += decoder.feed(data[a:b])
    utimes = [decode_reading(p).utime for t, p in out if t == READING]
    assert utimes == [1_000_000 + k for k in range(4)]
