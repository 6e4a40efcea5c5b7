"""The scan matcher's numba kernels against slow, obvious Python references, on random and edge inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slam import _match_kernels


def pool_reference(previous: np.ndarray, step: int) -> np.ndarray:
    h, w = previous.shape
    out = np.empty_like(previous)
    for j in range(h):
        for i in range(w):
            out[j, i] = max(previous[jj, ii] for jj in (j, j + step) for ii in (i, i + step) if jj < h and ii < w)
    return out


def mean_reference(grid, cells, angle, dx, dy):
    h, w = grid.shape
    values = [grid[j + dy, i + dx] if 0 <= i + dx < w and 0 <= j + dy < h else 0.0 for i, j in cells[angle]]
    return sum(values) / len(values)


def levels_of(score: np.ndarray, depth: int) -> np.ndarray:
    levels = np.empty((depth,) + score.shape, np.float32)
    levels[0] = score
    for k in range(1, depth):
        _match_kernels.pool_level(levels[k - 1], 1 << (k - 1), levels[k])
    return levels


@pytest.mark.parametrize("shape,step", [((7, 9), 1), ((16, 5), 2), ((3, 3), 4), ((1, 1), 1), ((12, 12), 8)])
def test_pool_level_matches_reference(shape, step):
    rng = np.random.default_rng(step)
    grid = rng.random(shape).astype(np.float32)
    out = np.empty_like(grid)
    _match_kernels.pool_level(grid, step, out)
    np.testing.assert_array_equal(out, pool_reference(grid, step))


def test_pooled_levels_are_window_maxima():
    grid = np.random.default_rng(1).random((20, 17)).astype(np.float32)
    levels = levels_of(grid, 4)
    for k in range(4):
        side = 1 << k
        expected = np.array([[grid[j:j + side, i:i + side].max() for i in range(17)] for j in range(20)])
        np.testing.assert_array_equal(levels[k], expected)


def score_grids_reference(nearest, mpc, sigma):
    h, w = nearest.shape[:2]
    d_sq = [[((nearest[j, i, 0] - i - 0.5) ** 2 + (nearest[j, i, 1] - j - 0.5) ** 2) * mpc ** 2
             for i in range(w)] for j in range(h)]
    found = [d for row in d_sq for d in row if not math.isnan(d)]
    largest = max(found) if found else 1.0
    score = [[0.0 if math.isnan(d) else math.exp(-d / (2 * sigma ** 2)) for d in row] for row in d_sq]
    distance = [[largest if math.isnan(d) else d for d in row] for row in d_sq]
    return np.array(score), np.array(distance)


@pytest.mark.parametrize("shape,empty_share", [((9, 7), 0.3), ((4, 5), 1.0), ((1, 1), 0.0), ((6, 6), 0.0)])
def test_score_grids_match_reference(shape, empty_share):
    rng = np.random.default_rng(shape[0])
    nearest = (rng.random(shape + (2,)) * max(shape)).astype(np.float32)
    nearest[rng.random(shape) < empty_share] = np.nan
    score, distance = np.empty(shape, np.float32), np.empty(shape, np.float32)
    _match_kernels.score_grids(nearest, 0.05, 0.05, score, distance)
    expected_score, expected_distance = score_grids_reference(nearest.astype(np.float64), 0.05, 0.05)
    np.testing.assert_allclose(score, expected_score, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(distance, expected_distance, rtol=1e-5, atol=1e-9)


def test_mean_score_matches_reference_inside_and_off_the_grid():
    rng = np.random.default_rng(2)
    grid = rng.random((10, 12)).astype(np.float32)
    cells = rng.integers(-3, 15, size=(3, 25, 2)).astype(np.int32)
    for angle in range(3):
        for dx, dy in ((0, 0), (2, -1), (-20, 0), (5, 5)):
            assert _match_kernels.mean_score(grid, cells, angle, dx, dy) == pytest.approx(
                mean_reference(grid, cells, angle, dx, dy), abs=1e-6)


@pytest.mark.parametrize("seed,window,depth,shift_penalty", [(0, 5, 3, 0.0), (1, 7, 4, 0.0), (2, 3, 1, 0.0),
                                                             (3, 0, 2, 0.0), (4, 9, 5, 0.0), (5, 6, 3, 0.004),
                                                             (6, 9, 4, 0.02)])
def test_branch_and_bound_finds_the_brute_force_best(seed, window, depth, shift_penalty):
    rng = np.random.default_rng(seed)
    grid = rng.random((30, 30)).astype(np.float32) ** 4   # a few bright cells, like walls
    cells = rng.integers(5, 25, size=(4, 15, 2)).astype(np.int32)
    angle_penalties = rng.uniform(0, 0.05, 4) if shift_penalty else np.zeros(4)

    def penalised(aa, x, y):
        return mean_reference(grid, cells, aa, x, y) - angle_penalties[aa] - shift_penalty * (x * x + y * y)

    score, a, dx, dy = _match_kernels.branch_and_bound(levels_of(grid, depth), cells, window, window, -1.0,
                                                       angle_penalties, shift_penalty)
    brute = max((penalised(aa, x, y), aa, x, y) for aa in range(4)
                for x in range(-window, window + 1) for y in range(-window, window + 1))
    assert score == pytest.approx(brute[0], abs=1e-6)
    assert penalised(a, dx, dy) == pytest.approx(score, abs=1e-6)
    assert abs(dx) <= window and abs(dy) <= window


def test_branch_and_bound_reports_nothing_above_min_score():
    grid = np.full((8, 8), 0.5, np.float32)
    cells = np.full((1, 4, 2), 3, np.int32)
    none = np.zeros(1)
    assert _match_kernels.branch_and_bound(levels_of(grid, 2), cells, 2, 2, 0.9, none, 0.0) == (-1.0, -1, 0, 0)
    empty = np.zeros((8, 8), np.float32)
    assert _match_kernels.branch_and_bound(levels_of(empty, 2), cells, 2, 2, 0.0, none, 0.0)[1] == -1


def test_solve3_matches_numpy():
    rng = np.random.default_rng(3)
    for _ in range(20):
        m = rng.normal(size=(3, 3))
        a = m @ m.T + 0.1 * np.eye(3)
        b = rng.normal(size=3)
        np.testing.assert_allclose(_match_kernels._solve3(a, b), np.linalg.solve(a, b), rtol=1e-9, atol=1e-9)


def catmull_rom(grid, u, v):
    """(value, d/du, d/dv) of the Catmull-Rom interpolation, from the 1-D formula applied along rows then
    columns; None outside."""
    i0, j0 = math.floor(u), math.floor(v)
    h, w = grid.shape
    if i0 < 1 or j0 < 1 or i0 + 2 >= w or j0 + 2 >= h:
        return None

    def cubic(p, t):   # value and slope of the spline through p[0..3] at t in [0, 1) between p[1] and p[2]
        a = -0.5 * p[0] + 1.5 * p[1] - 1.5 * p[2] + 0.5 * p[3]
        b = p[0] - 2.5 * p[1] + 2 * p[2] - 0.5 * p[3]
        c = -0.5 * p[0] + 0.5 * p[2]
        return ((a * t + b) * t + c) * t + p[1], (3 * a * t + 2 * b) * t + c

    fu, fv = u - i0, v - j0
    rows = [cubic(grid[j0 - 1 + b, i0 - 1:i0 + 3].astype(float), fu) for b in range(4)]
    value, dv = cubic([r[0] for r in rows], fv)
    du, _ = cubic([r[1] for r in rows], fv)
    return value, du, dv


def refine_reference(points, pose, distance_sq, ox, oy, mpc, prior, weights, max_d, huber, iterations):
    """The same Gauss-Newton written plainly with numpy: residual sqrt of the interpolated squared distance."""
    x = np.array(pose, float)
    n = len(points)
    rms, share = 0.0, 0.0
    for _ in range(iterations):
        c, s = math.cos(x[2]), math.sin(x[2])
        hessian, gradient, squares = np.zeros((3, 3)), np.zeros(3), []
        for px, py in points:
            wx, wy = x[0] + c * px - s * py, x[1] + s * px + c * py
            sample = catmull_rom(distance_sq, (wx - ox) / mpc - 0.5, (wy - oy) / mpc - 0.5)
            if sample is None or max(sample[0], 0.0) > max_d ** 2:
                continue
            squares.append(max(sample[0], 0.0))
            r = math.sqrt(squares[-1])
            if r < 1e-6:
                continue
            gx, gy = sample[1] / mpc / (2 * r), sample[2] / mpc / (2 * r)
            jac = np.array([gx, gy, gx * (-s * px - c * py) + gy * (c * px - s * py)])
            weight = 1.0 if r <= huber else huber / r
            hessian += weight * np.outer(jac, jac)
            gradient += weight * jac * r
        if len(squares) < 3:
            return (*x, math.inf, len(squares) / n)
        rms, share = math.sqrt(np.mean(squares)), len(squares) / n
        hessian += np.diag(np.asarray(weights) * n + 1e-9)
        gradient += np.asarray(weights) * n * (x - prior)
        step = np.linalg.solve(hessian, -gradient)
        x = x + step
        if abs(step[0]) + abs(step[1]) < 1e-5 and abs(step[2]) < 1e-5:
            break
    return (*x, rms, share)


def wall_distance_sq(h: int, w: int, mpc: float) -> np.ndarray:
    """Squared distances (m^2) from each cell centre to an L of walls along y = 2 cells and x = 3 cells."""
    cols, rows = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    return (np.minimum(np.abs(rows - 2.0), np.abs(cols - 3.0)) * mpc).astype(np.float32) ** 2


def test_bicubic_matches_reference_and_reproduces_quadratics():
    rng = np.random.default_rng(5)
    grid = rng.random((9, 11)).astype(np.float32)
    out = np.empty(3)
    for u, v in rng.uniform(-1, 11, size=(40, 2)):
        want = catmull_rom(grid, u, v)
        assert _match_kernels.bicubic(grid, u, v, out) == (want is not None)
        if want is not None:
            np.testing.assert_allclose(out, want, rtol=1e-5, atol=1e-6)
    cols, rows = np.meshgrid(np.arange(11.0), np.arange(9.0))
    quadratic = ((cols - 4.3) ** 2 + 0.5 * (rows - 3.7) ** 2).astype(np.float32)
    assert _match_kernels.bicubic(quadratic, 4.3, 3.7, out) and abs(out[0]) < 1e-4 and abs(out[1]) < 1e-4


@pytest.mark.parametrize("seed", range(4))
def test_refine_pose_matches_reference(seed):
    rng = np.random.default_rng(seed)
    mpc = 0.05
    distance_sq = wall_distance_sq(40, 40, mpc)
    points = np.vstack((np.column_stack((rng.uniform(0.2, 1.5, 20), np.full(20, 0.1))),
                        np.column_stack((np.full(20, 0.15), rng.uniform(0.2, 1.5, 20)))))
    pose = np.array([rng.normal(0, 0.02), rng.normal(0, 0.02), rng.normal(0, 0.03)])
    prior = np.array([0.01, -0.01, 0.0])
    weights = np.array([1.0, 1.0, 0.5]) * (seed % 2)
    information = np.zeros((3, 3))
    got = _match_kernels.refine_pose(points, pose, distance_sq, 0.0, 0.0, mpc, prior, weights, 0.2, 0.02, 10,
                                     information)
    want = refine_reference(points, pose, distance_sq, 0.0, 0.0, mpc, prior, weights, 0.2, 0.02, 10)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
    if seed % 2 == 0:   # no prior: the L of walls is found where the points lie on it (to a few mm: the
        # squared distance has a crease where the nearer wall changes, which the cubic rounds)
        assert abs(got[0]) < 5e-3 and abs(got[1]) < 5e-3 and abs(got[2]) < 5e-3
    assert np.all(np.linalg.eigvalsh(information) > 0)


def test_refine_pose_with_too_few_points_keeps_the_pose():
    distance_sq = np.full((5, 5), 1.0, np.float32)
    points = np.array([[0.1, 0.1], [0.2, 0.0]])
    x, y, theta, rms, share = _match_kernels.refine_pose(points, np.array([0.1, 0.2, 0.3]), distance_sq, 0.0, 0.0,
                                                         0.05, np.zeros(3), np.zeros(3), 0.2, 0.02, 5,
                                                         np.zeros((3, 3)))
    assert (x, y, theta) == (0.1, 0.2, 0.3) and rms == math.inf and share == 0.0
