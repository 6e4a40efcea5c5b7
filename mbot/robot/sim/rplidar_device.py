"""A simulated RPLidar A1 on a serial line: answers the host's requests and streams scan nodes at the
baud rate's pace (SPEC section 5), with faults to inject for tests (garbage, lost bytes, silence).

A pseudo-terminal carries no modem lines, so DTR cannot switch the motor there. Instead the device honours
the SET_MOTOR_PWM request (0xF0, what an A2/A3 accessory board takes; the driver sends it when its port has
no DTR) and `set_motor(on)`; the motor starts on (`motor_on_at_start`) so DTR-only hosts still get scans.
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from mbot.robot.lidar import protocol as rp
from mbot.runtime import Node, Timer
from mbot.robot.sim.lidar import LidarParams, LidarSamples, LidarSimulator
from mbot.robot.sim.robot import SimRobot

log = logging.getLogger("mbot.sim.rplidar")

BOOT_BANNER = b"RP LIDAR System.\r\nFirmware Ver 1.29 - rc9, HW Ver 7\r\nModel: 18\r\n"


class SerialEnd(Protocol):
    """The device's end of a serial line (a `mbot.robot.ptyport.PtyPort`): never blocks."""

    def read(self, max_bytes: int = 65536) -> bytes: ...

    def write(self, data: bytes) -> int: ...


@dataclass(frozen=True)
class RplidarDeviceParams:
    baud: int = rp.BAUD
    motor_on_at_start: bool = True
    spin_up_s: float = 0.3               # after the motor starts, no samples until it is up to speed
    reset_s: float = 0.1                 # a RESET reboots the core: silent this long, then the boot banner
    max_backlog_s: float = 0.5           # bytes waiting longer than this overflow the device's buffer
    health: rp.Health = rp.Health()
    info: rp.DeviceInfo = rp.DeviceInfo()


