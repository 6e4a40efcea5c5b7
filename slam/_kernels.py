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
def _add_clamped(cells, i, j, delta, lowest, highest):
    """cells[j, i] += delta, kept within [lowest, highest] (and int8); a value already beyond the bound on the
    side it moves to (read from a file, or the bounds changed) stays where it is."""
    old = np.int32(cells[j, i])
    value = old + delta
    if delta > 0 and value > highest:
        value = max(old, highest)
    elif delta < 0 and value < lowest:
        value = min(old, lowest)
    cells[j, i] = min(127, max(-128, value))


@njit(cache=True)
def _floor_cell(coord_cells):
    """Floor of a coordinate in cell units, as an integer; far-away values are clamped (never overflow)."""
    if coord_cells < -1e9:
        return -1_000_000_000
    if coord_cells > 1e9:
        return 1_000_000_000
    return int(math.floor(coord_cells))


@njit(cache=True)
def trace_rays(cells, hit_offsets, hit_counts, origin_x_m, origin_y_m, meters_per_cell, starts_xy, ends_xy, hits,
               hit_odds, miss_odds, max_hit_count, guard_cells, lowest, highest):
    """Log-odds update of `cells` (int8, [row, col]) for each beam from starts_xy[k] to ends_xy[k] (metres).

    Every cell a Bresenham line passes loses `miss_odds`, except, on a beam with a return (hits[k]), an
    occupied cell (> 0) whose centre lies within `guard_cells` of the end cell's (the face it hit, beside it
    along a grazing beam; free and unknown cells there are cleared as anywhere). The end cell gains `hit_odds` when hits[k], else it loses `miss_odds` too (free up
    to there, no obstacle seen). Values stay within [lowest, highest] (and the int8 bounds); cells outside the
    grid are skipped. A hit also moves the end cell's mean return position (hit_offsets[row, col] = x, y
    within the cell, 0..1) towards this return: a running mean over the last `max_hit_count` or so
    (hit_counts counts up to it). Returns the number of beams ending outside the grid.
    """
    height, width = cells.shape
    inv = 1.0 / meters_per_cell
    guard_sq = guard_cells * guard_cells
    outside = 0
    for k in range(starts_xy.shape[0]):
        x = _floor_cell((starts_xy[k, 0] - origin_x_m) * inv)
        y = _floor_cell((starts_xy[k, 1] - origin_y_m) * inv)
        fx = (ends_xy[k, 0] - origin_x_m) * inv
        fy = (ends_xy[k, 1] - origin_y_m) * inv
        x1 = _floor_cell(fx)
        y1 = _floor_cell(fy)
        dx = abs(x1 - x)
        dy = -abs(y1 - y)
        sx = 1 if x < x1 else -1
        sy = 1 if y < y1 else -1
        err = dx + dy
        guarded = hits[k] and guard_sq > 0.0
        while x != x1 or y != y1:
            if 0 <= x < width and 0 <= y < height:
                if not (guarded and cells[y, x] > 0 and float(x - x1) ** 2 + float(y - y1) ** 2 <= guard_sq):
                    _add_clamped(cells, x, y, -miss_odds, lowest, highest)
            e2 = 2 * err
            if e2 >= dy:
                err += dy
                x += sx
            if e2 <= dx:
                err += dx
                y += sy
        if not (0 <= x1 < width and 0 <= y1 < height):
            outside += 1
        elif hits[k]:
            _add_clamped(cells, x1, y1, hit_odds, lowest, highest)
            n = min(np.int32(hit_counts[y1, x1]) + 1, max_hit_count)
            hit_counts[y1, x1] = n
            hit_offsets[y1, x1, 0] += (fx - x1 - hit_offsets[y1, x1, 0]) / n
            hit_offsets[y1, x1, 1] += (fy - y1 - hit_offsets[y1, x1, 1]) / n
        else:
            _add_clamped(cells, x1, y1, -miss_odds, lowest, highest)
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


