"""Numba kernels of global localization (kept apart from slam/_kernels.py, which the mapping side owns)."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, fastmath=True)
def score_fine_table(poses, ends_m, table, origin_x_m, origin_y_m, cell_m, outside_value, out):
    """out[p] = sum over beams of table[cell holding the beam's end] for particle p.

    poses: (n, 3) x, y, theta; ends_m: (m, 2) beam end points in the robot frame (metres); table: (h, w)
    per-cell log-likelihood, cell (i, j) covering [origin + i * cell_m, origin + (i + 1) * cell_m); an end
    outside the table scores `outside_value`.
    """
    height, width = table.shape
    inv = 1.0 / cell_m
    for p in range(poses.shape[0]):
        c = math.cos(poses[p, 2])
        s = math.sin(poses[p, 2])
        px = (poses[p, 0] - origin_x_m) * inv
        py = (poses[p, 1] - origin_y_m) * inv
        total = 0.0
        for k in range(ends_m.shape[0]):
            u = px + (c * ends_m[k, 0] - s * ends_m[k, 1]) * inv
            v = py + (s * ends_m[k, 0] + c * ends_m[k, 1]) * inv
            if 0.0 <= u < width and 0.0 <= v < height:
                total += table[int(v), int(u)]
            else:
                total += outside_value
        out[p] = total
