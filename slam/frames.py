"""Pose arithmetic in the plane: one pose seen from another, composition, interpolation in time."""

from __future__ import annotations

import math

from mbot.geometry import Pose, wrap_angle


def relative_pose(base: Pose, other: Pose) -> tuple[float, float, float]:
    """`other` expressed in the frame of `base`: (x, y, theta) in metres and radians."""
    c, s = math.cos(base.theta), math.sin(base.theta)
    dx, dy = other.x - base.x, other.y - base.y
    return c * dx + s * dy, -s * dx + c * dy, wrap_angle(other.theta - base.theta)


def compose(base: Pose, delta: tuple[float, float, float], utime: int | None = None) -> Pose:
    """The pose reached from `base` by moving `delta` (x, y, theta) in base's own frame."""
    c, s = math.cos(base.theta), math.sin(base.theta)
    dx, dy, dtheta = delta
    return Pose(base.x + c * dx - s * dy, base.y + s * dx + c * dy, wrap_angle(base.theta + dtheta),
                base.utime if utime is None else int(utime))


def interpolate(a: Pose, b: Pose, utime: int) -> Pose:
    """The pose at `utime` on the straight line from `a` to `b` (heading along the shorter turn)."""
    span = b.utime - a.utime
    f = 0.0 if span <= 0 else (utime - a.utime) / span
    return Pose(a.x + f * (b.x - a.x), a.y + f * (b.y - a.y), wrap_angle(a.theta + f * wrap_angle(b.theta - a.theta)),
                int(utime))