@njit(cache=True)
def score_nearest_points(poses, ends_cells, points, origin_x_m, origin_y_m, meters_per_cell, table, table_per_cell_sq,
                         outside_value, out):
    """Sum over beams of table[distance^2 from the beam's end to the nearest obstacle point] for each particle.

    poses: (n, 3); ends_cells: (m, 2) end points in the robot frame, in cell units; points: (h, w, 2) float32,
    for each cell the nearest obstacle point in grid cell units, NaN where none is near; table: the score of
    a squared distance d2 (cells^2) at index int(d2 * table_per_cell_sq), its last entry for anything beyond.
    An end off the grid or far from every obstacle scores `outside_value`.
    """
    height = points.shape[0]
    width = points.shape[1]
    inv = 1.0 / meters_per_cell
    last = table.shape[0] - 1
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
                i = int(ex)
                j = int(ey)
                qx = points[j, i, 0]
                if qx == qx:
                    dx = ex - qx
                    dy = ey - points[j, i, 1]
                    index = (dx * dx + dy * dy) * table_per_cell_sq
                    total += table[last] if index >= last else table[int(index)]
                    continue
            total += outside_value
        out[p] = total


@njit(cache=True)
def _distance_transform_1d(f, n, out, nearest, v, z):
    """Felzenszwalb-Huttenlocher lower envelope of parabolas: out[q] = min_p (q - p)^2 + f[p], nearest[q] = p."""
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
        nearest[q] = v[k]


@njit(cache=True)
def nearest_obstacle_transform(obstacle):
    """Exact Euclidean feature transform of a (h, w) bool grid: for each cell, the nearest obstacle cell.

    Returns (squared distance in cells^2, column, row of that obstacle); where there is no obstacle at all
    the squared distance is at least NO_OBSTACLE_SQ and the indices are meaningless. Two passes
    (Felzenszwalb-Huttenlocher): along each row by two sweeps, then the lower envelope of parabolas along
    each column, on transposed copies so that both passes read memory in order.
    """
    height, width = obstacle.shape
    across = np.empty((width, height), np.float64)     # across[i, j]: squared distance along row j
    across_col = np.empty((width, height), np.int32)   # the obstacle column it is measured to
    for j in range(height):
        last = -1
        for i in range(width):
            if obstacle[j, i]:
                last = i
            across[i, j] = NO_OBSTACLE_SQ if last < 0 else float((i - last) * (i - last))
            across_col[i, j] = last
        last = -1
        for i in range(width - 1, -1, -1):
            if obstacle[j, i]:
                last = i
            if last >= 0:
                d = float((last - i) * (last - i))
                if d < across[i, j]:
                    across[i, j] = d
                    across_col[i, j] = last
    squared = np.empty((height, width), np.float64)
    near_col = np.empty((height, width), np.int32)
    near_row = np.empty((height, width), np.int32)
    line = np.empty(height, np.float64)
    rows = np.empty(height, np.int64)
    v = np.empty(height, np.int64)
    z = np.empty(height + 1, np.float64)
    for i in range(width):
        _distance_transform_1d(across[i], height, line, rows, v, z)
        for j in range(height):
            squared[j, i] = line[j]
            near_row[j, i] = rows[j]
            near_col[j, i] = across_col[i, rows[j]]
    return squared, near_col, near_row


