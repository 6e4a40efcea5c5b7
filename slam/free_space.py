"""Where on a map the robot could stand, and poses drawn uniformly from there (global localization's prior)."""

from __future__ import annotations

import numpy as np

from mbot.grid import OccupancyGrid
from mbot.grid_distance import distance_transform


class FreeSpace:
    """The cells of `grid` that are free (log-odds < 0) and whose centre lies at least `min_clearance_m`
    from the centre of every cell that is not free (occupied or unknown, so the fringe of an unexplored
    region counts as a wall too).

    The clearance is measured centre to centre: a robot of radius r touching a wall face has its centre
    about r + half a cell from the wall cell's centre, so a clearance a little below the robot's radius
    keeps every pose the robot can really be in.
    """

    def __init__(self, grid: OccupancyGrid, min_clearance_m: float) -> None:
        if not min_clearance_m >= 0:
            raise ValueError(f"min_clearance_m must be >= 0, got {min_clearance_m}")
        self.grid = grid
        self.min_clearance_m = float(min_clearance_m)
        free = grid.cells < 0
        clearance = distance_transform(~free, grid.meters_per_cell)
        self.mask = free & (clearance >= self.min_clearance_m)
        self.indices = np.flatnonzero(self.mask)   # flat (row-major) indices of the standable cells

    def __len__(self) -> int:
        return int(self.indices.shape[0])

    @property
    def area_m2(self) -> float:
        return len(self) * self.grid.meters_per_cell ** 2

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 3) poses uniform over the standable area (a uniform cell, a uniform point in it) with uniform
        headings in [-pi, pi); raises ValueError when the map has no standable cell."""
        if len(self) == 0:
            raise ValueError(f"the map has no free cell {self.min_clearance_m:.2f} m or more from walls and "
                             f"unknown space: nowhere to spread particles")
        if n < 0:
            raise ValueError(f"cannot draw {n} poses")
        g = self.grid
        cells = self.indices[rng.integers(0, len(self), n)]
        rows, cols = np.divmod(cells, g.width)
        out = np.empty((n, 3), np.float64)
        out[:, 0] = g.origin_x_m + (cols + rng.random(n)) * g.meters_per_cell
        out[:, 1] = g.origin_y_m + (rows + rng.random(n)) * g.meters_per_cell
        out[:, 2] = rng.uniform(-np.pi, np.pi, n)
        return out
