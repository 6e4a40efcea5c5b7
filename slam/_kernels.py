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
               hit_odds, miss_odds, max_hit_count, guard_cells, lowest, highest, row0=0, col0=0):
    """Log-odds update of `cells` (int8, [row, col]) for each beam from starts_xy[k] to ends_xy[k] (metres).

    Every cell a Bresenham line passes loses `miss_odds`, except, on a beam with a return (hits[k]), an
    occupied cell (> 0) whose centre lies within `guard_cells` of the end cell's (the face it hit, beside it
    along a grazing beam; free and unknown cells there are cleared as anywhere). The end cell gains `hit_odds` when hits[k], else it loses `miss_odds` too (free up
    to there, no obstacle seen). Values stay within [lowest, highest] (and the int8 bounds); cells outside the
    grid are skipped. A hit also moves the end cell's mean return position (hit_offsets[row, col] = x, y
    within the cell, 0..1) towards this return: a running mean over the last `max_hit_count` or so
    (hit_counts counts up to it). Returns the number of beams ending outside the grid. The arrays may hold a
    window of the grid: its cell [0, 0] is the grid's cell [row0, col0] (the origin stays the grid's, so that
    every ray passes the same cells as on the whole grid, to the last bit).
    """
    height, width = cells.shape
    inv = 1.0 / meters_per_cell
    guard_sq = guard_cells * guard_cells
    outside = 0
    for k in range(starts_xy.shape[0]):
        x = _floor_cell((starts_xy[k, 0] - origin_x_m) * inv) - col0
        y = _floor_cell((starts_xy[k, 1] - origin_y_m) * inv) - row0
        fx = (ends_xy[k, 0] - origin_x_m) * inv
        fy = (ends_xy[k, 1] - origin_y_m) * inv
        x1 = _floor_cell(fx) - col0
        y1 = _floor_cell(fy) - row0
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
            hit_offsets[y1, x1, 0] += (fx - (x1 + col0) - hit_offsets[y1, x1, 0]) / n
            hit_offsets[y1, x1, 1] += (fy - (y1 + row0) - hit_offsets[y1, x1, 1]) / n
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
def spread_picks(hits, max_picks, out):
    """Of the n indices k with hits[k], at most `max_picks` spread evenly into `out` (room for max_picks);
    returns how many: all n when n <= max_picks, else the ones at positions rint(q (n - 1) / (max_picks - 1))
    for q = 0 .. max_picks - 1 (the first and the last among them), distinct and increasing."""
    n = 0
    for k in range(hits.shape[0]):
        if hits[k]:
            n += 1
    chosen = np.empty(n, np.int64)
    n = 0
    for k in range(hits.shape[0]):
        if hits[k]:
            chosen[n] = k
            n += 1
    if n <= max_picks:
        out[:n] = chosen
        return n
    step = (n - 1) / (max_picks - 1) if max_picks > 1 else 0.0
    count = 0
    for q in range(max_picks):
        position = n - 1 if q == max_picks - 1 and max_picks > 1 else int(np.rint(q * step))
        if count == 0 or chosen[position] != out[count - 1]:
            out[count] = chosen[position]
            count += 1
    return count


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
def _add_beam_scores(px, py, cs, sn, count, ends_cells, k0, k1, points_flat, width, height, table,
                     table_per_cell_sq, outside_value, xs, ys, cell, total):
    """total[j] += the scores of beams k0..k1-1 (`score_nearest_points`) for the particles j < count, whose grid
    frames (`_grid_frame`) are px, py, cs, sn; xs, ys, cell: room for `count` (scratch).

    Beam by beam over the particles: the ends of one beam from a converged cloud fall in the same few cells
    (the loads hit the cache). A first pass places the ends and finds their cells branch-free, converting
    to int32 (AVX2 converts packed doubles to int32, not to int64), so that it runs in SIMD lanes; a second
    reads the cells' points and the table (loads, which SIMD does not help)."""
    fw = float(width)
    fh = float(height)
    last = float(table.shape[0] - 1)
    for k in range(k0, k1):
        bx = ends_cells[k, 0]
        by = ends_cells[k, 1]
        for j in range(count):
            ex, ey = _beam_end(px[j], py[j], cs[j], sn[j], bx, by)
            xs[j] = ex
            ys[j] = ey
            inside = (ex >= 0.0) & (ex < fw) & (ey >= 0.0) & (ey < fh)
            cell[j] = np.int64(np.int32(ey)) * width + np.int64(np.int32(ex)) if inside else np.int64(-1)
        for j in range(count):
            value = outside_value
            if cell[j] >= 0:
                q = np.uint64(cell[j])  # unsigned: no negative-index wrap-around in the loads
                qx = points_flat[q, 0]
                if qx == qx:
                    dx = xs[j] - qx
                    dy = ys[j] - points_flat[q, 1]
                    value = table[np.uint64(np.int64(min((dx * dx + dy * dy) * table_per_cell_sq, last)))]
            total[j] += value


