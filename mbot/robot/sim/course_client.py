"""A stand-in for the BotLab course's pygame simulator, quirks and all, as its own process.

    python -m mbot.robot.sim.course_client --world boxes --seed 2 --truth truth.txt [--scan-hz 1 --late 3]

It speaks LCM the way that simulator does, not the way our stack does: LIDAR with utime 0 and beam `times`
in `time.perf_counter()` microseconds (the clock of its ODOMETRY utime), the newest beam first and the times
running backwards over ~100 ms; a random first beam angle and thetas never wrapped (up to ~4 pi);
intensities 0; a beam that hits nothing reads exactly its maximum range (8.0 m); scans published late
(0.2-0.7 s at the median, up to ~2.5 s) and at 1-5 Hz at times; no TRUE_POSE; and no motor-command watchdog
(the last MBOT_MOTOR_COMMAND drives on for ever). Its robot is a disc moving as commanded in one of our
worlds (`mbot.robot.sim.worlds`, walls from `World.raycast`); its odometry drifts a little. Its truth (perf_counter
microseconds, x, y, theta in the frame of the start pose, where its odometry starts) goes to `--truth`
at exit, for tests to judge SLAM by.
"""

from __future__ import annotations

import argparse
import math
import signal
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import lcm
import numpy as np

from lcmtypes import lidar_t, mbot_motor_command_t, odometry_t
from mbot import channels
from mbot.geometry import Pose, wrap_angle
from mbot.robot.params import RobotParams
from mbot.runtime.live import resolve_lcm_url
from mbot.robot.sim.world import World
from mbot.robot.sim.worlds import GENERATORS, make_world


@dataclass(frozen=True)
class CourseClientParams:
    """`scan_hz` None: 10 Hz with spells of 1-5 Hz (`slow_share` of the time, spells of `spell_s`);
    `late_s` None: each scan late by a log-normal draw (median `late_median_s`, at most `late_max_s`)."""

    beams: int = 180
    sweep_s: float = 0.1                  # the beam times of a scan span this
    max_range_m: float = 8.0
    range_noise_m: float = 0.003
    scan_hz: float | None = None
    slow_share: float = 0.3
    spell_s: float = 4.0
    late_s: float | None = None
    late_median_s: float = 0.45
    late_sigma: float = 0.8
    late_max_s: float = 2.5
    odometry_hz: float = 50.0
    physics_hz: float = 200.0
    odometry_scale: float = 1.01          # the odometry's distances are 1 % long ...
    odometry_turn_scale: float = 0.99     # ... and its turns 1 % short
    seed: int = 0


