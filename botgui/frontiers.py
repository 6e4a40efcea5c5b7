"""Frontier cells of an occupancy grid, for display: free cells with an unknown 4-neighbour."""

from __future__ import annotations

import numpy as np

from mbot.grid import OccupancyGrid


def frontier_mask(cells: np.ndarray) -> np.ndarray:
    """Boolean mask of free cells (log-odds < 0) beside at least one unknown cell (0), 4-connected.

    Cells beyond the grid's edge count as not unknown: the border of the grid is no frontier by itself.
    """
    unknown = np.zeros((cells.shape[0] + 2, cells.shape[1] + 2), bool)
    unknown[1:-1, 1:-1] = cells == 0
    beside_unknown = unknown[:-2, 1:-1] | unknown[2:, 1:-1] | unknown[1:-1, :-2] | unknown[1:-1, 2:]
    return (cells < 0) & beside_unknown


def frontier_points(grid: OccupancyGrid) -> np.ndarray:
    """(n, 2) array of the x, y centres in metres of the grid's frontier cells."""
    rows, cols = np.nonzero(frontier_mask(grid.cells))
    mpc = grid.meters_per_cell
    return np.column_stack((grid.origin_x_m + (cols + 0.5) * mpc, grid.origin_y_m + (rows + 0.5) * mpc))
