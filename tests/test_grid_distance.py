"""The shared nearest-obstacle transform (mbot.grid_distance) against brute-force references, on random and
edge grids, and its incremental update against the transform from scratch."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mbot.grid_distance import distance_transform, nearest_obstacles, update_nearest_obstacles


def brute_squared_distance(obstacle):
    jj, ii = np.nonzero(obstacle)
    rows, cols = np.mgrid[0:obstacle.shape[0], 0:obstacle.shape[1]]
    if jj.size == 0:
        return np.full(obstacle.shape, np.inf)
    return ((rows[..., None] - jj) ** 2 + (cols[..., None] - ii) ** 2).min(axis=-1).astype(float)


def brute_force_distances(obstacle: np.ndarray, meters_per_cell: float) -> np.ndarray:
    """For each cell, the smallest centre-to-centre distance to an obstacle cell, by trying them all."""
    h, w = obstacle.shape
    out = np.full((h, w), math.inf)
    targets = list(zip(*np.nonzero(obstacle)))
    for y in range(h):
        for x in range(w):
            for oy, ox in targets:
                out[y, x] = min(out[y, x], math.sqrt((x - ox) ** 2 + (y - oy) ** 2) * meters_per_cell)
    return out


@pytest.mark.parametrize("shape, density, seed", [
    ((17, 23), 0.05, 1), ((23, 17), 0.3, 2), ((40, 40), 0.01, 3), ((1, 30), 0.1, 4), ((30, 1), 0.1, 5),
    ((1, 1), 1.0, 6), ((2, 2), 0.5, 7), ((19, 21), 0.6, 8),
])
def test_matches_brute_force_on_random_grids(shape, density, seed):
    obstacle = np.random.default_rng(seed).random(shape) < density
    assert np.array_equal(distance_transform(obstacle, 0.05), brute_force_distances(obstacle, 0.05))


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 14), st.integers(1, 14), st.integers(0, 2**32 - 1), st.floats(0.0, 1.0))
def test_matches_brute_force_property(h, w, seed, density):
    obstacle = np.random.default_rng(seed).random((h, w)) < density
    assert np.array_equal(distance_transform(obstacle), brute_force_distances(obstacle, 1.0))


def test_all_free_is_infinite_and_all_occupied_is_zero():
    assert np.isinf(distance_transform(np.zeros((5, 7), bool))).all()
    assert (distance_transform(np.ones((5, 7), bool)) == 0).all()


def test_single_obstacle_gives_euclidean_distances():
    obstacle = np.zeros((9, 11), bool)
    obstacle[3, 8] = True
    d = distance_transform(obstacle, 0.05)
    assert d[3, 8] == 0
    assert d[3, 0] == pytest.approx(8 * 0.05)
    assert d[7, 5] == pytest.approx(5 * 0.05)   # 3-4-5 triangle
    assert d[0, 0] == pytest.approx(math.hypot(8, 3) * 0.05)


def test_one_row_and_one_column():
    row = np.array([[False, False, True, False, False, False]])
    assert distance_transform(row).tolist() == [[2, 1, 0, 1, 2, 3]]
    assert distance_transform(row.T).ravel().tolist() == [2, 1, 0, 1, 2, 3]


def test_empty_grid():
    assert distance_transform(np.zeros((0, 0), bool)).shape == (0, 0)
    assert distance_transform(np.zeros((0, 5), bool)).shape == (0, 5)


def test_rejects_wrong_arrays():
    with pytest.raises(ValueError):
        distance_transform(np.zeros((3, 3), np.int8))
    with pytest.raises(ValueError):
        distance_transform(np.zeros(3, bool))
    with pytest.raises(ValueError):
        distance_transform(np.zeros((3, 3), bool), 0.0)



@pytest.mark.parametrize("shape, density", [((17, 23), 0.05), ((40, 9), 0.3), ((1, 30), 0.1), ((30, 1), 0.1),
                                            ((12, 12), 1.0)])
def test_nearest_obstacle_transform_is_exact(shape, density):
    rng = np.random.default_rng(shape[0] * 100 + shape[1])
    obstacle = rng.random(shape) < density
    obstacle.flat[0] = True
    squared, col, row = nearest_obstacles(obstacle)
    np.testing.assert_array_equal(squared, brute_squared_distance(obstacle))
    rows, cols = np.mgrid[0:shape[0], 0:shape[1]]
    assert obstacle[row, col].all()  # the named cell is an obstacle ...
    np.testing.assert_array_equal((rows - row) ** 2 + (cols - col) ** 2, squared)  # ... at that distance


@pytest.mark.parametrize("seed", range(5))
def test_incremental_nearest_obstacles_match_the_full_transform_within_the_radius(seed):
    rng = np.random.default_rng(seed)
    old = rng.random((40, 50)) < 0.04
    new = old.copy()
    flips = rng.integers(0, new.size, 12 if seed else 300)  # a few cells, or many
    new.flat[flips] = ~new.flat[flips]
    squared, col, row = nearest_obstacles(old)
    rows, cols = np.nonzero(old != new)
    update_nearest_obstacles(new, rows, cols, squared, col, row, 7.5)
    exact = brute_squared_distance(new)
    near = exact <= 7.5 ** 2
    np.testing.assert_array_equal(squared[near], exact[near])
    assert new[row[near], col[near]].all()
    assert (squared[~near] > 7.5 ** 2).all()  # farther cells are known to be far


@settings(max_examples=80, deadline=None)
@given(st.integers(1, 14), st.integers(1, 14), st.integers(0, 2**32 - 1), st.floats(0.0, 0.6))
def test_nearest_obstacle_is_the_lowest_row_then_column_of_the_nearest(h, w, seed, density):
    obstacle = np.random.default_rng(seed).random((h, w)) < density
    obstacle.flat[seed % obstacle.size] = True
    squared, col, row = nearest_obstacles(obstacle)
    jj, ii = np.nonzero(obstacle)
    for y in range(h):
        for x in range(w):
            d = (jj - y) ** 2 + (ii - x) ** 2
            assert squared[y, x] == d.min()
            assert (row[y, x], col[y, x]) == min(zip(jj[d == d.min()], ii[d == d.min()]))


def test_without_obstacles_the_nearest_is_nowhere():
    squared, col, row = nearest_obstacles(np.zeros((4, 6), bool))
    assert np.isinf(squared).all() and (col == -1).all() and (row == -1).all()


def test_update_rejects_mismatched_arrays():
    obstacle = np.zeros((4, 6), bool)
    squared, col, row = nearest_obstacles(obstacle)
    with pytest.raises(ValueError):
        update_nearest_obstacles(obstacle, np.zeros(1, np.int64), np.zeros(2, np.int64), squared, col, row, 3.0)
    with pytest.raises(ValueError):
        update_nearest_obstacles(obstacle, np.zeros(0, np.int64), np.zeros(0, np.int64), squared, col.astype(np.int64),
                                 row, 3.0)
