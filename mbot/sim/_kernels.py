"""Numba kernels of the simulator: ray casting, disc-against-walls tests and flood fill on a wall grid.

Every kernel takes the wall grid as a 2-D uint8 array (row = y index, nonzero = wall), its origin and its
cell size in metres. Cells outside the grid count as walls for the robot's body (the world ends there) and
as empty space for the lidar (nothing to reflect a beam).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _axis_start(g, cell, d):
    """Along one axis from grid coordinate g in `cell`, direction component d: (cell step, distance to the
    first cell boundary, distance between boundaries), in cells."""
    if d > 0.0:
        return 1, (cell + 1 - g) / d, 1.0 / d
    if d < 0.0:
        return -1, (g - cell) / -d, -1.0 / d
    return 0, np.inf, np.inf


@njit(cache=True)
def _cast_one(walls, origin_x, origin_y, cell_m, x0, y0, angle, max_range):
    """Distance from (x0, y0) along `angle` to the first wall cell, or inf when none within max_range."""
    height, width = walls.shape
    gx = (x0 - origin_x) / cell_m
    gy = (y0 - origin_y) / cell_m
    i = int(math.floor(gx))
    j = int(math.floor(gy))
    if 0 <= i < width and 0 <= j < height and walls[j, i] != 0:
        return 0.0
    # Amanatides-Woo traversal in cell units: t is the distance travelled, in cells.
    step_i, t_max_x, t_delta_x = _axis_start(gx, i, math.cos(angle))
    step_j, t_max_y, t_delta_y = _axis_start(gy, j, math.sin(angle))
    limit = max_range / cell_m
    while True:
        if t_max_x < t_max_y:
            t = t_max_x
            t_max_x += t_delta_x
            i += step_i
        else:
            t = t_max_y
            t_max_y += t_delta_y
            j += step_j
        if t > limit:
            return np.inf
        inside = 0 <= i < width and 0 <= j < height
        if inside:
            if walls[j, i] != 0:
                return t * cell_m
        else:
            # Outside the grid nothing reflects; stop once the ray moves away from it for good.
            if (i < 0 and step_i <= 0) or (i >= width and step_i >= 0) or \
               (j < 0 and step_j <= 0) or (j >= height and step_j >= 0):
                return np.inf


@njit(cache=True)
def raycast(walls, origin_x, origin_y, cell_m, xs, ys, angles, max_range, out):
    """Fill out[k] with the distance from (xs[k], ys[k]) along angles[k] to the first wall (inf if none)."""
    for k in range(xs.shape[0]):
        out[k] = _cast_one(walls, origin_x, origin_y, cell_m, xs[k], ys[k], angles[k], max_range)


@njit(cache=True)
def disc_hits_wall(walls, origin_x, origin_y, cell_m, x, y, radius):
    """True when the open disc of `radius` at (x, y) overlaps a wall cell or leaves the grid."""
    height, width = walls.shape
    i_lo = int(math.floor((x - radius - origin_x) / cell_m))
    i_hi = int(math.floor((x + radius - origin_x) / cell_m))
    j_lo = int(math.floor((y - radius - origin_y) / cell_m))
    j_hi = int(math.floor((y + radius - origin_y) / cell_m))
    r2 = radius * radius
    for j in range(j_lo, j_hi + 1):
        cy0 = origin_y + j * cell_m
        ny = min(max(y, cy0), cy0 + cell_m)
        for i in range(i_lo, i_hi + 1):
            if 0 <= i < width and 0 <= j < height and walls[j, i] == 0:
                continue
            cx0 = origin_x + i * cell_m
            nx = min(max(x, cx0), cx0 + cell_m)
            if (nx - x) ** 2 + (ny - y) ** 2 < r2:
                return True
    return False


@njit(cache=True)
def clearance_mask(walls, origin_x, origin_y, cell_m, radius, out):
    """out[j, i] = 1 where a disc of `radius` centred on cell (i, j) touches no wall (configuration space)."""
    height, width = walls.shape
    for j in range(height):
        y = origin_y + (j + 0.5) * cell_m
        for i in range(width):
            x = origin_x + (i + 0.5) * cell_m
            out[j, i] = 0 if disc_hits_wall(walls, origin_x, origin_y, cell_m, x, y, radius) else 1


@njit(cache=True)
def flood_fill(mask, start_i, start_j, out):
    """out[j, i] = 1 for every nonzero cell of `mask` 4-connected to (start_i, start_j)."""
    height, width = mask.shape
    out[:, :] = 0
    if not (0 <= start_i < width and 0 <= start_j < height) or mask[start_j, start_i] == 0:
        return
    stack = np.empty(height * width, np.int64)
    top = 0
    stack[top] = start_j * width + start_i
    top += 1
    out[start_j, start_i] = 1
    while top > 0:
        top -= 1
        cell = stack[top]
        j = cell // width
        i = cell - j * width
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            ni = i + di
            nj = j + dj
            if 0 <= ni < width and 0 <= nj < height and mask[nj, ni] != 0 and out[nj, ni] == 0:
                out[nj, ni] = 1
                stack[top] = nj * width + ni
                top += 1
