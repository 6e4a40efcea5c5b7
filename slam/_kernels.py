"""Numba kernels of the SLAM hot loops, on plain arrays; the public modules check shapes and dtypes."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Squared distance standing for "no obstacle" in the distance transform: far above any real grid's
# (20000 cells)^2 = 4e8, and small enough that float64 keeps cell-level precision beside it.
NO_OBSTACLE_SQ = 1e12


@njit(cache=True)
def _wrap(theta):
    """Wrap an angle to (-pi, pi]."""
    t = theta - 2.0 * math.pi * math.floor((theta + math.pi) / (2.0 * math.pi))  # in [-pi, pi)
    return t + 2.0 * math.pi if t <= -math.pi else t


@njit(cache=True)
def _add_saturating(cells, i, j, delta):
    value = np.int32(cells[j, i]) + delta
    if value > 127:
        value = 127
    elif value < -128:
        value = -128
    cells[j, i] = value


@njit(cache=True)
def _floor_cell(coord_cells):
    """Floor of a coordinate in cell units, as an integer; far-away values are clamped (never overflow)."""
    if coord_cells < -1e9:
        return -1_000_000_000
    if coord_cells > 1e9:
        return 1_000_000_000
    return int(math.floor(coord_cells))


@njit(cache=True)
def trace_rays(cells, origin_x_m, origin_y_m, meters_per_cell, starts_xy, ends_xy, hits, hit_odds, miss_odds):
    """Log-odds update of `cells` (int8, [row, col]) for each beam from starts_xy[k] to ends_xy[k] (metres).

    Every cell a Bresenham line passes loses `miss_odds`; the end cell gains `hit_odds` when hits[k],
    else it loses `miss_odds` too (free up to there, no obstacle seen). Values saturate at the int8 bounds;
    cells outside the grid are skipped. Returns the number of beams whose end cell lay outside the grid.
    """
    height, width = cells.shape
    inv = 1.0 / meters_per_cell
    outside = 0
    for k in range(starts_xy.shape[0]):
        x = _floor_cell((starts_xy[k, 0] - origin_x_m) * inv)
        y = _floor_cell((starts_xy[k, 1] - origin_y_m) * inv)
        x1 = _floor_cell((ends_xy[k, 0] - origin_x_m) * inv)
        y1 = _floor_cell((ends_xy[k, 1] - origin_y_m) * inv)
        dx = abs(x1 - x)
        dy = -abs(y1 - y)
        sx = 1 if x < x1 else -1
        sy = 1 if y < y1 else -1
        err = dx + dy
        while x != x1 or y != y1:
            if 0 <= x < width and 0 <= y < height:
                _add_saturating(cells, x, y, -miss_odds)
            e2 = 2 * err
            if e2 >= dy:
                err += dy
                x += sx
            if e2 <= dx:
                err += dx
                y += sy
        if 0 <= x1 < width and 0 <= y1 < height:
            _add_saturating(cells, x1, y1, hit_odds if hits[k] else -miss_odds)
        else:
            outside += 1
    return outside


@njit(cache=True)
def score_simplified(poses, ends_cells, steps_cells, cells, origin_x_m, origin_y_m, meters_per_cell,
                     neighbour_fraction, out):
    """The seed's simplified likelihood field score of each particle into out[n].

    poses: (n, 3) x, y, theta in metres/radians. ends_cells: (m, 2) beam end points in the robot frame, in
    cell units. steps_cells: (m, 2) one cell along each beam's direction, robot frame. A beam whose end cell
    is occupied (log-odds > 0) adds that log-odds; otherwise the better of the cells just before and just
    after the end along the beam adds `neighbour_fraction` of its log-odds when positive.
    """
    height, width = cells.shape
    inv = 1.0 / meters_per_cell
    for p in range(poses.shape[0]):
        c = math.cos(poses[p, 2])
        s = math.sin(poses[p, 2])
        px = (poses[p, 0] - origin_x_m) * inv
        py = (poses[p, 1] - origin_y_m) * inv
        total = 0.0
        for k in range(ends_cells.shape[0]):
            ex = px + c * ends_cells[k, 0] - s * ends_cells[k, 1]
            ey = py + s * ends_cells[k, 0] + c * ends_cells[k, 1]
            i = _floor_cell(ex)
            j = _floor_cell(ey)
            odds = 0
            if 0 <= i < width and 0 <= j < height:
                odds = cells[j, i]
            if odds > 0:
                total += odds
                continue
            sx = c * steps_cells[k, 0] - s * steps_cells[k, 1]
            sy = s * steps_cells[k, 0] + c * steps_cells[k, 1]
            best = 0
            i = _floor_cell(ex - sx)
            j = _floor_cell(ey - sy)
            if 0 <= i < width and 0 <= j < height and cells[j, i] > best:
                best = cells[j, i]
            i = _floor_cell(ex + sx)
            j = _floor_cell(ey + sy)
            if 0 <= i < width and 0 <= j < height and cells[j, i] > best:
                best = cells[j, i]
            total += neighbour_fraction * best
        out[p] = total


@njit(cache=True, fastmath=True)
def score_table(poses, ends_cells, table, origin_x_m, origin_y_m, meters_per_cell, outside_value, out):
    """Sum over beams of table[cell of the beam's end point] for each particle, into out[n].

    poses: (n, 3); ends_cells: (m, 2) end points in the robot frame in cell units; table: (h, w) float32
    per-cell log-likelihood; an end point outside the table scores `outside_value`.
    """
    height, width = table.shape
    inv = 1.0 / meters_per_cell
    for p in range(poses.shape[0]):
        c = math.cos(poses[p, 2])
        s = math.sin(poses[p, 2])
        px = (poses[p, 0] - origin_x_m) * inv
        py = (poses[p, 1] - origin_y_m) * inv
        total = 0.0
        for k in range(ends_cells.shape[0]):
            ex = px + c * ends_cells[k, 0] - s * ends_cells[k, 1]
            ey = py + s * ends_cells[k, 0] + c * ends_cells[k, 1]
            if 0.0 <= ex < width and 0.0 <= ey < height:
                total += table[int(ey), int(ex)]
            else:
                total += outside_value
        out[p] = total


@njit(cache=True, fastmath=True)
def score_table_bilinear(poses, ends_cells, padded_table, origin_x_m, origin_y_m, meters_per_cell, outside_value,
                         out):
    """Like `score_table`, interpolating bilinearly between cell centres.

    padded_table: a per-cell table whose outermost ring of cells holds `outside_value`, so that queries near
    the edge blend towards the outside value; origin_x_m, origin_y_m is the corner of its cell (0, 0).
    """
    height, width = padded_table.shape
    inv = 1.0 / meters_per_cell
    for p in range(poses.shape[0]):
        c = math.cos(poses[p, 2])
        s = math.sin(poses[p, 2])
        px = (poses[p, 0] - origin_x_m) * inv - 0.5  # measured from cell centres
        py = (poses[p, 1] - origin_y_m) * inv - 0.5
        total = 0.0
        for k in range(ends_cells.shape[0]):
            u = px + c * ends_cells[k, 0] - s * ends_cells[k, 1]
            v = py + s * ends_cells[k, 0] + c * ends_cells[k, 1]
            if 0.0 <= u < width - 1 and 0.0 <= v < height - 1:
                i = int(u)
                j = int(v)
                fu = u - i
                fv = v - j
                low = padded_table[j, i] + fu * (padded_table[j, i + 1] - padded_table[j, i])
                high = padded_table[j + 1, i] + fu * (padded_table[j + 1, i + 1] - padded_table[j + 1, i])
                total += low + fv * (high - low)
            else:
                total += outside_value
        out[p] = total


@njit(cache=True)
def _distance_transform_1d(f, n, out, v, z):
    """Felzenszwalb-Huttenlocher lower envelope of parabolas: out[q] = min_p (q - p)^2 + f[p]."""
    k = 0
    v[0] = 0
    z[0] = -np.inf
    z[1] = np.inf
    for q in range(1, n):
        s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * (q - v[k]))
        while s <= z[k]:  # terminates at k = 0, where z[0] = -inf
            k -= 1
            s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * (q - v[k]))
        k += 1
        v[k] = q
        z[k] = s
        z[k + 1] = np.inf
    k = 0
    for q in range(n):
        while z[k + 1] < q:
            k += 1
        d = q - v[k]
        out[q] = d * d + f[v[k]]


@njit(cache=True)
def squared_distance_transform(obstacle):
    """Exact squared Euclidean distance, in cells^2, from each cell centre to the nearest obstacle cell.

    obstacle: (h, w) bool. Cells with no obstacle anywhere get at least NO_OBSTACLE_SQ. Two passes
    (Felzenszwalb-Huttenlocher): distances along each row by two sweeps, then the lower envelope of
    parabolas along each column, on a transposed copy so that both passes read memory in order.
    """
    height, width = obstacle.shape
    across = np.empty((width, height), np.float64)  # across[i, j]: squared distance along row j
    for j in range(height):
        last = -1
        for i in range(width):
            if obstacle[j, i]:
                last = i
            across[i, j] = NO_OBSTACLE_SQ if last < 0 else float((i - last) * (i - last))
        last = -1
        for i in range(width - 1, -1, -1):
            if obstacle[j, i]:
                last = i
            if last >= 0:
                d = float((last - i) * (last - i))
                if d < across[i, j]:
                    across[i, j] = d
    result = np.empty((height, width), np.float64)
    line = np.empty(height, np.float64)
    v = np.empty(height, np.int64)
    z = np.empty(height + 1, np.float64)
    for i in range(width):
        _distance_transform_1d(across[i], height, line, v, z)
        for j in range(height):
            result[j, i] = line[j]
    return result


@njit(cache=True)
def lookup_by_squared_distance(squared_cells, table, out):
    """out[j, i] = table[min(round(squared_cells[j, i]), len(table) - 1)]: a function of integer distance^2."""
    height, width = squared_cells.shape
    last = table.shape[0] - 1
    for j in range(height):
        for i in range(width):
            d = squared_cells[j, i]
            out[j, i] = table[last] if d >= last else table[int(d + 0.5)]


@njit(cache=True)
def normalize_log_weights(log_weights, out):
    """out = exp(log_weights - logsumexp(log_weights)): sums to 1, never NaN, never all zero.

    NaN entries count as impossible (-inf); if every entry is impossible the weights are uniform; entries
    at +inf share the whole weight.
    """
    n = log_weights.shape[0]
    top = -np.inf
    for k in range(n):
        value = log_weights[k]
        if value == value and value > top:
            top = value
    if top == -np.inf or n == 0:
        for k in range(n):
            out[k] = 1.0 / n
        return
    total = 0.0
    for k in range(n):
        value = log_weights[k]
        if value != value:
            e = 0.0
        elif top == np.inf:
            e = 1.0 if value == np.inf else 0.0
        else:
            e = math.exp(value - top)
        out[k] = e
        total += e
    for k in range(n):
        out[k] /= total


@njit(cache=True)
def low_variance_resample(weights, u0, out_indices):
    """Low-variance (systematic) resampling: out_indices[m] = the particle holding cumulative weight (u0 + m)/n.

    weights sum to 1; u0 in [0, 1). The index never leaves 0..n-1, even when rounding leaves the cumulative
    sum a hair below 1.
    """
    n = weights.shape[0]
    cumulative = weights[0]
    i = 0
    for m in range(n):
        u = (u0 + m) / n
        while u > cumulative and i < n - 1:
            i += 1
            cumulative += weights[i]
        out_indices[m] = i


@njit(cache=True)
def sample_rotation_translation_rotation(poses, rot1, trans, rot2, sigma_rot1, sigma_trans, sigma_rot2, noise):
    """Move each particle (in place) by a noisy rot1-trans-rot2 motion (seed eqs 19-24).

    poses: (n, 3); noise: (n, 3) standard normal draws for rot1, trans and rot2.
    """
    for k in range(poses.shape[0]):
        r1 = rot1 + sigma_rot1 * noise[k, 0]
        d = trans + sigma_trans * noise[k, 1]
        r2 = rot2 + sigma_rot2 * noise[k, 2]
        heading = poses[k, 2] + r1
        poses[k, 0] += d * math.cos(heading)
        poses[k, 1] += d * math.sin(heading)
        poses[k, 2] = _wrap(heading + r2)


@njit(cache=True)
def weighted_mean_pose(poses, weights):
    """(x, y, theta): weighted mean position and circular mean heading of the particles."""
    sx = 0.0
    sy = 0.0
    sc = 0.0
    ss = 0.0
    total = 0.0
    for k in range(poses.shape[0]):
        w = weights[k]
        sx += w * poses[k, 0]
        sy += w * poses[k, 1]
        sc += w * math.cos(poses[k, 2])
        ss += w * math.sin(poses[k, 2])
        total += w
    if total <= 0.0:
        return np.nan, np.nan, np.nan
    return sx / total, sy / total, math.atan2(ss, sc)