class RplidarDevice:
    """The lidar's side of the line. Call `service(now_us)` often (every few ms); it reads requests, takes
    the lidar's new samples (cast from `robot`'s true poses) and writes what the line could carry by now."""

    def __init__(self, port: SerialEnd, robot: SimRobot, lidar_params: LidarParams = LidarParams(),
                 params: RplidarDeviceParams = RplidarDeviceParams(), seed: int = 0) -> None:
        line_rate = params.baud / rp.BITS_PER_BYTE
        if lidar_params.sample_rate_hz * rp.NODE_SIZE > 0.99 * line_rate:
            raise ValueError(f"{lidar_params.sample_rate_hz:g} samples/s of {rp.NODE_SIZE} bytes do not fit "
                             f"{params.baud} baud")
        self.port = port
        self.robot = robot
        self.lidar = LidarSimulator(robot.world, lidar_params, seed)
        self.params = params
        self.health = params.health
        self._bytes_per_us = line_rate / 1e6
        self._requests = rp.RequestParser()
        self._queue: deque[tuple[int, bytes]] = deque()      # (ready time us, bytes) in line order
        self._line_free_us = 0.0
        self.scanning = False
        self.motor_on = params.motor_on_at_start
        self._spun_up_us: int | None = None               # when the motor is up to speed
        self._silent_until_us = -1
        self._forget_on_wake = False
        self._booting_until_us: int | None = None
        self._drop_next = 0
        self._now_us: int | None = None
        self.bytes_sent = 0
        self.nodes_queued = 0
        self.overflow_bytes = 0
        self.commands: list[int] = []                        # every request received, in order
        self.sent_samples: deque[LidarSamples] = deque(maxlen=4096)  # the true samples streamed, newest last

    # ---- faults and controls for tests ---------------------------------------------------------------------
    def inject_garbage(self, data: bytes) -> None:
        """Put bytes on the line now, between the nodes."""
        self._queue.append((self._now_us or 0, bytes(data)))

    def drop_bytes(self, count: int) -> None:
        """Lose the next `count` bytes on the line (they take their time but never arrive)."""
        self._drop_next += int(count)

    def go_silent(self, seconds: float, forget: bool = False) -> None:
        """Say nothing and hear nothing for a while; with `forget` it wakes up as if rebooted (not scanning)."""
        now = self._now_us or 0
        self._silent_until_us = now + round(seconds * 1e6)
        self._forget_on_wake = forget
        self._queue.clear()

    def set_motor(self, on: bool) -> None:
        """The motor switch: DTR on a USB adapter (see the module docstring)."""
        if on and not self.motor_on:
            self._spun_up_us = None
        self.motor_on = on

    # ---- the device's loop --------------------------------------------------------------------------------
    def service(self, now_us: int) -> None:
        now_us = int(now_us)
        self._now_us = now_us
        received = self.port.read()
        if now_us < self._silent_until_us:
            self.lidar.skip_until(min(now_us, self.robot.time_us))
            return
        if self._forget_on_wake:
            self._forget_on_wake = False
            self.scanning = False
            self._requests = rp.RequestParser()
        if self._booting_until_us is not None:
            if now_us < self._booting_until_us:
                self.lidar.skip_until(min(now_us, self.robot.time_us))
                return
            self._booting_until_us = None
            self._queue.append((now_us, BOOT_BANNER))
        for request in self._requests.feed(received):
            self._handle(request, now_us)
        self._sample(now_us)
        self._transmit(now_us)

    def _handle(self, request: rp.Request, now_us: int) -> None:
        self.commands.append(request.command)
        cmd = request.command
        if cmd == rp.CMD_SET_MOTOR_PWM:
            self.set_motor(int.from_bytes(request.payload[:2], "little") > 0)
            return
        # any other request ends a scan in progress; what is still in the device's buffer goes out
        self.scanning = False
        if cmd in (rp.CMD_SCAN, rp.CMD_FORCE_SCAN):
            self.lidar.skip_until(min(now_us, self.robot.time_us))
            self._queue.append((now_us, rp.SCAN_DESCRIPTOR.encode()))
            self.scanning = True
        elif cmd == rp.CMD_GET_HEALTH:
            self._queue.append((now_us, rp.HEALTH_DESCRIPTOR.encode() + self.health.encode()))
        elif cmd == rp.CMD_GET_INFO:
            self._queue.append((now_us, rp.INFO_DESCRIPTOR.encode() + self.params.info.encode()))
        elif cmd == rp.CMD_RESET:
            self._queue.clear()
            self._booting_until_us = now_us + round(self.params.reset_s * 1e6)
        elif cmd != rp.CMD_STOP:
            log.debug("ignoring unknown request 0x%02x", cmd)

    def _sample(self, now_us: int) -> None:
        until = min(now_us, self.robot.time_us)
        if self.motor_on and self._spun_up_us is None:
            self._spun_up_us = now_us + round(self.params.spin_up_s * 1e6)
        spinning = self.motor_on and self._spun_up_us is not None and now_us >= self._spun_up_us
        if not (self.scanning and spinning):
            self.lidar.skip_until(until)
            return
        samples = self.lidar.samples_until(until, self.robot.poses_at)
        if not len(samples):
            return
        data = rp.encode_nodes(np.degrees(samples.angles_rad), samples.ranges_m * 1000.0, samples.qualities,
                               samples.starts)
        for k, t in enumerate(samples.times_us.tolist()):
            self._queue.append((t, data[k * rp.NODE_SIZE:(k + 1) * rp.NODE_SIZE]))
        self.sent_samples.append(samples)
        self.nodes_queued += len(samples)

    def _transmit(self, now_us: int) -> None:
        """Write what the line could have carried by now: nothing before it was ready, no faster than the baud."""
        queue, out = self._queue, bytearray()
        while queue and queue[0][0] < now_us - self.params.max_backlog_s * 1e6:
            self.overflow_bytes += len(queue.popleft()[1])
        line_free = self._line_free_us
        while queue:
            ready, data = queue[0]
            start = max(line_free, float(ready))
            fits = min(len(data), int((now_us - start) * self._bytes_per_us))
            if fits <= 0:
                break
            out += data[:fits]
            line_free = start + fits / self._bytes_per_us
            if fits < len(data):
                queue[0] = (ready, data[fits:])
                break
            queue.popleft()
        self._line_free_us = line_free
        if self._drop_next and out:
            lost = min(self._drop_next, len(out))
            del out[:lost]
            self._drop_next -= lost
        if out:
            self.bytes_sent += self.port.write(bytes(out))


class RplidarDeviceNode(Node):
    """Hosts a simulated RPLidar on a runner (e.g. in `mbot sim`), servicing its serial line every `period_s`."""

    name = "sim_rplidar"

    def __init__(self, device: RplidarDevice, period_s: float = 0.004) -> None:
        super().__init__()
        self.device = device
        self.period_s = period_s

    def timers(self) -> Iterable[Timer]:
        return (Timer(self.period_s, self._service),)

    def _service(self) -> None:
        self.device.service(self.now_us())
