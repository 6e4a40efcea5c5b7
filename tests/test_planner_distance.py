"""The obstacle distance grid: obstacle masks, point queries, safe cells and the cache (the transform itself is
tested in test_grid_distance.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mbot.grid import OccupancyGrid
from planner.distance import DistanceGrid, obstacle_mask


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
