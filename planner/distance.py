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

For a stream of maps of one geometry (SLAM's), a `DistanceTracker` computes the distances again only around
the cells that changed; its distances are capped at `max_distance_m` (exact below), and equal
`DistanceGrid.from_grid(grid, unknown_is_obstacle, max_distance_m)`.

    tracker = DistanceTracker(unknown_is_obstacle=True, max_distance_m=1.0)
    distances = tracker.grid_for(grid)                    # a DistanceGrid, for each new map in turn
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable
from typing import Any

import numpy as np

from mbot.grid import OccupancyGrid
from mbot.grid_distance import nearest_obstacles
from planner import _kernels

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


def capped_distances(squared_cells: np.ndarray, meters_per_cell: float, max_distance_m: float) -> np.ndarray:
    """min(sqrt(squared_cells) * meters_per_cell, max_distance_m): metres from squared cell distances."""
    out = np.empty(squared_cells.shape, np.float64)
    _kernels.capped_roots(squared_cells, float(meters_per_cell), float(max_distance_m), out)
    return out


class DistanceGrid:
    """Distances in metres from each cell of `grid` to its nearest obstacle (at most `max_distance_m`), plus
    a cache for planners."""

    def __init__(self, grid: OccupancyGrid, distances_m: np.ndarray, unknown_is_obstacle: bool,
                 max_distance_m: float = math.inf) -> None:
        if distances_m.shape != grid.cells.shape or distances_m.dtype != np.float64:
            raise ValueError(f"distances must be float64 of shape {grid.cells.shape}, "
                             f"got {distances_m.dtype} {distances_m.shape}")
        self.grid = grid
        self.distances_m = distances_m
        self.unknown_is_obstacle = unknown_is_obstacle
        self.max_distance_m = max_distance_m
        self._cache: dict[Hashable, Any] = {}

    @classmethod
    def from_grid(cls, grid: OccupancyGrid, unknown_is_obstacle: bool = True,
                  max_distance_m: float = math.inf) -> DistanceGrid:
        """Distances computed afresh; capped at `max_distance_m` (inf: exact everywhere)."""
        squared, _, _ = nearest_obstacles(obstacle_mask(grid.cells, unknown_is_obstacle))
        return cls(grid, capped_distances(squared, grid.meters_per_cell, max_distance_m), unknown_is_obstacle,
                   max_distance_m)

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


class DistanceTracker:
    """Distance grids for a stream of maps of one geometry, each updated from the last where the obstacles
    changed. Distances are capped at `max_distance_m`, which keeps the update local: a change cannot move
    a capped distance farther than that away, and every obstacle a recomputed cell can be that near lies
    in a window `max_distance_m` wider still. The grid is cut in tiles of `tile_cells`; neighbouring tiles
    with changes are grouped, and each group's box is computed afresh (exact Felzenszwalb-Huttenlocher on
    the window). A new geometry, or windows over more than `max_window_share` of the grid, start afresh."""

    def __init__(self, unknown_is_obstacle: bool = True, max_distance_m: float = 1.0, tile_cells: int = 32,
                 max_window_share: float = 0.5) -> None:
        if not (math.isfinite(max_distance_m) and max_distance_m > 0 and tile_cells >= 1
                and 0 <= max_window_share <= 1):
            raise ValueError(f"need a finite max_distance_m > 0, tile_cells >= 1 and a share in [0, 1], got "
                             f"{max_distance_m}, {tile_cells}, {max_window_share}")
        self.unknown_is_obstacle = unknown_is_obstacle
        self.max_distance_m = max_distance_m
        self.tile_cells = tile_cells
        self.max_window_share = max_window_share
        self._last: DistanceGrid | None = None
        self._obstacle: np.ndarray | None = None
        self.updates = 0      # grids made by updating the last one
        self.fresh = 0        # grids computed afresh

    def grid_for(self, grid: OccupancyGrid) -> DistanceGrid:
        """The DistanceGrid of `grid` (equal to `DistanceGrid.from_grid` with this tracker's settings)."""
        last, reach = self._last, math.ceil(self.max_distance_m / grid.meters_per_cell)
        boxes = None
        if last is not None and last.grid.same_geometry(grid) and self._obstacle is not None:
            # one pass over the map: the obstacle mask brought up to date in place, and the tiles where it changed
            tile = self.tile_cells
            dirty = np.zeros((-(-grid.height // tile), -(-grid.width // tile)), np.bool_)
            _kernels.update_obstacle_tiles(grid.cells, self.unknown_is_obstacle, self._obstacle, tile, dirty)
            boxes = self._changed_boxes(dirty, reach, grid.cells.shape)
            if sum((y1 - y0) * (x1 - x0) for y0, y1, x0, x1 in boxes) > self.max_window_share * grid.cells.size:
                boxes = None
        if boxes is None or last is None:
            result = DistanceGrid.from_grid(grid, self.unknown_is_obstacle, self.max_distance_m)
            self._obstacle = obstacle_mask(grid.cells, self.unknown_is_obstacle)
            self.fresh += 1
        else:
            distances = last.distances_m.copy() if boxes else last.distances_m
            for y0, y1, x0, x1 in boxes:
                self._recompute(self._obstacle, distances, (y0, y1, x0, x1), reach, grid.meters_per_cell)
            result = DistanceGrid(grid, distances, self.unknown_is_obstacle, self.max_distance_m)
            self.updates += 1
        self._last = result
        return result

    def _changed_boxes(self, dirty: np.ndarray, reach: int, shape: tuple[int, int]) -> list[tuple[int, int, int, int]]:
        """Boxes (row0, row1, col0, col1) of cells to compute again: each group of `dirty` tiles (tiles
        within 2 * `reach` cells joined), its tiles' extent grown by `reach` cells, clipped to the grid."""
        h, w = shape
        t = self.tile_cells
        join = -(-2 * reach // t)
        bounds = np.empty((dirty.size, 4), np.int64)
        boxes = []
        for r0, r1, c0, c1 in bounds[:_kernels.tile_group_bounds(dirty, join, bounds)].tolist():
            y0, y1 = r0 * t - reach, (r1 + 1) * t + reach
            x0, x1 = c0 * t - reach, (c1 + 1) * t + reach
            boxes.append((max(y0, 0), min(y1, h), max(x0, 0), min(x1, w)))
        return boxes

    def _recompute(self, obstacle: np.ndarray, distances: np.ndarray, box: tuple[int, int, int, int], reach: int,
                   meters_per_cell: float) -> None:
        """distances[box] afresh, from the obstacles of the box grown by `reach` cells (all that can be near)."""
        h, w = obstacle.shape
        y0, y1, x0, x1 = box
        wy0, wy1, wx0, wx1 = max(y0 - reach, 0), min(y1 + reach, h), max(x0 - reach, 0), min(x1 + reach, w)
        squared, _, _ = nearest_obstacles(np.ascontiguousarray(obstacle[wy0:wy1, wx0:wx1]))
        inner = squared[y0 - wy0:y1 - wy0, x0 - wx0:x1 - wx0]
        _kernels.capped_roots(inner, float(meters_per_cell), float(self.max_distance_m), distances[y0:y1, x0:x1])