@njit(cache=True)
def update_nearest_obstacles(new, changed_rows, changed_cols, squared, near_col, near_row, radius_cells):
    """Bring a feature transform (squared, near_col, near_row of `nearest_obstacle_transform`, updated in
    place) up to date for the grid `new`, whose cells (changed_rows[k], changed_cols[k]) flipped since:
    exact for every cell whose nearest obstacle lies within `radius_cells`.

    Work is done only in windows around the changed cells: cells whose nearest obstacle disappeared search
    their window again, cells near a new obstacle compare with it. Farther cells keep a value above
    radius_cells^2 (or NO_OBSTACLE_SQ), which callers treat as "far".
    """
    height, width = new.shape
    r = int(math.ceil(radius_cells))
    r_sq = radius_cells * radius_cells
    dirty_j = []
    dirty_i = []
    for k in range(changed_rows.shape[0]):
        j = changed_rows[k]
        i = changed_cols[k]
        if new[j, i]:
            continue
        for jj in range(max(0, j - r), min(height, j + r + 1)):
            for ii in range(max(0, i - r), min(width, i + r + 1)):
                if near_col[jj, ii] == i and near_row[jj, ii] == j and squared[jj, ii] < NO_OBSTACLE_SQ:
                    squared[jj, ii] = NO_OBSTACLE_SQ
                    dirty_j.append(jj)
                    dirty_i.append(ii)
    for k in range(len(dirty_j)):
        j = dirty_j[k]
        i = dirty_i[k]
        best = NO_OBSTACLE_SQ
        for jj in range(max(0, j - r), min(height, j + r + 1)):
            for ii in range(max(0, i - r), min(width, i + r + 1)):
                if new[jj, ii]:
                    d = float((jj - j) * (jj - j) + (ii - i) * (ii - i))
                    if d < best and d <= r_sq:
                        best = d
                        near_col[j, i] = ii
                        near_row[j, i] = jj
        squared[j, i] = best
    for k in range(changed_rows.shape[0]):
        j = changed_rows[k]
        i = changed_cols[k]
        if not new[j, i]:
            continue
        for jj in range(max(0, j - r), min(height, j + r + 1)):
            for ii in range(max(0, i - r), min(width, i + r + 1)):
                d = float((jj - j) * (jj - j) + (ii - i) * (ii - i))
                if d < squared[jj, ii]:
                    squared[jj, ii] = d
                    near_col[jj, ii] = i
                    near_row[jj, ii] = j


@njit(cache=True)
def surface_points(obstacle, hit_offsets, hit_counts, merge_radius_cells, out):
    """out[j, i] = the obstacle point of occupied cell (i, j), in grid cell units: the count-weighted mean
    return position over the occupied cells of its 3 x 3 block whose own mean lies within
    `merge_radius_cells` of this cell's (a face on a cell boundary splits its returns between two cells;
    the two faces of a thin wall lie farther apart and stay apart). Free cells are left untouched.
    """
    height, width = obstacle.shape
    r_sq = merge_radius_cells * merge_radius_cells
    for j in range(height):
        for i in range(width):
            if not obstacle[j, i]:
                continue
            cx = i + hit_offsets[j, i, 0]
            cy = j + hit_offsets[j, i, 1]
            sx = 0.0
            sy = 0.0
            sw = 0.0
            for jj in range(max(0, j - 1), min(height, j + 2)):
                for ii in range(max(0, i - 1), min(width, i + 2)):
                    if not obstacle[jj, ii]:
                        continue
                    px = ii + hit_offsets[jj, ii, 0]
                    py = jj + hit_offsets[jj, ii, 1]
                    if (px - cx) * (px - cx) + (py - cy) * (py - cy) > r_sq:
                        continue
                    w = max(1.0, float(hit_counts[jj, ii]))
                    sx += w * px
                    sy += w * py
                    sw += w
            out[j, i, 0] = sx / sw
            out[j, i, 1] = sy / sw


@njit(cache=True)
def nearest_point_table(squared, near_col, near_row, obstacle_points, max_squared, out):
    """out[j, i] = obstacle_points[the nearest obstacle cell of (i, j)]; NaN where that cell is more than
    sqrt(max_squared) cells away."""
    height, width = squared.shape
    for j in range(height):
        for i in range(width):
            if squared[j, i] > max_squared:
                out[j, i, 0] = np.nan
                out[j, i, 1] = np.nan
            else:
                c = near_col[j, i]
                r = near_row[j, i]
                out[j, i, 0] = obstacle_points[r, c, 0]
                out[j, i, 1] = obstacle_points[r, c, 1]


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
