"""Each SLAM kernel against a slow, obvious Python reference, on random and edge inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mbot.grid_distance import nearest_obstacles
from slam import _kernels as K


# --- references -------------------------------------------------------------------------------------------

def bresenham(x0, y0, x1, y1):
    """Cells of the line from (x0, y0) to (x1, y1), both ends included."""
    cells = []
    dx, dy = abs(x1 - x0), -abs(y1 - y0)
    sx, sy = (1 if x0 < x1 else -1), (1 if y0 < y1 else -1)
    err = dx + dy
    while True:
        cells.append((x0, y0))
        if (x0, y0) == (x1, y1):
            return cells
        e2 = 2 * err
        if e2 >= dy:
            err, x0 = err + dy, x0 + sx
        if e2 <= dx:
            err, y0 = err + dx, y0 + sy


def trace_rays_reference(cells, offsets, counts, ox, oy, mpc, starts, ends, hits, hit_odds, miss_odds, window,
                         guard_cells=0.0, lowest=-128, highest=127):
    cells, offsets, counts = cells.astype(int), offsets.astype(float), counts.astype(int)
    h, w = cells.shape
    outside = 0

    def add(i, j, delta):  # within the clamp, but never pulled back to it from beyond
        value = cells[j, i] + delta
        if delta > 0 and value > highest:
            value = max(cells[j, i], highest)
        if delta < 0 and value < lowest:
            value = min(cells[j, i], lowest)
        cells[j, i] = value

    for (sx, sy), (ex, ey), hit in zip(starts, ends, hits):
        c0 = (math.floor((sx - ox) / mpc), math.floor((sy - oy) / mpc))
        fx, fy = (ex - ox) / mpc, (ey - oy) / mpc
        c1 = (math.floor(fx), math.floor(fy))
        line = bresenham(*c0, *c1)
        for i, j in line[:-1]:
            if 0 <= i < w and 0 <= j < h and not (hit and cells[j, i] > 0
                                                   and (i - c1[0]) ** 2 + (j - c1[1]) ** 2 <= guard_cells ** 2):
                add(i, j, -miss_odds)
        i, j = c1
        if not (0 <= i < w and 0 <= j < h):
            outside += 1
        elif hit:
            add(i, j, hit_odds)
            counts[j, i] = min(counts[j, i] + 1, window)
            offsets[j, i] += (np.array([fx - i, fy - j]) - offsets[j, i]) / counts[j, i]
        else:
            add(i, j, -miss_odds)
    return cells, offsets, counts, outside


def transform_ends(pose, ends_cells, ox, oy, mpc):
    c, s = np.cos(pose[2]), np.sin(pose[2])  # NaN for an infinite heading
    px, py = (pose[0] - ox) / mpc, (pose[1] - oy) / mpc
    return [(px + c * ex - s * ey, py + s * ex + c * ey) for ex, ey in ends_cells]


def score_simplified_reference(poses, ends, steps, cells, ox, oy, mpc, fraction):
    h, w = cells.shape

    def odds(x, y):
        i, j = math.floor(x), math.floor(y)
        return int(cells[j, i]) if 0 <= i < w and 0 <= j < h else 0

    out = []
    for pose in poses:
        c, s = math.cos(pose[2]), math.sin(pose[2])
        total = 0.0
        for (ex, ey), (stx, sty) in zip(transform_ends(pose, ends, ox, oy, mpc), steps):
            wx, wy = c * stx - s * sty, s * stx + c * sty
            if odds(ex, ey) > 0:
                total += odds(ex, ey)
            else:
                total += fraction * max(0, odds(ex - wx, ey - wy), odds(ex + wx, ey + wy))
        out.append(total)
    return np.array(out)


def score_points_reference(poses, ends, points, ox, oy, mpc, table, per_cell_sq, outside):
    h, w = points.shape[:2]
    out = []
    for pose in poses:
        total = 0.0
        for ex, ey in transform_ends(pose, ends, ox, oy, mpc):
            if 0 <= ex < w and 0 <= ey < h and not np.isnan(points[math.floor(ey), math.floor(ex), 0]):
                i, j = math.floor(ex), math.floor(ey)
                d2 = (ex - points[j, i, 0]) ** 2 + (ey - points[j, i, 1]) ** 2
                total += table[min(int(d2 * per_cell_sq), len(table) - 1)]
            else:
                total += outside
        out.append(total)
    return np.array(out)


# --- mapping ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("seed, rule", [(seed, rule) for seed in range(6) for rule in ("seed", "guarded")])
def test_trace_rays_matches_reference(seed, rule):
    rng = np.random.default_rng(seed)
    h, w, mpc, ox, oy = int(rng.integers(3, 30)), int(rng.integers(3, 30)), 0.05, -0.4, -0.3
    cells = rng.integers(-128, 128, (h, w)).astype(np.int8)
    cells[0, 0], cells[-1, -1] = 127, -128  # saturation in both directions
    offsets = rng.random((h, w, 2)).astype(np.float32)
    counts = rng.integers(0, 5, (h, w)).astype(np.uint8)
    n = 40
    # starts inside and outside the grid, ends anywhere (some beyond the edge)
    starts = np.column_stack((rng.uniform(ox - 0.2, ox + w * mpc + 0.2, n), rng.uniform(oy - 0.2, oy + h * mpc + 0.2, n)))
    ends = starts + rng.normal(0, 0.5, (n, 2))
    hits = rng.random(n) < 0.7
    # the seed's +3/-1 with the int8 bounds, or +7/-3 with a guard of 2.5 cells and a clamp inside the bounds
    args = (3, 1, 4, 0.0, -128, 127) if rule == "seed" else (7, 3, 4, 2.5, -40, 100)
    expected = trace_rays_reference(cells, offsets, counts, ox, oy, mpc, starts, ends, hits, *args)
    outside = K.trace_rays(cells, offsets, counts, ox, oy, mpc, starts, ends, hits, *args)
    np.testing.assert_array_equal(cells, expected[0])
    np.testing.assert_allclose(offsets, expected[1], atol=1e-5)
    np.testing.assert_array_equal(counts, expected[2])
    assert outside == expected[3]


@pytest.mark.parametrize("seed", range(4))
def test_trace_rays_into_a_window_of_the_grid_is_that_window_of_the_whole(seed):
    rng = np.random.default_rng(seed)
    h, w, mpc, ox, oy = 40, 50, 0.05, -1.0, -0.85
    starts = np.column_stack((rng.uniform(ox, ox + w * mpc, 60), rng.uniform(oy, oy + h * mpc, 60)))
    starts[:10] = np.round(starts[:10] / mpc) * mpc     # on cell boundaries, where rounding would tell
    ends = starts + rng.normal(0, 0.6, (60, 2))
    hits = rng.random(60) < 0.7
    args = (7, 3, 4, 2.5, -40, 100)
    whole = (np.zeros((h, w), np.int8), np.full((h, w, 2), 0.5, np.float32), np.zeros((h, w), np.uint8))
    K.trace_rays(*whole, ox, oy, mpc, starts, ends, hits, *args)
    row0, row1, col0, col1 = 7, 31, 12, 45
    window = tuple(np.ascontiguousarray(a[row0:row1, col0:col1]) for a in
                   (np.zeros((h, w), np.int8), np.full((h, w, 2), 0.5, np.float32), np.zeros((h, w), np.uint8)))
    K.trace_rays(*window, ox, oy, mpc, starts, ends, hits, *args, row0, col0)
    for part, full in zip(window, whole):
        np.testing.assert_array_equal(part, full[row0:row1, col0:col1])


def test_trace_rays_marks_free_cells_and_the_hit():
    cells = np.zeros((1, 10), np.int8)
    offsets = np.full((1, 10, 2), 0.5, np.float32)
    counts = np.zeros((1, 10), np.uint8)
    K.trace_rays(cells, offsets, counts, 0.0, 0.0, 1.0, np.array([[0.5, 0.5]]), np.array([[7.25, 0.5]]),
                 np.array([True]), 3, 1, 50, 0.0, -128, 127)
    assert cells[0].tolist() == [-1] * 7 + [3, 0, 0]
    assert offsets[0, 7].tolist() == pytest.approx([0.25, 0.5])
    K.trace_rays(cells, offsets, counts, 0.0, 0.0, 1.0, np.array([[0.5, 0.5]]), np.array([[7.75, 0.5]]),
                 np.array([False]), 3, 1, 50, 0.0, -128, 127)
    assert cells[0].tolist() == [-2] * 7 + [2, 0, 0]  # no return: the end cell is cleared too


def test_trace_rays_guard_and_clamp():
    cells = np.zeros((1, 10), np.int8)
    cells[0, 6] = 10     # an occupied cell just before the return (a wall the beam grazes)
    offsets = np.full((1, 10, 2), 0.5, np.float32)
    counts = np.zeros((1, 10), np.uint8)
    start, end = np.array([[0.5, 0.5]]), np.array([[7.25, 0.5]])
    for _ in range(20):
        K.trace_rays(cells, offsets, counts, 0.0, 0.0, 1.0, start, end, np.array([True]), 7, 3, 50, 2.0, -40, 100)
    # the occupied cell within the guard is never cleared, free ones there are; the clamp holds both ways
    assert cells[0].tolist() == [-40] * 6 + [10, 100, 0, 0]
    K.trace_rays(cells, offsets, counts, 0.0, 0.0, 1.0, start, end, np.array([False]), 7, 3, 50, 2.0, -40, 100)
    assert cells[0].tolist() == [-40] * 6 + [7, 97, 0, 0]  # without a return, no guard
    cells[0, 0] = -128  # beyond the clamp (a map read from a file): not pulled back, never lower
    K.trace_rays(cells, offsets, counts, 0.0, 0.0, 1.0, start, end, np.array([True]), 7, 3, 50, 2.0, -40, 100)
    assert cells[0, 0] == -128


# --- sensor models ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(4))
def test_score_simplified_matches_reference(seed):
    rng = np.random.default_rng(seed)
    cells = rng.integers(-128, 128, (25, 30)).astype(np.int8)
    poses = np.column_stack((rng.uniform(-0.5, 1.5, 20), rng.uniform(-0.5, 1.2, 20), rng.uniform(-4, 4, 20)))
    angles = rng.uniform(-np.pi, np.pi, 15)
    ranges = rng.uniform(0.2, 30, 15)
    ends = np.column_stack((ranges * np.cos(angles), ranges * np.sin(angles)))
    steps = np.column_stack((np.cos(angles), np.sin(angles)))
    out = np.empty(20)
    K.score_simplified(poses, ends, steps, cells, 0.0, 0.0, 0.05, 1 / 3, out)
    np.testing.assert_allclose(out, score_simplified_reference(poses, ends, steps, cells, 0.0, 0.0, 0.05, 1 / 3))


def random_points(rng, h, w):
    """(h, w, 2) float32 obstacle points, each inside its own cell, 30 % of the cells without (NaN)."""
    grid_j, grid_i = np.mgrid[0:h, 0:w]
    points = np.stack((grid_i + rng.random((h, w)), grid_j + rng.random((h, w))), -1).astype(np.float32)
    points[rng.random((h, w)) < 0.3] = np.nan
    return points


@pytest.mark.parametrize("seed", range(4))
def test_score_nearest_points_matches_reference(seed):
    rng = np.random.default_rng(seed)
    points = random_points(rng, 20, 25)
    table = np.sort(rng.normal(size=200))[::-1].copy()
    poses = np.column_stack((rng.uniform(-0.2, 1.4, 30), rng.uniform(-0.2, 1.1, 30), rng.uniform(-4, 4, 30)))
    ends = rng.normal(0, 8, (12, 2))
    out = np.empty(30)
    K.score_nearest_points(poses, ends, points, 0.0, 0.0, 0.05, table, 64.0, -7.5, np.inf, out)
    np.testing.assert_allclose(out, score_points_reference(poses, ends, points, 0.0, 0.0, 0.05, table, 64.0, -7.5))


def surface_points_reference(obstacle, offsets, counts, radius):
    h, w = obstacle.shape
    out = {}
    for j, i in zip(*np.nonzero(obstacle)):
        centre = np.array([i, j]) + offsets[j, i]
        total, weight = np.zeros(2), 0.0
        for jj in range(max(0, j - 1), min(h, j + 2)):
            for ii in range(max(0, i - 1), min(w, i + 2)):
                p = np.array([ii, jj]) + offsets[jj, ii]
                if obstacle[jj, ii] and np.linalg.norm(p - centre) <= radius:
                    total += max(1, counts[jj, ii]) * p
                    weight += max(1, counts[jj, ii])
        out[(j, i)] = total / weight
    return out


def test_surface_points_match_reference_and_join_a_face_split_over_two_cells():
    rng = np.random.default_rng(3)
    obstacle = rng.random((15, 15)) < 0.4
    offsets = rng.random((15, 15, 2)).astype(np.float32)
    counts = rng.integers(0, 60, (15, 15)).astype(np.uint8)
    out = np.full((15, 15, 2), -1.0, np.float32)
    K.surface_points(obstacle, offsets, counts, 0.75, 0, 15, 0, 15, out)
    for (j, i), p in surface_points_reference(obstacle, offsets, counts, 0.75).items():
        assert out[j, i].tolist() == pytest.approx(p.tolist(), abs=1e-5)
    assert (out[~obstacle] == -1.0).all()
    # within bounds (clipped to the grid): the same points there, nothing outside
    part = np.full((15, 15, 2), -1.0, np.float32)
    K.surface_points(obstacle, offsets, counts, 0.75, 4, 9, -3, 6, part)
    inside = np.zeros((15, 15), bool)
    inside[4:9, 0:6] = True
    assert (part[inside & obstacle] == out[inside & obstacle]).all() and (part[~(inside & obstacle)] == -1.0).all()
    # a wall face at y = 1.0 whose returns landed just below (row 0) and just above (row 1) the boundary
    wall = np.zeros((2, 3), bool)
    wall[:, :] = True
    offs = np.zeros((2, 3, 2), np.float32)
    offs[0, :, 1], offs[1, :, 1] = 0.9, 0.1
    offs[:, :, 0] = 0.5
    pts = np.zeros((2, 3, 2), np.float32)
    K.surface_points(wall, offs, np.full((2, 3), 10, np.uint8), 0.75, 0, 2, 0, 3, pts)
    assert pts[:, :, 1] == pytest.approx(np.ones((2, 3)))


def test_nearest_point_table_takes_the_point_of_the_nearest_cell():
    obstacle = np.zeros((6, 6), bool)
    obstacle[2, 3] = True
    squared, col, row = nearest_obstacles(obstacle)
    points = np.zeros((6, 6, 2), np.float32)
    points[2, 3] = (3.2, 2.7)
    out = np.empty((6, 6, 2), np.float32)
    K.nearest_point_table(squared, col, row, points, 4.0, 0, 6, 0, 6, out)
    near = squared <= 4.0
    assert (out[near] == np.array([3.2, 2.7], np.float32)).all()
    assert np.isnan(out[~near]).all() and (~near).any()
    part = np.zeros((6, 6, 2), np.float32)
    K.nearest_point_table(squared, col, row, points, 4.0, -2, 2, 3, 99, part)  # rows 0-1, columns 3-5
    inside = np.zeros((6, 6), bool)
    inside[0:2, 3:6] = True
    np.testing.assert_array_equal(part[inside], out[inside])
    assert (part[~inside] == 0).all()


@pytest.mark.parametrize("seed", range(3))
def test_flip_obstacles_matches_reference(seed):
    rng = np.random.default_rng(seed)
    cells = rng.integers(-5, 6, (12, 17)).astype(np.int8)
    obstacle = rng.random((12, 17)) < 0.5
    expected = obstacle.copy()
    expected[3:10, 2:11] = cells[3:10, 2:11] > 1
    flips = [(j, i) for j in range(3, 10) for i in range(2, 11) if expected[j, i] != obstacle[j, i]]
    rows, cols = np.full(63, -1, np.int64), np.full(63, -1, np.int64)
    count = K.flip_obstacles(cells, 1, obstacle, 3, 10, 2, 11, rows, cols)
    np.testing.assert_array_equal(obstacle, expected)
    assert count == len(flips) > 0 and list(zip(rows[:count], cols[:count])) == flips
    assert K.flip_obstacles(cells, 1, obstacle, 3, 10, 2, 11, rows, cols) == 0  # nothing left to flip


def spread_picks_reference(hits, max_picks):
    """Evenly spread picks among the hits, as numpy's linspace rounds them."""
    hit_indices = np.flatnonzero(hits)
    if hit_indices.size <= max_picks:
        return hit_indices
    return hit_indices[np.unique(np.linspace(0, hit_indices.size - 1, max_picks).round().astype(np.int64))]


