"""Plane geometry shared by every component: poses in metres and radians, angle wrapping, pose arithmetic."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# No MBot gets this far from where its frames start (float32 positions keep millimetres only to ~16 km),
# nor turns this many times (an unwrapped heading of 16000 turns): a message or file that says so is
# corrupt, and its numbers would swamp every sum they entered (and cos/sin of a huge angle disagree with
# its wrap).
MAX_POSITION_M = 1e4
MAX_ANGLE_RAD = 1e5


def wrap_angle(theta_rad: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    wrapped = math.remainder(theta_rad, 2 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


@dataclass(frozen=True)
class Pose:
    """A robot pose: position in metres, heading in radians counter-clockwise from +x, time in microseconds."""

    x: float
    y: float
    theta: float
    utime: int = 0

    def distance_to(self, other: Pose) -> float:
        """Euclidean distance in metres between the two positions."""
        return math.hypot(other.x - self.x, other.y - self.y)

    def is_finite(self) -> bool:
        return math.isfinite(self.x) and math.isfinite(self.y) and math.isfinite(self.theta)


def relative_pose(base: Pose, other: Pose) -> tuple[float, float, float]:
    """`other` expressed in the frame of `base`: (x, y, theta) in metres and radians."""
    c, s = math.cos(base.theta), math.sin(base.theta)
    dx, dy = other.x - base.x, other.y - base.y
    return c * dx + s * dy, -s * dx + c * dy, wrap_angle(other.theta - base.theta)


def relative_poses(base: np.ndarray, other: np.ndarray) -> np.ndarray:
    """`relative_pose` row by row: (n, 3) arrays of x, y, theta in, (n, 3) out (theta wrapped to [-pi, pi))."""
    c, s = np.cos(base[:, 2]), np.sin(base[:, 2])
    dx, dy = other[:, 0] - base[:, 0], other[:, 1] - base[:, 1]
    return np.column_stack((c * dx + s * dy, -s * dx + c * dy,
                            np.remainder(other[:, 2] - base[:, 2] + np.pi, 2 * np.pi) - np.pi))


def compose(base: Pose, delta: Pose | tuple[float, float, float], utime: int | None = None) -> Pose:
    """base (+) delta: the pose reached from `base` by moving `delta` (x, y, theta) in base's own frame.

    The result's utime is `utime` when given, else the delta's when it is a Pose (a pose carried into the
    parent frame keeps its time), else base's.
    """
    c, s = math.cos(base.theta), math.sin(base.theta)
    if isinstance(delta, Pose):
        dx, dy, dtheta, stamp = delta.x, delta.y, delta.theta, delta.utime
    else:
        (dx, dy, dtheta), stamp = delta, base.utime
    return Pose(base.x + c * dx - s * dy, base.y + s * dx + c * dy, wrap_angle(base.theta + dtheta),
                stamp if utime is None else int(utime))


def inverse(pose: Pose) -> Pose:
    """The pose whose composition with `pose` is the identity (same utime)."""
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    return Pose(-c * pose.x - s * pose.y, s * pose.x - c * pose.y, wrap_angle(-pose.theta), pose.utime)


def interpolate(a: Pose, b: Pose, utime: int) -> Pose:
    """The pose at `utime` on the straight line from `a` to `b` (heading along the shorter turn); `a` when the
    two share a time."""
    span = b.utime - a.utime
    f = 0.0 if span <= 0 else (utime - a.utime) / span
    return Pose(a.x + f * (b.x - a.x), a.y + f * (b.y - a.y), wrap_angle(a.theta + f * wrap_angle(b.theta - a.theta)),
                int(utime))