class CourseClient:
    """The simulated robot, its lidar and its LCM traffic, stepped by `run` on the real clock."""

    def __init__(self, world: World, start: Pose, url: str, params: CourseClientParams = CourseClientParams()):
        self.world, self.start, self.params = world, start, params
        self.radius_m = RobotParams().robot_radius_m
        self.lc = lcm.LCM(url)
        self.lc.subscribe(channels.MBOT_MOTOR_COMMAND, self._on_command)
        self.rng = np.random.default_rng(params.seed)
        self.command = (0.0, 0.0)
        self.truth = start                         # world frame
        self.odometry = Pose(0.0, 0.0, 0.0)
        self.history: deque[tuple[int, float, float, float]] = deque(maxlen=1000)   # (us, x, y, theta) world
        self.truth_log: list[tuple[int, float, float, float]] = []   # the same at each odometry message
        self.outbox: deque[tuple[float, lidar_t]] = deque()   # (publish at, scan)
        self.scans = self.collisions = 0
        self._stop = False

    def _on_command(self, _channel: str, data: bytes) -> None:
        msg = mbot_motor_command_t.decode(data)
        self.command = (float(msg.trans_v), float(msg.angular_v))   # kept until the next: no watchdog

    def stop(self, *_args) -> None:
        self._stop = True

    def run(self, truth_path: Path | None, duration_s: float | None = None) -> None:
        p = self.params
        now = time.perf_counter()
        self._record(now)
        next_odometry = next_scan = now
        end = None if duration_s is None else now + duration_s
        try:
            while not self._stop and (end is None or now < end):
                try:
                    self.lc.handle_timeout(max(1, round(1000 / p.physics_hz)))
                except OSError:   # a signal came while waiting (EINTR): stop if it was the one to stop
                    time.sleep(0.001)   # (its Python handler runs once the interpreter is back)
                    if not self._stop:
                        raise
                later = time.perf_counter()
                self._move(later - now)
                now = later
                self._record(now)
                if now >= next_odometry:
                    self._publish_odometry(now)
                    next_odometry = now + 1.0 / p.odometry_hz
                if now >= next_scan:
                    self._queue_scan(now)
                    next_scan = now + 1.0 / self._scan_hz(now)
                while self.outbox and self.outbox[0][0] <= now:
                    self.lc.publish(channels.LIDAR, self.outbox.popleft()[1].encode())
        finally:
            if truth_path is not None:
                self._write_truth(truth_path)

    def _move(self, dt_s: float) -> None:
        v, w = self.command
        t, o, p = self.truth, self.odometry, self.params
        heading = t.theta + 0.5 * w * dt_s
        moved = Pose(t.x + v * dt_s * math.cos(heading), t.y + v * dt_s * math.sin(heading),
                     wrap_angle(t.theta + w * dt_s))
        if not self.world.disc_is_free(moved.x, moved.y, self.radius_m):
            self.collisions += 1
            moved = Pose(t.x, t.y, moved.theta)     # against a wall it only turns
            v = 0.0
        self.truth = moved
        d, dtheta = v * dt_s * p.odometry_scale, w * dt_s * p.odometry_turn_scale
        mid = o.theta + 0.5 * dtheta
        self.odometry = Pose(o.x + d * math.cos(mid), o.y + d * math.sin(mid), wrap_angle(o.theta + dtheta))

    def _record(self, now: float) -> None:
        t = self.truth
        self.history.append((round(now * 1e6), t.x, t.y, t.theta))

    def _publish_odometry(self, now: float) -> None:
        self.truth_log.append(self.history[-1])
        msg = odometry_t()
        msg.utime = round(now * 1e6)
        msg.x, msg.y, msg.theta = self.odometry.x, self.odometry.y, self.odometry.theta
        self.lc.publish(channels.ODOMETRY, msg.encode())

    def _scan_hz(self, now: float) -> float:
        p = self.params
        if p.scan_hz is not None:
            return p.scan_hz
        slow = (now / p.spell_s) % 1.0 < p.slow_share
        return float(self.rng.uniform(1.0, 5.0)) if slow else 10.0

    def _queue_scan(self, now: float) -> None:
        p = self.params
        n = p.beams
        times = round(now * 1e6) - np.round(np.arange(n) * (p.sweep_s * 1e6 / n)).astype(np.int64)  # newest first
        first = self.rng.uniform(0.0, 2 * math.pi)
        thetas = first + 2 * math.pi * (n - 1 - np.arange(n)) / n   # clockwise with time, never wrapped
        poses = self._truth_at(times)
        ranges = self.world.raycast(poses[:, 0], poses[:, 1], poses[:, 2] - thetas, p.max_range_m)
        ranges = ranges + self.rng.normal(0.0, p.range_noise_m, n)
        ranges = np.where(np.isfinite(ranges) & (ranges < p.max_range_m), ranges, p.max_range_m)
        msg = lidar_t()
        msg.utime = 0
        msg.num_ranges = n
        msg.ranges = ranges.astype(np.float32).tolist()
        msg.thetas = thetas.astype(np.float32).tolist()
        msg.times = times.tolist()
        msg.intensities = [0.0] * n
        late = p.late_s if p.late_s is not None else min(p.late_max_s, p.late_median_s * math.exp(
            p.late_sigma * float(self.rng.standard_normal())))
        at = max(now + late, self.outbox[-1][0] if self.outbox else 0.0)   # one queue: scans stay in order
        self.outbox.append((at, msg))
        self.scans += 1

    def _truth_at(self, times_us: np.ndarray) -> np.ndarray:
        h = np.array(self.history)
        theta = np.unwrap(h[:, 3])
        return np.column_stack([np.interp(times_us, h[:, 0], h[:, k]) for k in (1, 2)]
                               + [np.interp(times_us, h[:, 0], theta)])

    def _write_truth(self, path: Path) -> None:
        """The truth in the odometry's frame (its start pose at 0 0 0), one 'utime x y theta' line a sample."""
        s = self.start
        c, sn = math.cos(s.theta), math.sin(s.theta)
        lines = []
        for utime, x, y, theta in self.truth_log:
            dx, dy = x - s.x, y - s.y
            lines.append(f"{utime} {c * dx + sn * dy:.5f} {-sn * dx + c * dy:.5f} {wrap_angle(theta - s.theta):.5f}")
        path.write_text("\n".join(lines) + "\n")


def with_slits(world: World, count: int, width_m: float = 0.1) -> World:
    """The world with `count` slits through its left wall, too narrow for the robot: beams through them see
    nothing (the world ends beyond), the no-returns the course simulator reads as 8.0 m."""
    walls = world.walls.copy()
    rows = max(1, round(width_m / world.meters_per_cell))
    for k in range(count):
        top = round((k + 1) * walls.shape[0] / (count + 1))
        for row in range(top, min(top + rows, walls.shape[0])):
            wall = np.flatnonzero(walls[row] == 0)
            walls[row, :wall[0] if wall.size else 0] = 0
    return World(walls, world.origin_x_m, world.origin_y_m, world.meters_per_cell, world.patches, world.base_surface)


def read_truth(path: str | Path) -> np.ndarray:
    """(n, 4) utime, x, y, theta of a truth file written at exit."""
    return np.loadtxt(path, ndmin=2)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m mbot.robot.sim.course_client", description=__doc__.split("\n")[0])
    parser.add_argument("--world", choices=sorted(GENERATORS), default="boxes")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--truth", type=Path, help="write the truth here at exit")
    parser.add_argument("--scan-hz", type=float, help="a steady scan rate instead of 10 Hz with slow spells")
    parser.add_argument("--late", type=float, help="every scan this many seconds late instead of a random delay")
    parser.add_argument("--slits", type=int, default=2, help="slits in the left wall beams escape through (default 2)")
    parser.add_argument("--duration", type=float, help="stop after this many seconds (default: at SIGTERM)")
    parser.add_argument("--lcm-url")
    args = parser.parse_args(argv)
    world, start = make_world(args.world, args.seed)
    world = with_slits(world, args.slits)
    params = CourseClientParams(scan_hz=args.scan_hz, late_s=args.late, seed=args.seed)
    client = CourseClient(world, start, resolve_lcm_url(args.lcm_url), params)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, client.stop)
    client.run(args.truth, args.duration)
    print(f"course client: {client.scans} scans, {client.collisions} collision steps", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