@pytest.mark.parametrize("size, share, max_picks", [
    (324, 0.99, 120), (324, 0.3, 120), (200, 1.0, 199), (200, 1.0, 200), (200, 1.0, 201), (50, 0.5, 1),
    (50, 0.5, 2), (0, 1.0, 5), (7, 0.0, 3), (1000, 0.7, 997), (361, 1.0, 120)])
def test_spread_picks_matches_reference(size, share, max_picks):
    rng = np.random.default_rng(size + max_picks)
    hits = rng.random(size) < share
    out = np.full(max_picks, -1, np.int64)
    count = K.spread_picks(hits, max_picks, out)
    np.testing.assert_array_equal(out[:count], spread_picks_reference(hits, max_picks))


# --- filter -----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("values", [
    [0.0, 1.0, 2.0], [-1e300, 0.0], [-np.inf, -np.inf, 3.0], [np.nan, 1.0, np.nan], [-np.inf] * 4,
    [np.nan] * 3, [1e6, 1e6 - 1], [np.inf, 5.0, np.inf], [-5000.0, -5001.0], [7.0]])
def test_normalize_log_weights_is_safe(values):
    log_w = np.array(values, np.float64)
    out = np.empty_like(log_w)
    K.normalize_log_weights(log_w, out)
    assert np.isfinite(out).all() and out.sum() == pytest.approx(1.0) and (out > 0).any()
    finite = log_w[np.isfinite(log_w)]
    if np.isinf(log_w).any() and (log_w == np.inf).any():
        expected = (log_w == np.inf) / (log_w == np.inf).sum()
    elif finite.size:
        safe = np.where(np.isnan(log_w), -np.inf, log_w)
        expected = np.exp(safe - finite.max()) / np.exp(safe - finite.max()).sum()
    else:
        expected = np.full(log_w.shape, 1 / log_w.size)
    np.testing.assert_allclose(out, expected, rtol=1e-12)


