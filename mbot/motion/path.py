"""Paths as the follower sees them: legs between stops, each resampled at a fixed interval (seed Table X)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mbot.geometry import Pose, wrap_angle

_MIN_SEGMENT_M = 1e-6


@dataclass(frozen=True)
class Leg:
    """A stretch of path driven without stopping: points every `interval_m` along the polyline, with
    cumulative distance `s_m`, ending with heading `end_heading_rad` wanted before the next leg."""

    xy: np.ndarray          # (n, 2) float64, n >= 1
    s_m: np.ndarray         # (n,) float64, s_m[0] = 0
    end_heading_rad: float

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1])

    @property
    def start_heading_rad(self) -> float:
        """Direction of the first stretch of the leg (the end heading for a leg of no length)."""
        if len(self.xy) < 2:
            return self.end_heading_rad
        d = self.xy[1] - self.xy[0]
        return math.atan2(d[1], d[0])

    def tangent_at(self, index: int) -> float:
        if len(self.xy) < 2:
            return self.end_heading_rad
        i = min(max(index, 0), len(self.xy) - 2)
        d = self.xy[i + 1] - self.xy[i]
        return math.atan2(d[1], d[0])

    def closest_index(self, x: float, y: float, start: int, window_m: float) -> int:
        """Index of the point nearest (x, y) among those from `start` to `window_m` further along; the
        search never goes back, so a path that crosses itself is followed in order."""
        end = int(np.searchsorted(self.s_m, self.s_m[start] + window_m, side="right"))
        pts = self.xy[start:max(end, start + 1)]
        d2 = (pts[:, 0] - x) ** 2 + (pts[:, 1] - y) ** 2
        return start + int(np.argmin(d2))

    def index_at(self, s_m: float) -> int:
        return min(int(np.searchsorted(self.s_m, s_m, side="left")), len(self.s_m) - 1)


def resample(vertices: np.ndarray, interval_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Points every `interval_m` along a polyline (its vertices kept), and their cumulative distances."""
    points = [vertices[0]]
    for a, b in zip(vertices[:-1], vertices[1:]):
        length = float(np.hypot(*(b - a)))
        n = max(1, math.ceil(length / interval_m))
        t = np.arange(1, n + 1) / n
        points.extend(a + (b - a) * t[:, None])
    xy = np.asarray(points, np.float64)
    steps = np.hypot(*np.diff(xy, axis=0).T)
    return xy, np.concatenate(([0.0], np.cumsum(steps)))


def split_legs(path: Sequence[Pose], corner_stop_rad: float, interval_m: float) -> list[Leg]:
    """Cut a path at every vertex where its direction turns by more than `corner_stop_rad` (the robot stops
    there and turns in place), dropping repeated points. The last leg ends with the last pose's heading."""
    vertices = [np.array([path[0].x, path[0].y])]
    for p in path[1:]:
        v = np.array([p.x, p.y])
        if np.hypot(*(v - vertices[-1])) > _MIN_SEGMENT_M:
            vertices.append(v)
    final_heading = path[-1].theta
    if len(vertices) == 1:
        xy = vertices[0][None, :]
        return [Leg(xy, np.zeros(1), final_heading)]
    directions = [math.atan2(*(b - a)[::-1]) for a, b in zip(vertices[:-1], vertices[1:])]
    legs, first = [], 0
    for k in range(1, len(vertices) - 1):
        turn = wrap_angle(directions[k] - directions[k - 1])
        if abs(turn) > corner_stop_rad:
            legs.append(_leg(vertices[first:k + 1], directions[k], interval_m))
            first = k
    legs.append(_leg(vertices[first:], final_heading, interval_m))
    return legs


def _leg(vertices: list[np.ndarray], end_heading: float, interval_m: float) -> Leg:
    xy, s = resample(np.asarray(vertices), interval_m)
    return Leg(xy, s, end_heading)
