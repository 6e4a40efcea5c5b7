"""The MBot control board's serial framing (rosserial-style) and its message structs; pure bytes, no I/O.

A frame is `0xFF 0xFE`, the payload length (uint16, little-endian), a checksum over those two length bytes,
the topic id (uint16, little-endian), the payload, and a checksum over the topic id and payload; each
checksum is 255 minus the byte sum modulo 256. Payloads are packed little-endian C structs (docs/HARDWARE.md
lists them with the topic ids).
"""

from __future__ import annotations

import math
import struct
from dataclasses import astuple, dataclass

SYNC = 0xFF
VERSION = 0xFE
HEADER_BYTES = 7    # sync, version, length (2), length checksum, topic (2)
FOOTER_BYTES = 1    # checksum over topic and payload
MAX_PAYLOAD_BYTES = 512   # larger than any topic's struct: a longer length is a corrupt header

# Topic ids, as the board's firmware numbers them
TIMESYNC = 201
ODOMETRY = 210
ODOMETRY_RESET = 211
VEL_CMD = 214
IMU = 220
ENCODERS = 221
ENCODERS_RESET = 222
MOTOR_PWM_CMD = 230
MOTOR_VEL_CMD = 231
MOTOR_VEL = 232
MOTOR_PWM = 233
VEL = 234

TOPIC_NAMES = {TIMESYNC: "TIMESYNC", ODOMETRY: "ODOMETRY", ODOMETRY_RESET: "ODOMETRY_RESET", VEL_CMD: "VEL_CMD",
               IMU: "IMU", ENCODERS: "ENCODERS", ENCODERS_RESET: "ENCODERS_RESET", MOTOR_PWM_CMD: "MOTOR_PWM_CMD",
               MOTOR_VEL_CMD: "MOTOR_VEL_CMD", MOTOR_VEL: "MOTOR_VEL", MOTOR_PWM: "MOTOR_PWM", VEL: "VEL"}


class ProtocolError(ValueError):
    """A frame whose payload does not fit its topic (wrong length, unknown topic, non-finite number)."""


@dataclass(frozen=True)
class Timestamp:
    utime: int              # microseconds (the Pi's clock)


@dataclass(frozen=True)
class Pose2D:
    utime: int
    x: float                # m
    y: float                # m
    theta: float            # rad


@dataclass(frozen=True)
class Twist2D:
    utime: int
    vx: float               # m/s, forward
    vy: float               # m/s, left (0 on a differential drive)
    wz: float               # rad/s, counter-clockwise


@dataclass(frozen=True)
class Encoders:
    utime: int
    ticks: tuple[int, int, int]          # per motor slot, cumulative, raw sign
    delta_ticks: tuple[int, int, int]    # since the previous sample
    delta_time: int                      # us since the previous sample


@dataclass(frozen=True)
class Imu:
    utime: int
    gyro: tuple[float, float, float]          # rad/s
    accel: tuple[float, float, float]         # m/s^2
    mag: tuple[float, float, float]           # uT
    angles_rpy: tuple[float, float, float]    # rad; index 2 = heading
    angles_quat: tuple[float, float, float, float]
    temp: float                               # deg C


@dataclass(frozen=True)
class MotorVel:
    utime: int
    velocity: tuple[float, float, float]      # rad/s per motor slot, raw sign


@dataclass(frozen=True)
class MotorPwm:
    utime: int
    pwm: tuple[float, float, float]           # duty in [-1, 1] per motor slot, raw sign


@dataclass(frozen=True)
class _Layout:
    kind: type
    fmt: struct.Struct
    groups: tuple[int, ...]   # how many struct values each dataclass field takes (1 = a scalar)


_TIME = _Layout(Timestamp, struct.Struct("<q"), (1,))
_POSE = _Layout(Pose2D, struct.Struct("<qfff"), (1, 1, 1, 1))
_TWIST = _Layout(Twist2D, struct.Struct("<qfff"), (1, 1, 1, 1))
_ENCODERS = _Layout(Encoders, struct.Struct("<q3q3ii"), (1, 3, 3, 1))
_IMU = _Layout(Imu, struct.Struct("<q3f3f3f3f4ff"), (1, 3, 3, 3, 3, 4, 1))
_MOTOR_VEL = _Layout(MotorVel, struct.Struct("<q3f"), (1, 3))
_MOTOR_PWM = _Layout(MotorPwm, struct.Struct("<q3f"), (1, 3))

