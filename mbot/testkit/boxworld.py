"""A synthetic world for SLAM tests: axis-aligned boxes, exact ray casting, and a robot driving a plan in it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import lcm
import numpy as np

from mbot.geometry import Pose, wrap_angle
from mbot.messages import pose_to_msg, scan_to_msg
from mbot.scan import LidarScan
from lcmtypes import odometry_t, pose_xyt_t


def room(width_m: float, height_m: float, wall_m: float = 0.1, x0: float = 0.0, y0: float = 0.0) -> list:
    """The four walls of a room whose inside is [x0, x0 + width] x [y0, y0 + height]."""
    x1, y1 = x0 + width_m, y0 + height_m
    return [(x0 - wall_m, y0 - wall_m, x1 + wall_m, y0), (x0 - wall_m, y1, x1 + wall_m, y1 + wall_m),
            (x0 - wall_m, y0, x0, y1), (x1, y0, x1 + wall_m, y1)]


def cast(boxes: list, x, y, angles: np.ndarray) -> np.ndarray:
    """Distance from (x, y) (scalars or arrays like `angles`) along each world angle to the nearest box face.

    inf where a ray meets no box.
    """
    dx, dy = np.cos(angles), np.sin(angles)
    best = np.full(angles.shape, np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for (bx0, by0, bx1, by1) in boxes:
            tx0, tx1 = (bx0 - x) / dx, (bx1 - x) / dx
            ty0, ty1 = (by0 - y) / dy, (by1 - y) / dy
            t_near = np.maximum(np.minimum(tx0, tx1), np.minimum(ty0, ty1))
            t_far = np.minimum(np.maximum(tx0, tx1), np.maximum(ty0, ty1))
            hit = (t_far >= np.maximum(t_near, 0)) & np.isfinite(t_near)
            t = np.where(t_near > 0, t_near, t_far)
            best = np.where(hit & (t > 0) & (t < best), t, best)
    return best


@dataclass
class Drive:
    """A robot following (speed m/s, turn rate rad/s, duration s) segments from a start pose."""

    start: Pose
    segments: list

    def pose_at(self, t_s: float) -> Pose:
        x, y, th = self.start.x, self.start.y, self.start.theta
        for v, w, duration in self.segments:
            dt = min(duration, max(0.0, t_s))
            if abs(w) < 1e-12:
                x, y = x + v * dt * math.cos(th), y + v * dt * math.sin(th)
            else:
                x += v / w * (math.sin(th + w * dt) - math.sin(th))
                y -= v / w * (math.cos(th + w * dt) - math.cos(th))
            th = wrap_angle(th + w * dt)
            t_s -= duration
            if t_s <= 0:
                break
        return Pose(x, y, th)

    @property
    def duration_s(self) -> float:
        return sum(d for _, _, d in self.segments)


def square_drive(side_m: float = 1.0, speed: float = 0.25, turn_rate: float = 1.0, start=Pose(0, 0, 0)) -> Drive:
    """Drive a square counter-clockwise, turning in place at each corner."""
    segments = []
    for _ in range(4):
        segments += [(speed, 0.0, side_m / speed), (0.0, turn_rate, (math.pi / 2) / turn_rate)]
    return Drive(start, segments)


def scan_at(boxes: list, drive: Drive, t_end_s: float, t0_us: int, period_s: float = 0.1, beams: int = 300,
            noise_m: float = 0.0, rng: np.random.Generator | None = None, max_range_m: float = 12.0) -> LidarScan:
    """One rotation ending at `t_end_s`, each beam cast from the pose at its own time (a moving scan)."""
    thetas = np.linspace(0.0, 2 * np.pi, beams, endpoint=False)
    beam_times_s = t_end_s - period_s + (np.arange(beams) + 1) * period_s / beams
    poses = np.array([(p.x, p.y, p.theta) for p in map(drive.pose_at, beam_times_s)])
    ranges = cast(boxes, poses[:, 0], poses[:, 1], poses[:, 2] - thetas)
    if noise_m and rng is not None:
        ranges = ranges + rng.normal(0.0, noise_m, beams)
    ranges = np.where(np.isfinite(ranges) & (ranges <= max_range_m), ranges, 0.0)
    times = (t0_us + np.round(beam_times_s * 1e6)).astype(np.int64)
    return LidarScan(int(t0_us + round(t_end_s * 1e6)), ranges.astype(np.float32), thetas.astype(np.float32),
                     times, np.full(beams, 47.0, np.float32))


def odometry_at(drive: Drive, t_s: float, t0_us: int, scale: float = 1.0) -> Pose:
    """Odometry in its own frame (starting at 0, 0, 0) with a distance scale error, at time t_s."""
    start, pose = drive.start, drive.pose_at(t_s)
    c, s = math.cos(-start.theta), math.sin(-start.theta)
    dx, dy = pose.x - start.x, pose.y - start.y
    return Pose(scale * (c * dx - s * dy), scale * (s * dx + c * dy), wrap_angle(pose.theta - start.theta),
                int(t0_us + round(t_s * 1e6)))


def true_pose_at(drive: Drive, t_s: float, t0_us: int) -> Pose:
    p = drive.pose_at(t_s)
    return Pose(p.x, p.y, p.theta, int(t0_us + round(t_s * 1e6)))


def write_log(path, boxes: list, drive: Drive, t0_us: int = 1_700_000_000_000_000, scan_period_s: float = 0.1,
              odometry_period_s: float = 0.02, beams: int = 300, odometry_scale: float = 1.0,
              noise_m: float = 0.0, seed: int = 0) -> None:
    """An LCM log of the drive: LIDAR, ODOMETRY and TRUE_POSE, each stamped at its own time."""
    rng = np.random.default_rng(seed)
    events = []
    n_odo = int(drive.duration_s / odometry_period_s) + 1
    for k in range(n_odo):
        t = k * odometry_period_s
        events.append((t, "ODOMETRY", pose_to_msg(odometry_at(drive, t, t0_us, odometry_scale), odometry_t)))
        events.append((t, "TRUE_POSE", pose_to_msg(true_pose_at(drive, t, t0_us), pose_xyt_t)))
    n_scan = int(drive.duration_s / scan_period_s)
    for k in range(1, n_scan + 1):
        t = k * scan_period_s
        scan = scan_at(boxes, drive, t, t0_us, scan_period_s, beams, noise_m, rng)
        events.append((t + 0.005, "LIDAR", scan_to_msg(scan)))  # a driver publishes just after the rotation
    events.sort(key=lambda e: e[0])
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for t, channel, msg in events:
        log.write_event(int(t0_us + round(t * 1e6)), channel, msg.encode())
    log.close()
