"""The part of a path still ahead of the robot, and where it first turns unsafe on a newer map."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from mbot.geometry import Pose
from planner.astar import is_path_safe
from planner.distance import DistanceGrid
from planner.paths import nearest_point_on_path


def path_ahead(path: Sequence[Pose], x_m: float, y_m: float, first_segment: int = 0) -> tuple[int, list[Pose]]:
    """(segment index, poses): the robot's nearest point on `path` (searching from `first_segment` on) and
    the path from there to the end."""
    k, px, py = nearest_point_on_path(list(path), x_m, y_m, first_segment)
    return k, [Pose(px, py, path[k].theta), *path[k + 1:]]


def first_unsafe_m(path: Sequence[Pose], distances: DistanceGrid, radius_m: float) -> float | None:
    """Metres along `path` to its first point within `radius_m` of an obstacle on `distances`' map (points
    checked every quarter cell; outside the map counts as unsafe), or None when the whole path is safe
    (`planner.astar.is_path_safe`, which checks every cell a segment touches, has the last word: 0.0 when
    it finds a stretch the sampling missed)."""
    if is_path_safe(path, distances, radius_m):
        return None
    grid = distances.grid
    step = grid.meters_per_cell / 4
    travelled = 0.0
    for a, b in zip(path, [*path[1:], path[-1]]):
        length = a.distance_to(b)
        n = max(1, math.ceil(length / step))
        t = np.arange(n + 1) / n
        xs, ys = a.x + (b.x - a.x) * t, a.y + (b.y - a.y) * t
        i = np.floor((xs - grid.origin_x_m) / grid.meters_per_cell).astype(np.int64)
        j = np.floor((ys - grid.origin_y_m) / grid.meters_per_cell).astype(np.int64)
        inside = (i >= 0) & (i < grid.width) & (j >= 0) & (j < grid.height)
        clearance = np.zeros(t.shape)
        clearance[inside] = distances.distances_m[j[inside], i[inside]]
        bad = np.nonzero(clearance <= radius_m)[0]
        if bad.size:
            return travelled + float(t[bad[0]]) * length
        travelled += length
    return 0.0
