"""The firmware's serial link to the motor/sensor board: framed binary messages with a CRC-16
(docs/SERIAL_PROTOCOL.md). Pure bytes in, bytes out; no I/O here."""

from __future__ import annotations

import struct
from dataclasses import dataclass

from mbot.robot.board import BoardReading

SYNC = b"\xaa\x55"
HEADER_BYTES = 4   # sync (2), type (1), payload length (1)
CRC_BYTES = 2

SET_DUTY = 0x01    # host -> board: float32 left, float32 right duty in [-1, 1]
READING = 0x02     # board -> host: one sensor sample

_DUTY = struct.Struct("<ff")
_READING = struct.Struct("<qii3f3f3f3ff")


def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (polynomial 0x1021, initial 0xFFFF, no reflection, no final xor)."""
    crc = 0xFFFF
    for byte in data:
        crc = ((crc << 8) & 0xFFFF) ^ _CRC_TABLE[(crc >> 8) ^ byte]
    return crc


def encode_frame(frame_type: int, payload: bytes) -> bytes:
    if not 0 <= frame_type <= 0xFF or len(payload) > 0xFF:
        raise ValueError(f"frame type {frame_type} or payload of {len(payload)} bytes out of range")
    body = bytes((frame_type, len(payload))) + payload
    return SYNC + body + crc16(body).to_bytes(2, "little")


def encode_duty(left: float, right: float) -> bytes:
    return encode_frame(SET_DUTY, _DUTY.pack(left, right))


def decode_duty(payload: bytes) -> tuple[float, float]:
    return _DUTY.unpack(payload)


def encode_reading(reading: BoardReading) -> bytes:
    return encode_frame(READING, _READING.pack(reading.utime, reading.left_ticks, reading.right_ticks,
                                               *reading.gyro_radps, *reading.accel_mps2, *reading.mag,
                                               *reading.tb_angles_rad, reading.temp_c))


def decode_reading(payload: bytes) -> BoardReading:
    v = _READING.unpack(payload)
    return BoardReading(utime=v[0], left_ticks=v[1], right_ticks=v[2], gyro_radps=v[3:6], accel_mps2=v[6:9],
                        mag=v[9:12], tb_angles_rad=v[12:15], temp_c=v[15])


PAYLOAD_BYTES = {SET_DUTY: _DUTY.size, READING: _READING.size}


@dataclass
class DecoderStats:
    frames: int = 0
    skipped_bytes: int = 0   # bytes dropped while looking for a frame start
    bad_header: int = 0      # a sync followed by an unknown type or a length that type never has
    bad_crc: int = 0


class FrameDecoder:
    """Splits a byte stream into (type, payload) frames, resynchronising after garbage or a lost byte:
    a false start (unknown type, wrong length for its type, CRC mismatch) costs one byte, and the search for
    the next sync starts right after it."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.stats = DecoderStats()

    def feed(self, data: bytes) -> list[tuple[int, bytes]]:
        buf = self._buf
        buf.extend(data)
        frames = []
        while True:
            start = buf.find(SYNC)
            if start < 0:
                keep = 1 if buf[-1:] == SYNC[:1] else 0
                self.stats.skipped_bytes += len(buf) - keep
                del buf[:len(buf) - keep]
                return frames
            if start:
                self.stats.skipped_bytes += start
                del buf[:start]
            if len(buf) < HEADER_BYTES:
                return frames
            frame_type, length = buf[2], buf[3]
            if PAYLOAD_BYTES.get(frame_type) != length:
                self.stats.bad_header += 1
                self.stats.skipped_bytes += 1
                del buf[:1]
                continue
            end = HEADER_BYTES + length + CRC_BYTES
            if len(buf) < end:
                return frames
            body = bytes(buf[2:HEADER_BYTES + length])
            if crc16(body) != int.from_bytes(buf[end - CRC_BYTES:end], "little"):
                self.stats.bad_crc += 1
                self.stats.skipped_bytes += 1
                del buf[:1]
                continue
            del buf[:end]
            self.stats.frames += 1
            frames.append((frame_type, body[2:]))
