"""Occupancy grid of int8 log-odds cells (SPEC section 3): > 0 occupied, < 0 free, 0 unknown."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LOG_ODDS_MIN = -128
LOG_ODDS_MAX = 127
# Cell sizes a map read from outside may have: finer or coarser is a corrupt header (a viewer or planner
# given cells of no size, or the size of a town, would work for hours on it).
MIN_METERS_PER_CELL = 1e-3
MAX_METERS_PER_CELL = 10.0


@dataclass
class OccupancyGrid:
    """A grid of log-odds cells, row-major with row = y index.

    Cell (i, j) (column i, row j) covers x in [origin_x_m + i*meters_per_cell, ... + meters_per_cell)
    and likewise in y.
    """

    cells: np.ndarray  # int8, shape (height, width)
    origin_x_m: float
    origin_y_m: float
    meters_per_cell: float

    def __post_init__(self) -> None:
        if self.cells.dtype != np.int8 or self.cells.ndim != 2:
            raise ValueError(f"cells must be a 2-D int8 array, got {self.cells.dtype} with shape {self.cells.shape}")
        if not (np.isfinite(self.meters_per_cell) and self.meters_per_cell > 0):
            raise ValueError(f"meters_per_cell must be positive, got {self.meters_per_cell}")
        if not (np.isfinite(self.origin_x_m) and np.isfinite(self.origin_y_m)):
            raise ValueError(f"origin must be finite, got ({self.origin_x_m}, {self.origin_y_m})")

    @classmethod
    def unknown(cls, width: int, height: int, meters_per_cell: float,
                origin_x_m: float | None = None, origin_y_m: float | None = None) -> OccupancyGrid:
        """An all-unknown grid; the origin defaults to centring the grid on (0, 0)."""
        ox = -width * meters_per_cell / 2 if origin_x_m is None else origin_x_m
        oy = -height * meters_per_cell / 2 if origin_y_m is None else origin_y_m
        return cls(np.zeros((height, width), np.int8), float(ox), float(oy), float(meters_per_cell))

    @property
    def width(self) -> int:
        return self.cells.shape[1]

    @property
    def height(self) -> int:
        return self.cells.shape[0]

    @property
    def width_m(self) -> float:
        return self.width * self.meters_per_cell

    @property
    def height_m(self) -> float:
        return self.height * self.meters_per_cell

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int]:
        """The (column, row) of the cell containing a point; may lie outside the grid."""
        return (int(np.floor((x_m - self.origin_x_m) / self.meters_per_cell)),
                int(np.floor((y_m - self.origin_y_m) / self.meters_per_cell)))

    def cell_center(self, i: int, j: int) -> tuple[float, float]:
        """The centre in metres of cell (column i, row j)."""
        return (self.origin_x_m + (i + 0.5) * self.meters_per_cell,
                self.origin_y_m + (j + 0.5) * self.meters_per_cell)

    def contains_cell(self, i: int, j: int) -> bool:
        return 0 <= i < self.width and 0 <= j < self.height

    def contains_point(self, x_m: float, y_m: float) -> bool:
        return self.contains_cell(*self.cell_of(x_m, y_m))

    def occupied(self) -> np.ndarray:
        """Boolean mask of cells with log-odds > 0."""
        return self.cells > 0

    def free(self) -> np.ndarray:
        """Boolean mask of cells with log-odds < 0."""
        return self.cells < 0

    def known(self) -> np.ndarray:
        """Boolean mask of cells with log-odds != 0."""
        return self.cells != 0

    def copy(self) -> OccupancyGrid:
        return OccupancyGrid(self.cells.copy(), self.origin_x_m, self.origin_y_m, self.meters_per_cell)

    def same_geometry(self, other: OccupancyGrid) -> bool:
        return (self.cells.shape == other.cells.shape and self.origin_x_m == other.origin_x_m
                and self.origin_y_m == other.origin_y_m and self.meters_per_cell == other.meters_per_cell)

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, OccupancyGrid) and self.same_geometry(other)
                and bool(np.array_equal(self.cells, other.cells)))
