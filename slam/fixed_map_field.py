"""A likelihood field for a map that never changes, measured to the occupied cells' areas on a finer grid."""

from __future__ import annotations

import math

import numpy as np

from mbot.grid import OccupancyGrid
from mbot.grid_distance import distance_transform
from slam import _global_kernels
from slam.beams import Beams
from slam.sensor_model import SensorModelParams, subsample


class FixedMapField:
    """Gaussian likelihood of each beam end's distance to the nearest occupied cell, as an area.

    `slam.sensor_model.LikelihoodField` measures to obstacle points, which on a map read from a file are
    the cell centres: a beam ending on a wall face, half a cell in front of the centres, is scored as a
    misfit, and a place whose corridors are a cell narrower than the true one fits a scan better than the
    true place does. Over many scans that bias can carry global localization to the wrong one of two
    similar places. This field is for the fixed map of localization-only SLAM: built once, on cells of at
    most `cell_m` (the map's cells subdivided, while the table stays under `max_cells`), with the exact
    distance from each fine cell to the nearest fine cell of an occupied map cell, so a beam on a face
    scores as a hit. `log_weights` ignores the map its caller passes along: it scores on its own.
    """

    def __init__(self, grid: OccupancyGrid, params: SensorModelParams = SensorModelParams(),
                 cell_m: float = 0.01, max_cells: int = 16_000_000) -> None:
        if not (cell_m > 0 and max_cells >= grid.cells.size):
            raise ValueError("cell_m must be positive and max_cells at least the map's cell count")
        self.params = params
        split = max(1, math.ceil(grid.meters_per_cell / cell_m - 1e-9))
        while split > 1 and grid.cells.size * split * split > max_cells:
            split -= 1
        self.split = split
        self.cell_m = grid.meters_per_cell / split
        self.origin_x_m, self.origin_y_m = grid.origin_x_m, grid.origin_y_m
        obstacle = np.repeat(np.repeat(grid.cells > params.occupied_above_log_odds, split, 0), split, 1)
        # centre-to-centre distances on the fine grid, less half a fine cell: distance to the cells' area
        distance = np.maximum(distance_transform(obstacle, self.cell_m) - 0.5 * self.cell_m, 0.0)
        self.table = self.log_likelihood(np.minimum(distance, params.max_distance_m)).astype(np.float32)

    def log_likelihood(self, distance_m: np.ndarray | float) -> np.ndarray:
        """log(z_hit * exp(-d^2 / (2 sigma^2)) + z_rand) of a beam end `distance_m` from an obstacle."""
        p = self.params
        return np.log(p.z_hit * np.exp(-np.square(distance_m) / (2 * p.sigma_hit_m ** 2)) + p.z_rand)

    def far_log_likelihood(self) -> float:
        return float(self.log_likelihood(self.params.max_distance_m))

    def log_weights(self, poses: np.ndarray, beams: Beams, *unused_map) -> np.ndarray:
        """(n,) log-weights of particles `poses` ((n, 3) float64) for `beams` on the fixed map."""
        if poses.dtype != np.float64 or poses.ndim != 2 or poses.shape[1] != 3:
            raise ValueError(f"poses must be (n, 3) float64, got {poses.dtype} {poses.shape}")
        ends = np.ascontiguousarray(beams.ends[subsample(beams, self.params.max_beams)] / self.cell_m, np.float64)
        scores = np.empty(poses.shape[0], np.float64)
        _global_kernels.score_fine_table(poses, ends, self.table, self.origin_x_m, self.origin_y_m, self.cell_m,
                                         self.far_log_likelihood(), scores)
        return scores * self.params.log_weight_per_score_field
