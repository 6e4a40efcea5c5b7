"""The obstacle distance grid: obstacle masks, point queries, safe cells and the cache (the transform itself is
tested in test_grid_distance.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mbot.grid import OccupancyGrid
from planner.distance import DistanceGrid, DistanceTracker, obstacle_mask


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


def random_map(rng: np.random.Generator, shape=(60, 80)) -> np.ndarray:
    """Log-odds cells: mostly free, some unknown, some occupied."""
    return rng.choice(np.array([-60, 0, 80], np.int8), shape, p=[0.7, 0.2, 0.1])


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("unknown_is_obstacle", [True, False])
def test_the_tracker_equals_the_capped_grid_from_scratch_on_random_map_changes(seed, unknown_is_obstacle):
    rng = np.random.default_rng(seed)
    cells = random_map(rng)
    cells[:, 40:] = -60   # an open part: distances there reach the cap
    tracker = DistanceTracker(unknown_is_obstacle, max_distance_m=0.4, tile_cells=8, max_window_share=0.6)
    values = np.array([-60, 0, 80], np.int8)
    for step in range(12):
        grid = OccupancyGrid(cells.copy(), -1.0, 0.5, 0.05)
        got = tracker.grid_for(grid)
        expected = DistanceGrid.from_grid(grid, unknown_is_obstacle, max_distance_m=0.4)
        np.testing.assert_array_equal(got.distances_m, expected.distances_m)
        assert got.distances_m.max() <= 0.4 and got.max_distance_m == 0.4
        # the next map: a few cells anywhere, a block (an area seen at once), a patch of cells, or nothing
        # changes; now and then many cells everywhere (computed afresh)
        kind = step % 5
        if kind == 0:
            flips = rng.integers(0, cells.size, 3)
            cells.flat[flips] = rng.choice(values, flips.size)
        elif kind == 1:
            y, x = rng.integers(0, 50), rng.integers(0, 70)
            cells[y:y + 10, x:x + 10] = rng.choice(values)
        elif kind == 2:
            y, x = rng.integers(0, 45), rng.integers(0, 65)
            cells[y:y + 15, x:x + 15] = rng.choice(values, (15, 15))
        elif kind == 3 and step > 5:
            cells[:] = random_map(rng)
    assert tracker.updates >= 8 and tracker.fresh == 2


def test_the_tracker_starts_afresh_on_a_new_geometry():
    tracker = DistanceTracker(max_distance_m=1.0)
    small = OccupancyGrid(np.full((5, 5), -50, np.int8), 0.0, 0.0, 0.1)
    tracker.grid_for(small)
    moved = OccupancyGrid(np.full((5, 5), -50, np.int8), 0.1, 0.0, 0.1)
    moved.cells[2, 2] = 100
    got = tracker.grid_for(moved)
    np.testing.assert_array_equal(got.distances_m, DistanceGrid.from_grid(moved, max_distance_m=1.0).distances_m)
    assert tracker.fresh == 2 and tracker.updates == 0
    with pytest.raises(ValueError):
        DistanceTracker(max_distance_m=math.inf)