def low_variance_reference(weights, u0):
    n = len(weights)
    cumulative = np.cumsum(weights)
    return [min(int(np.searchsorted(cumulative, (u0 + m) / n, side="left")), n - 1) for m in range(n)]


@pytest.mark.parametrize("seed", range(5))
def test_low_variance_resample_matches_reference(seed):
    rng = np.random.default_rng(seed)
    weights = rng.random(50) ** 4
    weights /= weights.sum()
    u0 = float(rng.random())
    out = np.empty(50, np.int64)
    K.low_variance_resample(weights, u0, out)
    assert out.tolist() == low_variance_reference(weights, u0)


def test_low_variance_resample_edges():
    out = np.empty(4, np.int64)
    K.low_variance_resample(np.array([0.0, 0.0, 1.0, 0.0]), 0.999, out)
    assert out.tolist() == [2, 2, 2, 2]
    K.low_variance_resample(np.array([0.25, 0.25, 0.25, 0.25 - 1e-9]), 0.9999999, out)  # sums a hair below 1
    assert out.tolist() == [0, 1, 2, 3]


def test_sample_rotation_translation_rotation_matches_reference():
    rng = np.random.default_rng(1)
    poses = np.column_stack((rng.normal(size=20), rng.normal(size=20), rng.uniform(-np.pi, np.pi, 20)))
    noise = rng.normal(size=(20, 3))
    expected = []
    for (x, y, th), (n1, n2, n3) in zip(poses, noise):
        r1, d, r2 = 0.3 + 0.1 * n1, -0.2 + 0.05 * n2, -2.9 + 0.2 * n3
        expected.append((x + d * math.cos(th + r1), y + d * math.sin(th + r1),
                         math.remainder(th + r1 + r2, 2 * math.pi)))
    K.sample_rotation_translation_rotation(poses, 0.3, -0.2, -2.9, 0.1, 0.05, 0.2, noise)
    np.testing.assert_allclose(poses, expected, atol=1e-12)
    assert (poses[:, 2] > -np.pi).all() and (poses[:, 2] <= np.pi).all()


