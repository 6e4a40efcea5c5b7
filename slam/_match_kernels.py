"""Numba kernels of the scan matcher: max-pooled lookup grids, branch-and-bound search, Gauss-Newton refinement."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def pool_level(previous, step, out):
    """out[j, i] = max of `previous` over rows j, j + step and columns i, i + step (0 beyond the grid): with
    `previous` the max over a (step x step) window starting at each cell, `out` is that over a 2*step window."""
    height, width = previous.shape
    for j in range(height):
        for i in range(width):
            best = previous[j, i]
            if i + step < width and previous[j, i + step] > best:
                best = previous[j, i + step]
            if j + step < height:
                if previous[j + step, i] > best:
                    best = previous[j + step, i]
                if i + step < width and previous[j + step, i + step] > best:
                    best = previous[j + step, i + step]
            out[j, i] = best


@njit(cache=True)
def score_grids(nearest, meters_per_cell, sigma_m, score, distance_sq):
    """From `nearest` ((h, w, 2) the nearest obstacle point of each cell, cell units, NaN when none within
    reach): score[j, i] = exp(-d^2 / 2 sigma^2) of the squared distance d^2 (m^2) from the cell's centre to
    it (0 with none) and distance_sq[j, i] = d^2 (the largest d^2 found, or 1, with none)."""
    height, width = score.shape
    inv = 1.0 / (2.0 * sigma_m * sigma_m)
    largest = -1.0
    for j in range(height):
        for i in range(width):
            nx = nearest[j, i, 0]
            if np.isnan(nx):
                score[j, i] = 0.0
                distance_sq[j, i] = np.nan
                continue
            dx = nx - (i + 0.5)
            dy = nearest[j, i, 1] - (j + 0.5)
            d_sq = (dx * dx + dy * dy) * meters_per_cell * meters_per_cell
            score[j, i] = np.exp(-d_sq * inv)
            distance_sq[j, i] = d_sq
            if d_sq > largest:
                largest = d_sq
    if largest < 0.0:
        largest = 1.0
    for j in range(height):
        for i in range(width):
            if np.isnan(distance_sq[j, i]):
                distance_sq[j, i] = largest


@njit(cache=True)
def mean_score(grid, cells, angle, dx, dy):
    """Mean of `grid` at the cells `cells[angle]` ((n, 2) column, row) shifted by (dx, dy); 0 off the grid."""
    height, width = grid.shape
    n = cells.shape[1]
    total = 0.0
    for k in range(n):
        i = cells[angle, k, 0] + dx
        j = cells[angle, k, 1] + dy
        if 0 <= i < width and 0 <= j < height:
            total += grid[j, i]
    return total / n if n > 0 else 0.0


@njit(cache=True)
def _box_penalty(x, y, side, angle_penalty, shift_penalty):
    """The least penalty of the shifts in the side x side box starting at (x, y): the squared distance (cells^2)
    of its nearest shift to (0, 0) times `shift_penalty`, plus the angle's own penalty."""
    nx = 0 if x <= 0 <= x + side - 1 else min(abs(x), abs(x + side - 1))
    ny = 0 if y <= 0 <= y + side - 1 else min(abs(y), abs(y + side - 1))
    return angle_penalty + shift_penalty * (nx * nx + ny * ny)


