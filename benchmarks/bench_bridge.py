"""The control board's link: its load on the serial line, and what decoding and bridging it costs.

    .venv/bin/python benchmarks/bench_bridge.py [--loops N] [--repeat R]

One board loop is the six frames the board sends each 25 Hz step (encoders, odometry, IMU, body velocity,
wheel velocities, duties), made by the emulator's encoding of plausible values. Printed: bytes per loop
and the share of a 115200 baud 8N1 line (11 520 bytes/s) at 25 Hz; the decoder's time per loop (frames
reassembled from 64-byte reads); and the bridge node's time per loop on the simulated runner (decode,
checks, conversion and publication of ODOMETRY, MBOT_ENCODERS and MBOT_IMU, encoding included), each the
median and best of R runs of N loops, with the CPU share that makes at 25 Hz.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

from mbot.robot.bridge import protocol as p
from mbot.robot.bridge.node import BridgeNode
from mbot.runtime import SimRunner

LOOP_HZ = 25.0
LINE_BYTES_PER_S = 115200 / 10


def board_loop(k: int) -> bytes:
    utime, x = 1_000_000 + k * 40_000, k * 0.01
    ticks = (k * 60, -k * 60, 0)
    return b"".join((
        p.encode(p.ENCODERS, p.Encoders(utime, ticks, (60, -60, 0), 40_000)),
        p.encode(p.ODOMETRY, p.Pose2D(utime, x, 0.0, 0.0)),
        p.encode(p.IMU, p.Imu(utime, (0.0, 0.0, 0.01), (0.0, 0.0, 9.81), (22.0, 0.0, -45.0), (0.0, 0.0, 0.0),
                              (1.0, 0.0, 0.0, 0.0), 31.0)),
        p.encode(p.VEL, p.Twist2D(utime, 0.25, 0.0, 0.0)),
        p.encode(p.MOTOR_VEL, p.MotorVel(utime, (6.0, -6.0, 0.0))),
        p.encode(p.MOTOR_PWM, p.MotorPwm(utime, (0.3, -0.3, 0.0))),
    ))


class _Port:
    def __init__(self) -> None:
        self.incoming = b""

    def read(self) -> bytes:
        data, self.incoming = self.incoming, b""
        return data

    def write(self, data: bytes) -> int:
        return len(data)


def time_decoder(stream: bytes, loops: int) -> float:
    decoder = p.FrameDecoder()
    t0 = time.perf_counter()
    for k in range(0, len(stream), 64):
        decoder.feed(stream[k:k + 64])
    assert decoder.stats.frames == 6 * loops
    return (time.perf_counter() - t0) / loops


def time_bridge(loops_data: list[bytes]) -> float:
    port = _Port()
    with SimRunner() as sim:
        bridge = BridgeNode(port)
        sim.add(bridge)
        sim.run_for(0.001)
        t0 = time.perf_counter()
        for data in loops_data:
            port.incoming = data
            bridge.poll()
        elapsed = time.perf_counter() - t0
    assert bridge.stats.frames["ODOMETRY"] == len(loops_data)
    return elapsed / len(loops_data)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--loops", type=int, default=2000)
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    loops_data = [board_loop(k) for k in range(args.loops)]
    stream = b"".join(loops_data)
    per_loop = len(loops_data[0])
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
    print(f"board -> Pi: {per_loop} bytes a loop, {per_loop * LOOP_HZ:.0f} bytes/s at {LOOP_HZ:.0f} Hz, "
          f"{100 * per_loop * LOOP_HZ / LINE_BYTES_PER_S:.0f} % of a 115200 baud line")
    for name, fn in (("decoder", lambda: time_decoder(stream, args.loops)),
                     ("bridge node", lambda: time_bridge(loops_data))):
        runs = [fn() for _ in range(args.repeat)]
        median, best = statistics.median(runs), min(runs)
        print(f"{name}: {median * 1e6:.0f} us a loop median, {best * 1e6:.0f} us best "
              f"({100 * median * LOOP_HZ:.2f} % of a core at {LOOP_HZ:.0f} Hz)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