def test_weighted_mean_pose_uses_the_circular_mean_of_headings():
    poses = np.array([[0.0, 0.0, np.pi - 0.1], [2.0, 4.0, -np.pi + 0.1], [1.0, 1.0, np.pi - 0.05]])
    weights = np.array([0.25, 0.25, 0.5])
    x, y, theta = K.weighted_mean_pose(poses, weights)
    assert (x, y) == pytest.approx((1.0, 1.5))
    expected = math.atan2((weights * np.sin(poses[:, 2])).sum(), (weights * np.cos(poses[:, 2])).sum())
    assert theta == pytest.approx(expected) and abs(theta) > 3.0


@pytest.mark.parametrize("seed, negligible", [(seed, negligible) for seed in range(4) for negligible in (10.0, 2.0)])
def test_score_nearest_points_cuts_short_only_particles_of_negligible_weight(seed, negligible):
    rng = np.random.default_rng(seed)
    points = random_points(rng, 30, 30)
    table = np.linspace(0.5, -3.0, 300)  # its best entry above 0: the bound must use it
    poses = np.column_stack((rng.uniform(0.3, 1.2, 200), rng.uniform(0.3, 1.2, 200), rng.uniform(-4, 4, 200)))
    ends = rng.normal(0, 6, (70, 2))
    full = score_points_reference(poses, ends, points, 0.0, 0.0, 0.05, table, 32.0, -4.0)
    out = np.empty(200)
    K.score_nearest_points(poses, ends, points, 0.0, 0.0, 0.05, table, 32.0, -4.0, negligible, out)
    kept = full >= full.max() - negligible
    np.testing.assert_allclose(out[kept], full[kept])
    assert np.all(out[~kept] >= full[~kept] - 1e-9) and np.all(out[~kept] < full.max() - negligible)
    assert np.any(out[~kept] > full[~kept] + 1e-6)  # some were cut short (else the test shows nothing)