@njit(cache=True)
def score_nearest_points(poses, ends_cells, points, origin_x_m, origin_y_m, meters_per_cell, table, table_per_cell_sq,
                         outside_value, negligible, out):
    """Sum over beams of table[distance^2 from the beam's end to the nearest obstacle point] for each particle.

    poses: (n, 3); ends_cells: (m, 2) end points in the robot frame, in cell units; points: (h, w, 2) float32,
    C-contiguous, for each cell the nearest obstacle point in grid cell units, NaN where none is near; table:
    the score of a squared distance d2 (cells^2) at index int(d2 * table_per_cell_sq), its last entry for
    anything beyond. An end off the grid or far from every obstacle scores `outside_value`.

    A particle whose score can no longer come within `negligible` of the best particle's stops there and
    gets the most it could still have scored (every remaining beam at the best value the table and
    `outside_value` hold): above its true score and still more than `negligible` below the best, so that
    only particles of negligible weight are cut short (`inf`: every particle scored in full).

    The beams go in blocks over all particles still scored (`_add_beam_scores`). After each block the
    particle leading so far is scored in full, once: the best score is at least its score, and at least
    the leader's so far plus the worst the remaining beams can add; the particles whose bound falls more
    than `negligible` below that are dropped.
    """
    n = poses.shape[0]
    m = ends_cells.shape[0]
    height = points.shape[0]
    width = points.shape[1]
    flat = points.reshape(height * width, 2)
    inv = 1.0 / meters_per_cell
    top = outside_value
    bottom = outside_value
    for value in table:
        top = max(top, value)
        bottom = min(bottom, value)
    px = np.empty(n)
    py = np.empty(n)
    cs = np.empty(n)
    sn = np.empty(n)
    for p in range(n):
        px[p], py[p], cs[p], sn[p] = _grid_frame(poses[p, 0], poses[p, 1], poses[p, 2], origin_x_m, origin_y_m, inv)
    ids = np.arange(n)
    total = np.zeros(n)
    xs = np.empty(n)
    ys = np.empty(n)
    cell = np.empty(n, np.int64)
    probed = np.zeros(n, np.bool_)
    full = np.zeros(1)
    best = -np.inf        # the full score of a particle: the best one's is at least this
    alive = n
    block = 8 if negligible < np.inf else max(m, 1)
    for k0 in range(0, m, block):
        k1 = min(m, k0 + block)
        _add_beam_scores(px, py, cs, sn, alive, ends_cells, k0, k1, flat, width, height, table, table_per_cell_sq,
                         outside_value, xs, ys, cell, total)
        remaining = m - k1
        if remaining == 0 or alive == 0:
            continue
        leader = 0
        worst = 0
        for j in range(alive):
            if total[j] > total[leader]:
                leader = j
            if total[j] < total[worst]:
                worst = j
        if not probed[ids[leader]]:
            probed[ids[leader]] = True
            full[0] = 0.0
            e = leader + 1
            _add_beam_scores(px[leader:e], py[leader:e], cs[leader:e], sn[leader:e], 1, ends_cells, 0, m, flat,
                             width, height, table, table_per_cell_sq, outside_value, xs, ys, cell, full)
            best = max(best, full[0])
        floor = max(best, total[leader] + remaining * bottom)  # the best final score is at least this
        if total[worst] + remaining * top >= floor - negligible:
            continue  # none to drop
        kept = 0
        for j in range(alive):
            bound = total[j] + remaining * top
            if bound < floor - negligible:
                out[ids[j]] = bound
                continue
            ids[kept], px[kept], py[kept], cs[kept], sn[kept] = ids[j], px[j], py[j], cs[j], sn[j]
            total[kept] = total[j]
            kept += 1
        alive = kept
    for j in range(alive):
        out[ids[j]] = total[j]


@njit(cache=True)
def flip_obstacles(cells, occupied_above, obstacle, row0, row1, col0, col1, rows_out, cols_out):
    """obstacle[j, i] = cells[j, i] > occupied_above over rows row0..row1-1 and columns col0..col1-1 (in
    place); the cells that flipped go to rows_out and cols_out (room for the window's cells), and their
    number is returned."""
    count = 0
    for j in range(row0, row1):
        for i in range(col0, col1):
            now = cells[j, i] > occupied_above
            if now != obstacle[j, i]:
                obstacle[j, i] = now
                rows_out[count] = j
                cols_out[count] = i
                count += 1
    return count


@njit(cache=True)
def surface_points(obstacle, hit_offsets, hit_counts, merge_radius_cells, row0, row1, col0, col1, out):
    """out[j, i] = the obstacle point of occupied cell (i, j), in grid cell units, for the cells of rows
    row0..row1-1 and columns col0..col1-1 (0, h, 0, w: the whole grid): the count-weighted mean return
    position over the occupied cells of its 3 x 3 block whose own mean lies within `merge_radius_cells` of
    this cell's (a face on a cell boundary splits its returns between two cells; the two faces of a thin
    wall lie farther apart and stay apart). Free cells are left untouched.
    """
    height, width = obstacle.shape
    r_sq = merge_radius_cells * merge_radius_cells
    for j in range(max(0, row0), min(height, row1)):
        for i in range(max(0, col0), min(width, col1)):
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
def nearest_point_table(squared, near_col, near_row, obstacle_points, max_squared, row0, row1, col0, col1, out):
    """out[j, i] = obstacle_points[the nearest obstacle cell of (i, j)] for the cells of rows row0..row1-1 and
    columns col0..col1-1 (0, h, 0, w: the whole grid); NaN where that cell is more than sqrt(max_squared)
    cells away."""
    height, width = squared.shape
    for j in range(max(0, row0), min(height, row1)):
        for i in range(max(0, col0), min(width, col1)):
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