LAYOUTS: dict[int, _Layout] = {TIMESYNC: _TIME, ODOMETRY: _POSE, ODOMETRY_RESET: _POSE, VEL_CMD: _TWIST,
                               IMU: _IMU, ENCODERS: _ENCODERS, ENCODERS_RESET: _ENCODERS,
                               MOTOR_PWM_CMD: _MOTOR_PWM, MOTOR_VEL_CMD: _MOTOR_VEL, MOTOR_VEL: _MOTOR_VEL,
                               MOTOR_PWM: _MOTOR_PWM, VEL: _TWIST}


def checksum(data: bytes) -> int:
    """255 minus the sum of the bytes modulo 256."""
    return 255 - (sum(data) % 256)


def encode_frame(topic: int, payload: bytes) -> bytes:
    if not 0 <= topic <= 0xFFFF or len(payload) > MAX_PAYLOAD_BYTES:
        raise ValueError(f"topic {topic} or payload of {len(payload)} bytes out of range")
    length = len(payload).to_bytes(2, "little")
    body = topic.to_bytes(2, "little") + payload
    return bytes((SYNC, VERSION)) + length + bytes((checksum(length),)) + body + bytes((checksum(body),))


def encode(topic: int, message) -> bytes:
    """The frame of a message on a topic (the message's type must be the topic's)."""
    layout = LAYOUTS[topic]
    if not isinstance(message, layout.kind):
        raise TypeError(f"topic {TOPIC_NAMES[topic]} carries {layout.kind.__name__}, not {type(message).__name__}")
    values = []
    for item in astuple(message):
        values.extend(item if isinstance(item, tuple) else (item,))
    return encode_frame(topic, layout.fmt.pack(*values))


def decode(topic: int, payload: bytes):
    """The message in a frame's payload; `ProtocolError` for an unknown topic, a wrong length or a
    non-finite number (which no board sends: it is a corruption the checksum missed)."""
    layout = LAYOUTS.get(topic)
    if layout is None:
        raise ProtocolError(f"unknown topic id {topic}")
    if len(payload) != layout.fmt.size:
        raise ProtocolError(f"{TOPIC_NAMES[topic]} payload of {len(payload)} bytes, expected {layout.fmt.size}")
    values = layout.fmt.unpack(payload)
    if not all(math.isfinite(v) for v in values if isinstance(v, float)):
        raise ProtocolError(f"{TOPIC_NAMES[topic]} payload has a non-finite number")
    fields, k = [], 0
    for n in layout.groups:
        fields.append(values[k] if n == 1 else tuple(values[k:k + n]))
        k += n
    return layout.kind(*fields)


@dataclass
class DecoderStats:
    frames: int = 0
    skipped_bytes: int = 0       # bytes outside any good frame (garbage, remains of broken frames)
    bad_header: int = 0          # length checksum failed
    oversized: int = 0           # length beyond MAX_PAYLOAD_BYTES (with a good length checksum)
    bad_checksum: int = 0        # payload checksum failed

    @property
    def drops(self) -> int:
        return self.bad_header + self.oversized + self.bad_checksum


class FrameDecoder:
    """Reassembles frames from a byte stream in arbitrary pieces; resynchronises after garbage, a lost
    byte or a failed checksum by searching again from the byte after the rejected sync byte."""

    def __init__(self) -> None:
        self._buffer = bytearray()
        self.stats = DecoderStats()

    def feed(self, data: bytes) -> list[tuple[int, bytes]]:
        """(topic, payload) of every complete, checked frame in the stream so far."""
        self._buffer += data
        buf, frames, k = self._buffer, [], 0
        while True:
            start = _find_start(buf, k)
            self.stats.skipped_bytes += start - k
            k = start
            if len(buf) - k < HEADER_BYTES:
                break
            length_bytes = bytes(buf[k + 2:k + 4])
            if buf[k + 4] != checksum(length_bytes):
                self.stats.bad_header += 1
                k += 1
                continue
            length = int.from_bytes(length_bytes, "little")
            if length > MAX_PAYLOAD_BYTES:
                self.stats.oversized += 1
                k += 1
                continue
            end = k + HEADER_BYTES + length + FOOTER_BYTES
            if len(buf) < end:
                break
            body = bytes(buf[k + 5:end - 1])
            if buf[end - 1] != checksum(body):
                self.stats.bad_checksum += 1
                k += 1
                continue
            frames.append((int.from_bytes(body[:2], "little"), body[2:]))
            self.stats.frames += 1
            k = end
        del buf[:k]
        return frames


def _find_start(buf: bytearray, k: int) -> int:
    """Index of the next `SYNC VERSION` pair at or after k (a lone trailing SYNC is kept: its VERSION may
    follow in the next read)."""
    while True:
        k = buf.find(SYNC, k)
        if k < 0:
            return len(buf)
        if k + 1 == len(buf) or buf[k + 1] == VERSION:
            return k
        k += 1
