"""The obstacle distance grid against a brute-force reference, on random and edge grids."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mbot.grid import OccupancyGrid
from planner.distance import DistanceGrid, distance_transform, obstacle_mask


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


def test_unknown_cells_are_obstacles_unless_told_otherwise():
    cells = np.full((5, 5), -50, np.int8)
    cells[0, 0] = 0      # unknown
    cells[4, 4] = 10     # occupied
    grid = OccupancyGrid(cells, -1.0, -1.0, 0.1)
    strict = DistanceGrid.from_grid(grid)
    lenient = DistanceGrid.from_grid(grid, unknown_is_obstacle=False)
    assert strict.distances_m[0, 1] == pytest.approx(0.1)
    assert lenient.distances_m[0, 1] == pytest.approx(math.hypot(3, 4) * 0.1)
    assert obstacle_mask(cells).sum() == 2 and obstacle_mask(cells, False).sum() == 1


def test_distance_at_a_point_and_safe_mask_is_strict():
    cells = np.full((5, 5), -50, np.int8)
    cells[2, 2] = 100
    distances = DistanceGrid.from_grid(OccupancyGrid(cells, 0.0, 0.0, 0.05))
    assert distances.distance_at(0.125, 0.025) == pytest.approx(0.1)     # cell (2, 0): two cells below
    assert distances.distance_at(-1.0, 0.0) == 0.0 and distances.distance_at(math.nan, 0.0) == 0.0
    safe = distances.safe_mask(0.1)
    assert not safe[0, 2]        # exactly at the radius: touching, as in the original course check
    assert safe[0, 1]            # sqrt(5) cells away


def test_derived_values_are_cached_per_key():
    distances = DistanceGrid.from_grid(OccupancyGrid.unknown(4, 4, 0.1))
    calls = []
    build = lambda dg: calls.append(1) or len(calls)  # noqa: E731
    assert distances.derived("a", build) == 1 and distances.derived("a", build) == 1
    assert distances.derived("b", build) == 2
