"""RPLidar A1 driver core: talks to the lidar over a non-blocking serial port and turns its node stream into
one LidarScan per rotation, with beam times estimated from when the bytes arrived.

`poll(now_us)` never waits: it reads what the port holds, advances a small state machine
(info -> health -> scan -> scanning) and returns finished rotations. A lidar that stops talking is reported
once and asked to scan again every `retry_period_s` until it answers; a port that fails is reopened.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Any


from mbot.robot.lidar import protocol as rp
from mbot.robot.lidar.rotation import RotationAssembler
from mbot.scan import LidarScan

log = logging.getLogger("mbot.lidar")

MOTOR_CONTROLS = ("auto", "dtr", "pwm", "none")


@dataclass(frozen=True)
class RplidarDriverParams:
    baud: int = rp.BAUD
    response_timeout_s: float = 0.5        # for the answer to GET_INFO, GET_HEALTH, SCAN
    silence_timeout_s: float = 1.0         # no byte for this long while scanning: the lidar is silent
    spin_up_s: float = 3.0                 # after the SCAN descriptor, the first nodes may wait this long
    retry_period_s: float = 1.0            # how often a silent lidar is asked again, a lost port reopened
    motor_control: str = "auto"            # DTR (A1 on a USB adapter), falling back to SET_MOTOR_PWM
    motor_pwm: int = 660
    min_beams: int = 100                   # rotations with fewer beams (cut short by a stall) are dropped
    max_beams: int = 20000                 # so are longer ones (a stalled head whose angle never comes round)
    max_angle_step_deg: float = 30.0       # larger jumps between nodes mean a lost lock

    def __post_init__(self) -> None:
        if self.motor_control not in MOTOR_CONTROLS:
            raise ValueError(f"motor_control must be one of {MOTOR_CONTROLS}, got '{self.motor_control}'")


class State(Enum):
    CLOSED = "closed"            # no port; reopened every retry period
    WAIT_INFO = "wait-info"
    WAIT_HEALTH = "wait-health"
    WAIT_RESET = "wait-reset"    # after a RESET for a health error
    WAIT_SCAN = "wait-scan"      # SCAN sent, waiting for its descriptor (or nodes)
    SCANNING = "scanning"


@dataclass
class DriverStats:
    scans: int = 0
    nodes: int = 0
    dropped_rotations: int = 0
    silences: int = 0
    port_failures: int = 0


SerialPort = Any   # a pyserial Serial opened with timeout=0 (read, write, in_waiting, dtr, close)


class RplidarDriver:
    """The host's side of the RPLidar protocol; `open_port()` returns a non-blocking pyserial port."""

    def __init__(self, open_port: Callable[[], SerialPort], params: RplidarDriverParams = RplidarDriverParams()) -> None:
        self.open_port = open_port
        self.params = params
        self.port: SerialPort | None = None
        self.state = State.CLOSED
        self.info: rp.DeviceInfo | None = None
        self.health: rp.Health | None = None
        self.stats = DriverStats()
        self.nodes = rp.NodeStreamParser(params.max_angle_step_deg)
        self._byte_us = rp.byte_time_s(params.baud) * 1e6
        self._buffer = bytearray()                 # bytes of a pending response (not scanning)
        self._deadline_us = 0
        self._last_byte_us = 0
        self._spinning_up_until_us = 0
        self._silent_since_us: int | None = None
        self._next_open_us = 0
        self._now_us = 0
        self._port_down = False
        self._dtr_works = params.motor_control in ("auto", "dtr")
        self.rotation = RotationAssembler(self.stats, params.min_beams, params.max_beams,
                                          rp.NODE_SIZE * self._byte_us)

    # ---- life cycle ------------------------------------------------------------------------------------------
    def start(self, now_us: int) -> None:
        """Open the port, start the motor and begin the start-up handshake."""
        self._open(now_us)

    def close(self) -> None:
        """Stop scanning and the motor, and release the port."""
        if self.port is not None:
            self._send(rp.encode_request(rp.CMD_STOP))
            self._motor(False)
            try:
                self.port.close()
            except Exception:   # closing a port that already failed
                pass
        self.port = None
        self.state = State.CLOSED

    def _open(self, now_us: int) -> None:
        try:
            self.port = self.open_port()
        except Exception as err:       # pyserial raises SerialException or OSError
            self._port_failed(err, now_us, "cannot open the lidar's port")
            return
        if self._port_down:
            log.info("the lidar's port is open again")
            self._port_down = False
        self._motor(True)
        self._handshake(now_us)

    def _handshake(self, now_us: int) -> None:
        """STOP whatever the lidar was doing, then ask who it is."""
        self._send(rp.encode_request(rp.CMD_STOP))
        self._request(rp.CMD_GET_INFO, State.WAIT_INFO, now_us)

    def _request(self, command: int, state: State, now_us: int) -> None:
        self._buffer.clear()
        self.nodes.reset()
        self._send(rp.encode_request(command))
        if self.port is None:        # the write found the port gone
            return
        self.state = state
        self._deadline_us = now_us + round(self.params.response_timeout_s * 1e6)

    def _motor(self, on: bool) -> None:
        control = self.params.motor_control
        if self._dtr_works and self.port is not None:
            try:
                self.port.dtr = not on           # the A1's adapter stops the motor while DTR is asserted
                return
            except OSError as err:
                self._dtr_works = False
                if control == "dtr":
                    log.warning("the lidar's port has no DTR line (%s); cannot switch the motor", err)
                    return
                log.info("the lidar's port has no DTR line; switching the motor with SET_MOTOR_PWM instead")
        if control in ("auto", "pwm"):
            self._send(rp.motor_pwm_request(self.params.motor_pwm if on else 0))

    def _send(self, data: bytes) -> None:
        if self.port is None:
            return
        try:
            self.port.write(data)
        except Exception as err:   # SerialException, OSError: the port went away
            self._port_failed(err, self._now_us, "the lidar's port failed")

    def _port_failed(self, err: Exception, now_us: int, what: str) -> None:
        self.stats.port_failures += 1
        if not self._port_down:
            log.warning("%s (%s); trying again every %.1f s", what, err, self.params.retry_period_s)
            self._port_down = True
        if self.port is not None:
            try:
                self.port.close()
            except Exception:       # it is broken already
                pass
        self.port = None
        self.state = State.CLOSED
        self.rotation.reset()
        self._next_open_us = now_us + round(self.params.retry_period_s * 1e6)

    # ---- polling ---------------------------------------------------------------------------------------------
    def poll(self, now_us: int) -> list[LidarScan]:
        """Read what has arrived, advance the protocol, and return the rotations finished since last time."""
        self._now_us = now_us
        if self.port is None:
            if now_us >= self._next_open_us:
                self._open(now_us)
            return []
        try:
            data = self.port.read(max(1, self.port.in_waiting))
        except Exception as err:
            self._port_failed(err, now_us, "the lidar's port failed")
            return []
        if data:
            self._heard(now_us)
        scans = []
        if self.state in (State.SCANNING, State.WAIT_SCAN):
            scans = self._scan_bytes(data, now_us)
        else:
            self._response_bytes(data, now_us)
        if self.port is not None:
            self._check_timeouts(now_us)
        return scans

    def _heard(self, now_us: int) -> None:
        self._last_byte_us = now_us
        if self._silent_since_us is not None:
            log.info("the lidar is talking again after %.1f s", (now_us - self._silent_since_us) / 1e6)
            self._silent_since_us = None

    def _went_silent(self, now_us: int, what: str) -> None:
        if self._silent_since_us is None:
            self._silent_since_us = now_us
            self.stats.silences += 1
            log.warning("the lidar is silent (%s); asking again every %.1f s", what, self.params.retry_period_s)

    def _check_timeouts(self, now_us: int) -> None:
        retry_us = round(self.params.retry_period_s * 1e6)
        if self.state == State.SCANNING:
            quiet_us = now_us - self._last_byte_us
            if quiet_us >= self.params.silence_timeout_s * 1e6 and now_us >= self._spinning_up_until_us:
                self._went_silent(now_us, f"no data for {self.params.silence_timeout_s:.1f} s while scanning")
                self.rotation.reset()
                self._request(rp.CMD_SCAN, State.WAIT_SCAN, now_us)
                self._deadline_us = now_us + retry_us
        elif self.state == State.WAIT_RESET:
            if now_us >= self._deadline_us:
                self._handshake(now_us)
        elif now_us >= self._deadline_us:
            self._went_silent(now_us, f"no answer while in state {self.state.value}")
            if self.state == State.WAIT_SCAN:
                self._request(rp.CMD_SCAN, State.WAIT_SCAN, now_us)
            else:
                self._handshake(now_us)
            self._deadline_us = now_us + retry_us

    def _response_bytes(self, data: bytes, now_us: int) -> None:
        """Bytes while waiting for a single response (info or health): find its descriptor and payload."""
        self._buffer += data
        expected = {State.WAIT_INFO: rp.INFO_DESCRIPTOR, State.WAIT_HEALTH: rp.HEALTH_DESCRIPTOR}.get(self.state)
        if expected is None:
            self._buffer.clear()
            return
        at = rp.find_descriptor(self._buffer, expected.data_type)
        if at < 0 or len(self._buffer) < at + rp.DESCRIPTOR_SIZE + expected.length:
            del self._buffer[:max(0, len(self._buffer) - 64)]      # keep only what may hold a split descriptor
            return
        payload = bytes(self._buffer[at + rp.DESCRIPTOR_SIZE:at + rp.DESCRIPTOR_SIZE + expected.length])
        if self.state == State.WAIT_INFO:
            self.info = rp.DeviceInfo.decode(payload)
            log.info("lidar: %s", self.info.describe())
            self._request(rp.CMD_GET_HEALTH, State.WAIT_HEALTH, now_us)
            return
        self.health = rp.Health.decode(payload)
        if self.health.status == rp.HEALTH_ERROR:
            log.error("the lidar reports a health error (code %d); resetting it", self.health.error_code)
            self._send(rp.encode_request(rp.CMD_RESET))
            self.state = State.WAIT_RESET
            self._deadline_us = now_us + round(self.params.retry_period_s * 1e6)
            return
        if self.health.status == rp.HEALTH_WARNING:
            log.warning("the lidar reports a health warning (code %d)", self.health.error_code)
        self._request(rp.CMD_SCAN, State.WAIT_SCAN, now_us)

    def _scan_bytes(self, data: bytes, now_us: int) -> list[LidarScan]:
        if self.state == State.WAIT_SCAN:
            # the descriptor confirms the scan (the motor may still be spinning up); nodes without one do too
            self._buffer += data
            if rp.find_descriptor(self._buffer, rp.TYPE_SCAN) >= 0:
                self._start_scanning()
                self._spinning_up_until_us = now_us + round(self.params.spin_up_s * 1e6)
            else:
                del self._buffer[:max(0, len(self._buffer) - rp.DESCRIPTOR_SIZE)]
        scans = []
        for node, last_index in self.nodes.feed(data):
            if self.state == State.WAIT_SCAN:
                self._start_scanning()
            self._spinning_up_until_us = 0
            # it arrived no later than the bytes after it in this read would have needed on the line
            scan = self.rotation.add(node, now_us - (len(data) - 1 - last_index) * self._byte_us)
            if scan is not None:
                scans.append(scan)
        return scans

    def _start_scanning(self) -> None:
        self._buffer.clear()
        self.state = State.SCANNING
        self.rotation.reset(forget_angle=True)
