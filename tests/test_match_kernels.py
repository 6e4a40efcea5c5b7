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


def test_mean_score_matches_reference_inside_and_off_the_grid():
    rng = np.random.default_rng(2)
    grid = rng.random((10, 12)).astype(np.float32)
    cells = rng.integers(-3, 15, size=(3, 25, 2)).astype(np.int32)
    for angle in range(3):
        for dx, dy in ((0, 0), (2, -1), (-20, 0), (5, 5)):
            assert _match_kernels.mean_score(grid, cells, angle, dx, dy) == pytest.approx(
                mean_reference(grid, cells, angle, dx, dy), abs=1e-6)


@pytest.mark.parametrize("seed,window,depth", [(0, 5, 3), (1, 7, 4), (2, 3, 1), (3, 0, 2), (4, 9, 5)])
def test_branch_and_bound_finds_the_brute_force_best(seed, window, depth):
    rng = np.random.default_rng(seed)
    grid = rng.random((30, 30)).astype(np.float32) ** 4   # a few bright cells, like walls
    cells = rng.integers(5, 25, size=(4, 15, 2)).astype(np.int32)
    score, a, dx, dy = _match_kernels.branch_and_bound(levels_of(grid, depth), cells, window, window, 0.0)
    brute = max((mean_reference(grid, cells, aa, x, y), aa, x, y) for aa in range(4)
                for x in range(-window, window + 1) for y in range(-window, window + 1))
    assert score == pytest.approx(brute[0], abs=1e-6)
    assert mean_reference(grid, cells, a, dx, dy) == pytest.approx(score, abs=1e-6)
    assert abs(dx) <= window and abs(dy) <= window


def test_branch_and_bound_reports_nothing_above_min_score():
    grid = np.full((8, 8), 0.5, np.float32)
    cells = np.full((1, 4, 2), 3, np.int32)
    assert _match_kernels.branch_and_bound(levels_of(grid, 2), cells, 2, 2, 0.9) == (-1.0, -1, 0, 0)
    empty = np.zeros((8, 8), np.float32)
    assert _match_kernels.branch_and_bound(levels_of(empty, 2), cells, 2, 2, 0.0)[1] == -1


def test_solve3_matches_numpy():
    rng = np.random.default_rng(3)
    for _ in range(20):
        m = rng.normal(size=(3, 3))
        a = m @ m.T + 0.1 * np.eye(3)
        b = rng.normal(size=3)
        np.testing.assert_allclose(_match_kernels._solve3(a, b), np.linalg.solve(a, b), rtol=1e-9, atol=1e-9)


def refine_reference(points, pose, nearest, ox, oy, mpc, prior, weights, max_d, iterations):
    """The same Gauss-Newton written plainly with numpy."""
    x = np.array(pose, float)
    n = len(points)
    rms, share = 0.0, 0.0
    h, w = nearest.shape[:2]
    for _ in range(iterations):
        c, s = math.cos(x[2]), math.sin(x[2])
        rows_j, residuals = [], []
        for px, py in points:
            wx, wy = x[0] + c * px - s * py, x[1] + s * px + c * py
            i, j = math.floor((wx - ox) / mpc), math.floor((wy - oy) / mpc)
            if not (0 <= i < w and 0 <= j < h) or np.isnan(nearest[j, i, 0]):
                continue
            e = np.array([wx - (ox + nearest[j, i, 0] * mpc), wy - (oy + nearest[j, i, 1] * mpc)])
            if e @ e > max_d ** 2:
                continue
            rows_j.append(np.array([[1, 0, -s * px - c * py], [0, 1, c * px - s * py]]))
            residuals.append(e)
        if len(residuals) < 3:
            return (*x, math.inf, len(residuals) / n)
        rms, share = math.sqrt(np.mean([e @ e for e in residuals])), len(residuals) / n
        hessian = sum(jj.T @ jj for jj in rows_j) + np.diag(weights) * n
        gradient = sum(jj.T @ e for jj, e in zip(rows_j, residuals)) + np.asarray(weights) * n * (x - prior)
        step = np.linalg.solve(hessian, -gradient)
        x = x + step
        if abs(step[0]) + abs(step[1]) < 1e-5 and abs(step[2]) < 1e-5:
            break
    return (*x, rms, share)


def wall_nearest(h: int, w: int) -> np.ndarray:
    """The nearest-point table of an L of walls along row 2 and column 3 (points on the cells' lower edges)."""
    nearest = np.empty((h, w, 2), np.float32)
    for j in range(h):
        for i in range(w):
            to_row, to_col = abs(j - 2), abs(i - 3)
            nearest[j, i] = (i + 0.5, 2.5) if to_row <= to_col else (3.5, j + 0.5)
    nearest[h - 2:, w - 2:] = np.nan   # a corner with nothing near
    return nearest


@pytest.mark.parametrize("seed", range(4))
def test_refine_pose_matches_reference(seed):
    rng = np.random.default_rng(seed)
    nearest = wall_nearest(40, 40)
    points = np.vstack((np.column_stack((rng.uniform(0.2, 1.5, 20), np.full(20, 0.1))),
                        np.column_stack((np.full(20, 0.12), rng.uniform(0.2, 1.5, 20)))))
    pose = np.array([0.05 + rng.normal(0, 0.02), 0.03 + rng.normal(0, 0.02), rng.normal(0, 0.03)])
    prior = np.array([0.06, 0.02, 0.0])
    weights = np.array([1.0, 1.0, 0.5]) * (seed % 2)
    got = _match_kernels.refine_pose(points, pose, nearest, 0.0, 0.0, 0.05, prior, weights, 0.2, 10)
    want = refine_reference(points, pose, nearest, 0.0, 0.0, 0.05, prior, weights, 0.2, 10)
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-7)


def test_refine_pose_with_too_few_points_keeps_the_pose():
    nearest = np.full((5, 5, 2), np.nan, np.float32)
    points = np.array([[0.1, 0.1], [0.2, 0.0]])
    x, y, theta, rms, share = _match_kernels.refine_pose(points, np.array([0.1, 0.2, 0.3]), nearest, 0.0, 0.0,
                                                         0.05, np.zeros(3), np.zeros(3), 0.2, 5)
    assert (x, y, theta) == (0.1, 0.2, 0.3) and rms == math.inf and share == 0.0
