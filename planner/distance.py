"""Obstacle distance grid: for each cell of an occupancy grid, the distance in metres to the nearest obstacle.

    from planner.distance import DistanceGrid
    distances = DistanceGrid.from_grid(grid)              # unknown cells count as obstacles
    distances.distances_m[j, i]                           # metres from cell (i, j) to the nearest obstacle
    distances.distance_at(x_m, y_m)                       # same, at a point (0.0 outside the grid)
    distances.safe_mask(0.1)                              # cells farther than 0.1 m from every obstacle

An obstacle is a cell with log-odds > 0, and by default an unknown cell (log-odds 0) too. Distances are
exact Euclidean, centre to centre (an obstacle cell itself is at 0), and inf in a grid with no obstacle at
all. Cells outside the grid are not obstacles: a search never leaves the grid anyway.

A DistanceGrid is meant to be built once per map and shared by every query on that map; `planner.astar`
keeps its per-parameter search arrays in the grid's cache (`derived`), so later queries reuse them.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import Any

import numpy as np

from mbot.grid import OccupancyGrid
from mbot.grid_distance import distance_transform

_CACHE_ENTRIES = 8  # derived arrays kept per grid (one set per distinct planning parameters)
# A cell is safe for a robot of radius r when its obstacle distance exceeds r by more than this. Without
# it, a map whose resolution came through float32 (0.05 m arrives as 0.0500000007) would turn an obstacle
# exactly at the radius, which touches the robot, into a safe cell.
TOUCH_TOLERANCE_M = 1e-6


def safe_threshold(radius_m: float) -> float:
    """The obstacle distance a cell must exceed to be safe for a robot of radius `radius_m`."""
    return float(radius_m) + TOUCH_TOLERANCE_M


def obstacle_mask(cells: np.ndarray, unknown_is_obstacle: bool = True) -> np.ndarray:
    """Cells that are obstacles: log-odds > 0, or >= 0 when unknown cells count as obstacles."""
    return cells >= 0 if unknown_is_obstacle else cells > 0


class DistanceGrid:
    """Distances in metres from each cell of `grid` to its nearest obstacle, plus a cache for planners."""

    def __init__(self, grid: OccupancyGrid, distances_m: np.ndarray, unknown_is_obstacle: bool) -> None:
        if distances_m.shape != grid.cells.shape or distances_m.dtype != np.float64:
            raise ValueError(f"distances must be float64 of shape {grid.cells.shape}, "
                             f"got {distances_m.dtype} {distances_m.shape}")
        self.grid = grid
        self.distances_m = distances_m
        self.unknown_is_obstacle = unknown_is_obstacle
        self._cache: dict[Hashable, Any] = {}

    @classmethod
    def from_grid(cls, grid: OccupancyGrid, unknown_is_obstacle: bool = True) -> DistanceGrid:
        mask = obstacle_mask(grid.cells, unknown_is_obstacle)
        return cls(grid, distance_transform(mask, grid.meters_per_cell), unknown_is_obstacle)

    def distance_at(self, x_m: float, y_m: float) -> float:
        """Metres from the cell containing (x, y) to the nearest obstacle; 0.0 outside the grid."""
        if not (np.isfinite(x_m) and np.isfinite(y_m)):
            return 0.0
        i, j = self.grid.cell_of(x_m, y_m)
        return float(self.distances_m[j, i]) if self.grid.contains_cell(i, j) else 0.0

    def safe_mask(self, radius_m: float) -> np.ndarray:
        """Cells farther than `radius_m` from every obstacle: where a robot of that radius may stand.

        Strictly farther, as in the original course check (an obstacle exactly at the radius touches).
        """
        return self.distances_m > safe_threshold(radius_m)

    def derived(self, key: Hashable, build: Callable[[DistanceGrid], Any]) -> Any:
        """`build(self)`, computed once per `key` and kept with this grid (the few most recent keys)."""
        if key not in self._cache:
            if len(self._cache) >= _CACHE_ENTRIES:
                self._cache.pop(next(iter(self._cache)))
            self._cache[key] = build(self)
        return self._cache[key]
