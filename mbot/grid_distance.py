"""Exact Euclidean distances on a grid to its nearest obstacle cell, and which cell that is (planner and SLAM).

    from mbot.grid_distance import distance_transform, nearest_obstacles, update_nearest_obstacles
    distance_transform(obstacle, 0.05)        # (h, w) float64 metres, centre to centre; inf without obstacles
    squared, col, row = nearest_obstacles(obstacle)   # cells^2 and the nearest obstacle's column and row
    update_nearest_obstacles(new, rows, cols, squared, col, row, radius_cells)   # after cells flipped

`obstacle` is a (h, w) bool array; an obstacle cell is at distance 0 from itself.
"""

from __future__ import annotations

import numpy as np

from mbot import grid_kernels

NO_OBSTACLE_SQ = np.inf  # what `nearest_obstacles` gives where there is no obstacle (grid_kernels.NO_OBSTACLE_SQ)


def _checked(obstacle: np.ndarray) -> np.ndarray:
    obstacle = np.asarray(obstacle)
    if obstacle.ndim != 2 or obstacle.dtype != np.bool_:
        raise ValueError(f"obstacle must be a 2-D bool array, got {obstacle.dtype} with shape {obstacle.shape}")
    return np.ascontiguousarray(obstacle)


def nearest_obstacles(obstacle: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(squared distance in cells^2 float64, column int32, row int32) of each cell's nearest obstacle;
    inf and -1 where the grid has no obstacle at all."""
    return grid_kernels.feature_transform(_checked(obstacle))


def distance_transform(obstacle: np.ndarray, meters_per_cell: float = 1.0) -> np.ndarray:
    """Exact Euclidean distance (float64, in the units of `meters_per_cell`) to the nearest True cell."""
    if not (np.isfinite(meters_per_cell) and meters_per_cell > 0):
        raise ValueError(f"meters_per_cell must be positive, got {meters_per_cell}")
    squared, _, _ = nearest_obstacles(obstacle)
    return grid_kernels.scaled_roots(squared, float(meters_per_cell))


def update_nearest_obstacles(new: np.ndarray, changed_rows: np.ndarray, changed_cols: np.ndarray,
                             squared: np.ndarray, near_col: np.ndarray, near_row: np.ndarray,
                             radius_cells: float) -> None:
    """Update (in place) the `nearest_obstacles` arrays of an earlier grid for the grid `new`, whose cells
    (changed_rows[k], changed_cols[k]) flipped since. Exact for every cell whose nearest obstacle is within
    `radius_cells`; every other cell is left above radius_cells^2 (maybe inf), meaning "farther"."""
    new = _checked(new)
    if not (squared.shape == near_col.shape == near_row.shape == new.shape and squared.dtype == np.float64
            and near_col.dtype == near_row.dtype == np.int32):
        raise ValueError("the transform must be float64, int32, int32 arrays of the grid's shape")
    if changed_rows.shape != changed_cols.shape or changed_rows.ndim != 1:
        raise ValueError("changed rows and columns must be 1-D arrays of one length")
    grid_kernels.update_feature_transform(new, np.ascontiguousarray(changed_rows, np.int64),
                                          np.ascontiguousarray(changed_cols, np.int64),
                                          squared, near_col, near_row, float(radius_cells))
