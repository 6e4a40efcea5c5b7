"""Numba kernels of the SLAM hot loops, on plain arrays; the public modules check shapes and dtypes."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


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


@njit(cache=True, inline="always")
def _grid_frame(x_m, y_m, theta, origin_x_m, origin_y_m, inv_cell_m):
    """A pose on a grid: its position in cells from the grid's origin, and the cosine and sine of its heading."""
    return (x_m - origin_x_m) * inv_cell_m, (y_m - origin_y_m) * inv_cell_m, math.cos(theta), math.sin(theta)


@njit(cache=True, inline="always")
def _beam_end(px, py, c, s, bx, by):
    """The grid point (cells) of a beam end (bx, by) given in the robot frame (cells), for a robot whose grid
    frame is (px, py, c, s) (`_grid_frame`). Every scoring kernel places its beams with this."""
    return px + c * bx - s * by, py + s * bx + c * by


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
        px, py, c, s = _grid_frame(poses[p, 0], poses[p, 1], poses[p, 2], origin_x_m, origin_y_m, inv)
        total = 0.0
        for k in range(ends_cells.shape[0]):
            ex, ey = _beam_end(px, py, c, s, ends_cells[k, 0], ends_cells[k, 1])
            i = _floor_cell(ex)
            j = _floor_cell(ey)
            odds = 0
            if 0 <= i < width and 0 <= j < height:
                odds = cells[j, i]
            if odds > 0:
                total += odds
                continue
            sx, sy = _beam_end(0.0, 0.0, c, s, steps_cells[k, 0], steps_cells[k, 1])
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
                         outside_value, negligible, out):
    """Sum over beams of table[distance^2 from the beam's end to the nearest obstacle point] for each particle.

    poses: (n, 3); ends_cells: (m, 2) end points in the robot frame, in cell units; points: (h, w, 2) float32,
    C-contiguous, for each cell the nearest obstacle point in grid cell units, NaN where none is near; table:
    the score of a squared distance d2 (cells^2) at index int(d2 * table_per_cell_sq), its last entry for
    anything beyond. An end off the grid or far from every obstacle scores `outside_value`.

    A particle whose score can no longer come within `negligible` of the best score so far stops there and
    gets the most it could still have scored (every remaining beam at the best value the table and
    `outside_value` hold): above its true score and still more than `negligible` below the best, so that
    only particles of negligible weight are cut short (`inf`: every particle scored in full).

    The beams go in blocks: a first pass places a block's ends and finds their cells (branch-free, so it runs
    in SIMD lanes), a second reads the cells' points and the table (the loads, which SIMD does not help).
    """
    height = points.shape[0]
    width = points.shape[1]
    flat = points.reshape(height * width, 2)
    fw = float(width)
    fh = float(height)
    inv = 1.0 / meters_per_cell
    last = float(table.shape[0] - 1)
    top = outside_value
    for value in table:
        top = max(top, value)
    m = ends_cells.shape[0]
    block = 16
    bx = ends_cells[:, 0].copy()
    by = ends_cells[:, 1].copy()
    xs = np.empty(block)
    ys = np.empty(block)
    cell = np.empty(block, np.int64)
    best = -np.inf
    for p in range(poses.shape[0]):
        px, py, c, s = _grid_frame(poses[p, 0], poses[p, 1], poses[p, 2], origin_x_m, origin_y_m, inv)
        total = 0.0
        for k0 in range(0, m, block):
            size = min(block, m - k0)
            for k in range(size):
                ex, ey = _beam_end(px, py, c, s, bx[k0 + k], by[k0 + k])
                xs[k] = ex
                ys[k] = ey
                inside = (ex >= 0.0) & (ex < fw) & (ey >= 0.0) & (ey < fh)
                cell[k] = np.int64(ey) * width + np.int64(ex) if inside else -1
            for k in range(size):
                value = outside_value
                if cell[k] >= 0:
                    q = np.uint64(cell[k])  # unsigned: no negative-index wrap-around in the loads
                    qx = flat[q, 0]
                    if qx == qx:
                        dx = xs[k] - qx
                        dy = ys[k] - flat[q, 1]
                        value = table[np.uint64(np.int64(min((dx * dx + dy * dy) * table_per_cell_sq, last)))]
                total += value
            bound = total + (m - k0 - size) * top
            if bound < best - negligible:
                total = bound
                break
        out[p] = total
        best = max(best, total)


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
    """Low-variance (systematic) resampling of len(out_indices) particles (any count, more or fewer than the
    weights'): out_indices[m] = the particle holding cumulative weight (u0 + m) / len(out_indices).

    weights sum to 1; u0 in [0, 1). The index never leaves 0..n-1, even when rounding leaves the cumulative
    sum a hair below 1.
    """
    n = weights.shape[0]
    count = out_indices.shape[0]
    cumulative = weights[0]
    i = 0
    for m in range(count):
        u = (u0 + m) / count
        while u > cumulative and i < n - 1:
            i += 1
            cumulative += weights[i]
        out_indices[m] = i


@njit(cache=True, inline="always")
def _pose_bin(x, y, theta, bin_xy, bin_theta):
    """One integer naming the histogram bin of a pose (x, y in bins of bin_xy, theta in bins of bin_theta;
    positions beyond 2^20 bins, 500 km at 0.5 m, share the outermost bins)."""
    span = 1 << 20
    i = min(max(_floor_cell(x / bin_xy), -span), span - 1) + span
    j = min(max(_floor_cell(y / bin_xy), -span), span - 1) + span
    k = min(max(_floor_cell(_wrap(theta) / bin_theta), -64), 63) + 64
    return (i << 28) | (j << 7) | k


@njit(cache=True)
def kld_sample_count(poses, weights, bin_xy, bin_theta, limits, rng):
    """KLD sampling's particle count (Fox 2003): draw particles by weight (with replacement, uniforms from
    `rng`), one at a time, until their count reaches limits[k] for the k distinct pose bins drawn so far, or
    len(limits) - 1. limits[k] is the count needed for k bins (non-decreasing, at least 1)."""
    n = weights.shape[0]
    largest = limits.shape[0] - 1
    cumulative = np.cumsum(weights)
    total = cumulative[n - 1]
    seen = {_pose_bin(poses[0, 0], poses[0, 1], poses[0, 2], bin_xy, bin_theta)}
    seen.clear()
    drawn = 0
    while drawn < largest:
        i = min(np.searchsorted(cumulative, rng.random() * total, side="right"), n - 1)
        seen.add(_pose_bin(poses[i, 0], poses[i, 1], poses[i, 2], bin_xy, bin_theta))
        drawn += 1
        if drawn >= limits[len(seen)]:
            break
    return drawn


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
