"""Geometry on paths (lists of poses): the nearest point of a path to a position."""

from __future__ import annotations

import math
from collections.abc import Sequence

from mbot.geometry import Pose


def nearest_point_on_path(path: Sequence[Pose], x: float, y: float, first_segment: int = 0) -> tuple[int, float, float]:
    """(segment index, point x, y in metres) of the point nearest to (x, y) on segments `first_segment` onward."""
    best = (math.inf, first_segment, path[first_segment].x, path[first_segment].y)
    for k in range(first_segment, len(path) - 1):
        ax, ay, bx, by = path[k].x, path[k].y, path[k + 1].x, path[k + 1].y
        dx, dy = bx - ax, by - ay
        length2 = dx * dx + dy * dy
        t = 0.0 if length2 == 0 else min(1.0, max(0.0, ((x - ax) * dx + (y - ay) * dy) / length2))
        px, py = ax + t * dx, ay + t * dy
        d2 = (px - x) ** 2 + (py - y) ** 2
        if d2 < best[0]:
            best = (d2, k, px, py)
    return best[1], best[2], best[3]