@njit(cache=True)
def branch_and_bound(levels, cells, window_x, window_y, min_score, angle_penalties, shift_penalty):
    """The best (score, angle index, dx, dy) over angles `cells.shape[0]` and shifts |dx| <= window_x,
    |dy| <= window_y cells; (-1, -1, 0, 0) when no shift scores above `min_score`.

    score = mean of levels[0] at the shifted cells, less angle_penalties[angle] + shift_penalty * (dx^2 + dy^2)
    (a pull toward the guess, which the odometry gives). levels[h][j, i] is the max of levels[0] over the
    2^h x 2^h window starting at (i, j), so the score of a shift on level h, less the least penalty of its box,
    bounds every shift of the 2^h box it starts (Cartographer's fast correlative matcher). Depth first, best
    child first, boxes whose bound is not above the best so far are pruned.
    """
    depth = levels.shape[0]
    top = depth - 1
    side = 1 << top
    n_angles = cells.shape[0]
    nx = (2 * window_x) // side + 1
    ny = (2 * window_y) // side + 1
    n_top = n_angles * nx * ny
    capacity = n_top + 4 * depth + 4
    s_score = np.empty(capacity)
    s_angle = np.empty(capacity, np.int64)
    s_x = np.empty(capacity, np.int64)
    s_y = np.empty(capacity, np.int64)
    s_level = np.empty(capacity, np.int64)
    top_scores = np.empty(n_top)
    k = 0
    for a in range(n_angles):
        for ix in range(nx):
            for iy in range(ny):
                x, y = -window_x + ix * side, -window_y + iy * side
                top_scores[k] = (mean_score(levels[top], cells, a, x, y)
                                 - _box_penalty(x, y, side, angle_penalties[a], shift_penalty))
                k += 1
    order = np.argsort(top_scores)  # ascending: the best is pushed last and popped first
    size = 0
    for r in range(n_top):
        k = order[r]
        a = k // (nx * ny)
        rest = k % (nx * ny)
        s_score[size] = top_scores[k]
        s_angle[size] = a
        s_x[size] = -window_x + (rest // ny) * side
        s_y[size] = -window_y + (rest % ny) * side
        s_level[size] = top
        size += 1
    best_score, best_a, best_x, best_y = min_score, -1, 0, 0
    child_scores = np.empty(4)
    child_x = np.empty(4, np.int64)
    child_y = np.empty(4, np.int64)
    while size > 0:
        size -= 1
        score, a, x, y, h = s_score[size], s_angle[size], s_x[size], s_y[size], s_level[size]
        if score <= best_score:
            continue
        if h == 0:
            best_score, best_a, best_x, best_y = score, a, x, y
            continue
        half = 1 << (h - 1)
        m = 0
        for cx in (x, x + half):
            if cx > window_x:
                continue
            for cy in (y, y + half):
                if cy > window_y:
                    continue
                child_scores[m] = (mean_score(levels[h - 1], cells, a, cx, cy)
                                   - _box_penalty(cx, cy, half, angle_penalties[a], shift_penalty))
                child_x[m], child_y[m] = cx, cy
                m += 1
        child_order = np.argsort(child_scores[:m])
        for r in range(m):
            c = child_order[r]
            if child_scores[c] > best_score:
                s_score[size] = child_scores[c]
                s_angle[size], s_x[size], s_y[size], s_level[size] = a, child_x[c], child_y[c], h - 1
                size += 1
    if best_a < 0:
        return -1.0, -1, 0, 0
    return best_score, best_a, best_x, best_y


@njit(cache=True)
def _solve3(a, b):
    """x with a x = b for a symmetric positive definite 3 x 3 `a` (Cholesky; numba's solve needs SciPy)."""
    l00 = np.sqrt(a[0, 0])
    l10 = a[1, 0] / l00
    l20 = a[2, 0] / l00
    l11 = np.sqrt(a[1, 1] - l10 * l10)
    l21 = (a[2, 1] - l20 * l10) / l11
    l22 = np.sqrt(a[2, 2] - l20 * l20 - l21 * l21)
    y0 = b[0] / l00
    y1 = (b[1] - l10 * y0) / l11
    y2 = (b[2] - l20 * y0 - l21 * y1) / l22
    x2 = y2 / l22
    x1 = (y1 - l21 * x2) / l11
    x0 = (y0 - l10 * x1 - l20 * x2) / l00
    return np.array([x0, x1, x2])


@njit(cache=True)
def _cubic_weights(t, weights, slopes):
    """Catmull-Rom weights of the four samples around fraction t in [0, 1), and their derivatives in t."""
    t2 = t * t
    t3 = t2 * t
    weights[0] = 0.5 * (-t3 + 2 * t2 - t)
    weights[1] = 0.5 * (3 * t3 - 5 * t2 + 2)
    weights[2] = 0.5 * (-3 * t3 + 4 * t2 + t)
    weights[3] = 0.5 * (t3 - t2)
    slopes[0] = 0.5 * (-3 * t2 + 4 * t - 1)
    slopes[1] = 0.5 * (9 * t2 - 10 * t)
    slopes[2] = 0.5 * (-9 * t2 + 8 * t + 1)
    slopes[3] = 0.5 * (3 * t2 - 2 * t)


@njit(cache=True)
def bicubic(grid, u, v, out):
    """Catmull-Rom interpolation of `grid` (samples at integer (column u, row v)) at (u, v): out = (value,
    d/du, d/dv); False when the 4 x 4 samples around it are not all inside the grid."""
    height, width = grid.shape
    i0 = int(np.floor(u))
    j0 = int(np.floor(v))
    if i0 < 1 or j0 < 1 or i0 + 2 >= width or j0 + 2 >= height:
        return False
    wu = np.empty(4)
    su = np.empty(4)
    wv = np.empty(4)
    sv = np.empty(4)
    _cubic_weights(u - i0, wu, su)
    _cubic_weights(v - j0, wv, sv)
    value = 0.0
    du = 0.0
    dv = 0.0
    for b in range(4):
        for a in range(4):
            g = grid[j0 - 1 + b, i0 - 1 + a]
            value += wu[a] * wv[b] * g
            du += su[a] * wv[b] * g
            dv += wu[a] * sv[b] * g
    out[0] = value
    out[1] = du
    out[2] = dv
    return True


@njit(cache=True)
def refine_pose(points, pose, distance_sq, origin_x_m, origin_y_m, meters_per_cell, prior, prior_weights,
                max_distance_m, huber_m, iterations, information):
    """Gauss-Newton on the scan points' distances to the nearest obstacle point.

    points: (n, 2) metres in the scan frame; pose, prior: (3,) x, y, theta in the grid's frame; distance_sq:
    (h, w) the squared distance (m^2) from each cell centre to its nearest obstacle point, interpolated
    bicubically (a straight wall's squared distance is a quadratic, which the interpolation keeps exactly, so
    the minimum lies on the wall, not on a cell). Each point's residual is the square root of the interpolated
    value, its Jacobian that of the value over twice the residual (the wall's normal): point-to-line.
    prior_weights: (3,) weights (1 / m^2, 1 / m^2, 1 / rad^2) of the pull toward `prior`, per point. Points
    farther than `max_distance_m` are left out (outliers), those farther than `huber_m` weighed down (Huber).
    `information` (3, 3) receives the points' Gauss-Newton matrix J^T W J at the last linearisation (how well
    they pin each direction: in a corridor, hardly along it). Returns (x, y, theta, rms of the distances used in
    metres, share of the points used).
    """
    n = points.shape[0]
    x, y, theta = pose[0], pose[1], pose[2]
    rms, used_share = 0.0, 0.0
    sample = np.empty(3)
    max_sq = max_distance_m * max_distance_m
    for _ in range(iterations):
        c, s = np.cos(theta), np.sin(theta)
        hessian = np.zeros((3, 3))
        gradient = np.zeros(3)
        used = 0
        total_sq = 0.0
        for k in range(n):
            px, py = points[k, 0], points[k, 1]
            wx = x + c * px - s * py
            wy = y + s * px + c * py
            u = (wx - origin_x_m) / meters_per_cell - 0.5
            v = (wy - origin_y_m) / meters_per_cell - 0.5
            if not bicubic(distance_sq, u, v, sample):
                continue
            d_sq = max(sample[0], 0.0)
            if d_sq > max_sq:
                continue
            used += 1
            total_sq += d_sq
            r = np.sqrt(d_sq)
            if r < 1e-6:
                continue  # on the surface: no direction to move it
            gx = sample[1] / meters_per_cell / (2 * r)   # d r / d wx
            gy = sample[2] / meters_per_cell / (2 * r)
            jt = gx * (-s * px - c * py) + gy * (c * px - s * py)  # d r / d theta
            jac = (gx, gy, jt)
            weight = 1.0 if r <= huber_m else huber_m / r   # Huber: far points pull less
            for a in range(3):
                gradient[a] += weight * jac[a] * r
                for b in range(3):
                    hessian[a, b] += weight * jac[a] * jac[b]
        if used < 3:
            return x, y, theta, np.inf, used / max(n, 1)
        rms, used_share = np.sqrt(total_sq / used), used / n
        information[:, :] = hessian
        current = np.array([x, y, theta])
        for d in range(3):
            hessian[d, d] += prior_weights[d] * n + 1e-9
            gradient[d] += prior_weights[d] * n * (current[d] - prior[d])
        step = _solve3(hessian, -gradient)
        x, y, theta = x + step[0], y + step[1], theta + step[2]
        if abs(step[0]) + abs(step[1]) < 1e-5 and abs(step[2]) < 1e-5:
            break
    return x, y, theta, rms, used_share
