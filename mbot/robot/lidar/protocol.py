"""The RPLidar A1 serial protocol (SPEC section 5), both directions: host requests, response descriptors,
health and info payloads, and the 5-byte scan nodes, with a node parser that resynchronises after garbage or
lost bytes. The simulated device and the driver both speak through this module only."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BAUD = 115200
BITS_PER_BYTE = 10                 # 8N1: start bit, 8 data bits, stop bit

SYNC = 0xA5                        # first byte of every request and every response descriptor
SYNC2 = 0x5A                       # second byte of a response descriptor

CMD_SCAN = 0x20
CMD_FORCE_SCAN = 0x21
CMD_STOP = 0x25
CMD_RESET = 0x40
CMD_GET_INFO = 0x50
CMD_GET_HEALTH = 0x52
CMD_SET_MOTOR_PWM = 0xF0           # A2/A3 accessory-board motor speed; our substitute for DTR on a pty
HAS_PAYLOAD = 0x80                 # commands from 0x80 up carry a payload: size, bytes, checksum

TYPE_INFO = 0x04
TYPE_HEALTH = 0x06
TYPE_SCAN = 0x81
MODE_SINGLE = 0
MODE_MULTI = 1

HEALTH_GOOD = 0
HEALTH_WARNING = 1
HEALTH_ERROR = 2

DESCRIPTOR_SIZE = 7
NODE_SIZE = 5
ANGLE_Q6_PER_TURN = 360 * 64


def byte_time_s(baud: int = BAUD) -> float:
    """Seconds one byte takes on the line."""
    return BITS_PER_BYTE / baud


# ---- requests (host -> lidar) ---------------------------------------------------------------------------------
def encode_request(command: int, payload: bytes = b"") -> bytes:
    """`A5 CMD`, or `A5 CMD SIZE PAYLOAD CHECKSUM` (XOR of all bytes before it) for commands >= 0x80."""
    if not command & HAS_PAYLOAD:
        if payload:
            raise ValueError(f"command 0x{command:02x} takes no payload")
        return bytes((SYNC, command))
    body = bytes((SYNC, command, len(payload))) + payload
    checksum = 0
    for b in body:
        checksum ^= b
    return body + bytes((checksum,))


def motor_pwm_request(pwm: int) -> bytes:
    """SET_MOTOR_PWM with a 16-bit little-endian duty (0 stops the motor; ~660 is the A1's usual speed)."""
    return encode_request(CMD_SET_MOTOR_PWM, int(pwm).to_bytes(2, "little"))


@dataclass(frozen=True)
class Request:
    command: int
    payload: bytes = b""


class RequestParser:
    """Requests from the host's byte stream (the device side); bytes outside a request are skipped and a
    request whose checksum fails is dropped, both counted."""

    def __init__(self) -> None:
        self._buffer = bytearray()
        self.skipped_bytes = 0
        self.bad_checksums = 0

    def feed(self, data: bytes) -> list[Request]:
        buf = self._buffer
        buf += data
        requests = []
        while True:
            start = buf.find(SYNC)
            if start < 0:
                self.skipped_bytes += len(buf)
                buf.clear()
                break
            self.skipped_bytes += start
            del buf[:start]
            if len(buf) < 2:
                break
            command = buf[1]
            if not command & HAS_PAYLOAD:
                requests.append(Request(command))
                del buf[:2]
                continue
            if len(buf) < 3 or len(buf) < 4 + buf[2]:
                break
            size = buf[2]
            frame = bytes(buf[:4 + size])
            checksum = 0
            for b in frame[:-1]:
                checksum ^= b
            if checksum == frame[-1]:
                requests.append(Request(command, frame[3:3 + size]))
                del buf[:4 + size]
            else:
                self.bad_checksums += 1
                del buf[:1]
        return requests


# ---- response descriptors and single responses (lidar -> host) ------------------------------------------------
@dataclass(frozen=True)
class Descriptor:
    """The 7-byte header of every response: payload length (30 bits), mode (2 bits), data type."""

    length: int
    mode: int
    data_type: int

    def encode(self) -> bytes:
        return bytes((SYNC, SYNC2)) + (self.length | self.mode << 30).to_bytes(4, "little") + bytes((self.data_type,))

    @classmethod
    def decode(cls, data: bytes) -> Descriptor | None:
        """The descriptor in the first 7 bytes of `data`, or None when they are not one."""
        if len(data) < DESCRIPTOR_SIZE or data[0] != SYNC or data[1] != SYNC2:
            return None
        word = int.from_bytes(data[2:6], "little")
        return cls(word & 0x3FFFFFFF, word >> 30, data[6])


SCAN_DESCRIPTOR = Descriptor(NODE_SIZE, MODE_MULTI, TYPE_SCAN)
HEALTH_DESCRIPTOR = Descriptor(3, MODE_SINGLE, TYPE_HEALTH)
INFO_DESCRIPTOR = Descriptor(20, MODE_SINGLE, TYPE_INFO)
KNOWN_DESCRIPTORS = {d.data_type: d for d in (SCAN_DESCRIPTOR, HEALTH_DESCRIPTOR, INFO_DESCRIPTOR)}


def find_descriptor(buffer: bytes | bytearray, data_type: int) -> int:
    """Index in `buffer` of the first complete descriptor of `data_type` (exactly as the A1 sends it), or -1."""
    expected = KNOWN_DESCRIPTORS[data_type].encode()
    return bytes(buffer).find(expected)


@dataclass(frozen=True)
class Health:
    status: int = HEALTH_GOOD
    error_code: int = 0

    def encode(self) -> bytes:
        return bytes((self.status,)) + self.error_code.to_bytes(2, "little")

    @classmethod
    def decode(cls, payload: bytes) -> Health:
        return cls(payload[0], int.from_bytes(payload[1:3], "little"))


@dataclass(frozen=True)
class DeviceInfo:
    model: int = 0x18
    firmware_minor: int = 29
    firmware_major: int = 1
    hardware: int = 7
    serial_number: bytes = bytes(range(16))

    def encode(self) -> bytes:
        serial = self.serial_number[:16].ljust(16, b"\0")
        return bytes((self.model, self.firmware_minor, self.firmware_major, self.hardware)) + serial

    @classmethod
    def decode(cls, payload: bytes) -> DeviceInfo:
        return cls(payload[0], payload[1], payload[2], payload[3], bytes(payload[4:20]))

    def describe(self) -> str:
        return (f"model 0x{self.model:02x}, firmware {self.firmware_major}.{self.firmware_minor:02d}, "
                f"hardware {self.hardware}, serial {self.serial_number.hex().upper()}")


# ---- scan nodes ---------------------------------------------------------------------------------------------
def encode_nodes(angles_deg: np.ndarray, distances_mm: np.ndarray, qualities: np.ndarray,
                 starts: np.ndarray) -> bytes:
    """5-byte measurement nodes: quality<<2 | !S<<1 | S; (angle_q6 & 0x7F)<<1 | 1; angle_q6>>7; distance_q2 LE."""
    angle_q6 = np.round(np.asarray(angles_deg, np.float64) * 64).astype(np.int64) % ANGLE_Q6_PER_TURN
    distance_q2 = np.clip(np.round(np.asarray(distances_mm, np.float64) * 4), 0, 0xFFFF).astype(np.int64)
    start = np.asarray(starts, bool).astype(np.int64)
    quality = np.clip(np.asarray(qualities, np.int64), 0, 63)
    out = np.empty((angle_q6.size, NODE_SIZE), np.uint8)
    out[:, 0] = quality << 2 | (1 - start) << 1 | start
    out[:, 1] = (angle_q6 & 0x7F) << 1 | 1
    out[:, 2] = angle_q6 >> 7
    out[:, 3] = distance_q2 & 0xFF
    out[:, 4] = distance_q2 >> 8
    return out.tobytes()


@dataclass(frozen=True)
class ScanNode:
    start: bool           # first node of a new rotation
    quality: int          # 0..63, 0 with no return
    angle_deg: float      # clockwise from the lidar's forward
    distance_mm: float    # 0 = no return


def decode_node(data: bytes | bytearray, offset: int = 0) -> ScanNode | None:
    """The node at `offset`, or None when its S/!S pair or its check bit is wrong."""
    b0, b1, b2, b3, b4 = data[offset:offset + NODE_SIZE]
    start = b0 & 1
    if ((b0 >> 1) & 1) == start or not b1 & 1:
        return None
    return ScanNode(bool(start), b0 >> 2, ((b1 >> 1) | (b2 << 7)) / 64.0, (b3 | (b4 << 8)) / 4.0)


class NodeStreamParser:
    """Nodes out of a scan byte stream, resynchronising after garbage or a lost byte.

    In sync, each node must pass its check bits, stay below 360 degrees and advance the angle by less than
    `max_angle_step_deg`; a node flagged S must be where the angle wraps round. Out of sync, the parser slides
    one byte at a time until `confirm_nodes` consecutive nodes pass together, so random bytes rarely fake a
    lock (a few times in a megabyte).
    """

    def __init__(self, max_angle_step_deg: float = 30.0, confirm_nodes: int = 4) -> None:
        self.max_angle_step_deg = max_angle_step_deg
        self.confirm_nodes = confirm_nodes
        self._buffer = bytearray()
        self._last_angle: float | None = None
        self.synced = False
        self.resyncs = 0               # times the stream lost sync and had to be searched again
        self.skipped_bytes = 0

    def reset(self) -> None:
        """Forget buffered bytes and the lock (after a request, or a silence)."""
        self._buffer.clear()
        self._last_angle = None
        self.synced = False

    def _follows(self, previous: float | None, node: ScanNode) -> bool:
        """Whether `node` can come after a node at angle `previous` (None: after nothing known)."""
        if node.angle_deg >= 360.0:
            return False
        if previous is None:
            return True
        step = (node.angle_deg - previous) % 360.0
        if node.start:         # a new rotation begins where the angle wraps round through 0
            return node.angle_deg < previous and step < self.max_angle_step_deg
        return step < self.max_angle_step_deg or step > 360.0 - 2.0   # forward, or a small jitter back

    def feed(self, data: bytes) -> list[tuple[ScanNode, int]]:
        """Nodes completed by `data`, each with the index in `data` of its last byte (negative when that byte
        came in an earlier call, while the parser was still confirming its lock)."""
        buf = self._buffer
        earlier = len(buf)
        buf += data
        nodes: list[tuple[ScanNode, int]] = []
        pos = 0
        while len(buf) - pos >= NODE_SIZE:
            if self.synced:
                node = decode_node(buf, pos)
                if node is not None and self._follows(self._last_angle, node):
                    nodes.append((node, pos + NODE_SIZE - 1 - earlier))
                    self._last_angle = node.angle_deg
                    pos += NODE_SIZE
                    continue
                self.synced = False
                self.resyncs += 1
                self._last_angle = None
                pos += 1
                self.skipped_bytes += 1
                continue
            need = self.confirm_nodes * NODE_SIZE
            if len(buf) - pos < need:
                break
            candidates = [decode_node(buf, pos + k * NODE_SIZE) for k in range(self.confirm_nodes)]
            previous = self._last_angle
            ok = True
            for node in candidates:
                if node is None or not self._follows(previous, node):
                    ok = False
                    break
                previous = node.angle_deg
            if not ok:
                pos += 1
                self.skipped_bytes += 1
                continue
            self.synced = True
        del buf[:pos]
        return nodes