@pytest.mark.filterwarnings("ignore:invalid value")
def test_score_nearest_points_edges_off_grid_non_finite_and_empty():
    points = np.full((4, 5, 2), np.nan, np.float32)
    points[1, 2] = (2.5, 1.5)
    table = np.array([0.0, -1.0, -2.0, -3.0])
    ends = np.array([[0.0, 0.0], [1e12, 0.0], [-0.4, 0.0], [0.25, 0.0], [np.inf, 0.0]])
    poses = np.array([[0.125, 0.075, 0.0], [np.nan, 0.0, 0.0], [1e300, 0.0, 0.0], [0.125, 0.075, np.inf]])
    out = np.empty(4)
    K.score_nearest_points(poses, ends, points, 0.0, 0.0, 0.05, table, 10.0, -7.5, np.inf, out)
    np.testing.assert_allclose(out, score_points_reference(poses, ends, points, 0.0, 0.0, 0.05, table, 10.0, -7.5))
    assert out[0] == 0.0 - 7.5 - 1.0 + 0.0 - 7.5  # on the point, off the grid, 0.4 and 0.25 cells from it, off
    assert out[1] == out[2] == out[3] == 5 * -7.5
    empty = np.empty(4)
    K.score_nearest_points(poses, np.empty((0, 2)), points, 0.0, 0.0, 0.05, table, 10.0, -7.5, 3.0, empty)
    assert empty.tolist() == [0.0] * 4
