"""Occupancy-grid mapping: log-odds updates along Bresenham rays (SPEC section 3), growing the grid as needed."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.scan import MAX_RANGE_TOLERANCE_M, MIN_VALID_RANGE_M, RPLIDAR_MAX_RANGE_M
from slam import _kernels
from slam.beams import Beams


@dataclass(frozen=True)
class MappingParams:
    """How scans become log-odds (seed II.B.1) and how big the map is.

    Beams reading `max_range_m` (within `max_range_tolerance_m`: a lidar reports its maximum when nothing is in
    reach) or more clear free space up to their range, at most `max_range_m`, and mark no obstacle: the lidar
    saw nothing nearer. Beams without a return (range 0) are skipped: a dark or glassy
    surface returns nothing too, and clearing through it would erase a real obstacle.
    """

    hit_odds: int = 3                 # added to the cell a beam ends in
    miss_odds: int = 1                # taken from every cell a beam passes
    min_range_m: float = MIN_VALID_RANGE_M
    max_range_m: float = RPLIDAR_MAX_RANGE_M
    max_range_tolerance_m: float = MAX_RANGE_TOLERANCE_M   # a reading this close to max_range_m is a no-return
    meters_per_cell: float = 0.05
    width_m: float = 10.0
    height_m: float = 10.0
    origin_x_m: float | None = None   # None: the map is centred on the start pose
    origin_y_m: float | None = None
    grow: bool = True                 # grow the map when a beam leaves it (else beams are clipped)
    grow_margin_m: float = 2.0        # extra room added beyond the beam that left the map
    max_side_m: float = 200.0         # the map never grows beyond this (beams are then clipped)
    hit_mean_window: int = 50         # each cell's mean return position averages about this many returns

    def __post_init__(self) -> None:
        if not (0 <= self.hit_odds <= 127 and 0 <= self.miss_odds <= 128):
            raise ValueError(f"odds must lie in 0..127 (hit) and 0..128 (miss), got {self.hit_odds}, {self.miss_odds}")
        if not 0 <= self.min_range_m < self.max_range_m:
            raise ValueError(f"need 0 <= min_range_m < max_range_m, got {self.min_range_m}, {self.max_range_m}")
        if not (self.meters_per_cell > 0 and self.width_m > 0 and self.height_m > 0):
            raise ValueError("map cell size and extent must be positive")
        if not 1 <= self.hit_mean_window <= 255:
            raise ValueError(f"hit_mean_window must lie in 1..255, got {self.hit_mean_window}")


class Mapper:
    """Owns the occupancy grid and integrates scans into it.

    Beside the log-odds it keeps, for each cell, where inside the cell its returns landed on average
    (`hit_offsets`, (h, w, 2) in cell units, 0.5 for a cell without returns): a wall face on a cell boundary
    fills the cells on both sides, and only these means still say where the face is.
    """

    def __init__(self, params: MappingParams = MappingParams(), grid: OccupancyGrid | None = None) -> None:
        self.params = params
        self.grid: OccupancyGrid | None = None
        self.hit_offsets = np.zeros((0, 0, 2), np.float32)
        self.hit_counts = np.zeros((0, 0), np.uint8)
        self.version = 0          # increases with every change of the grid (the sensor model caches on it)
        self.times_grown = 0
        self.beams_clipped = 0    # beams whose end lay outside a map that could not grow
        if grid is not None:
            self._set_grid(grid)

    def _set_grid(self, grid: OccupancyGrid, row0: int = 0, col0: int = 0) -> None:
        """Take `grid`; the previous grid's cells (and their return means) sit at (row0, col0) inside it."""
        offsets = np.full(grid.cells.shape + (2,), 0.5, np.float32)
        counts = np.zeros(grid.cells.shape, np.uint8)
        h, w = self.hit_counts.shape
        offsets[row0:row0 + h, col0:col0 + w] = self.hit_offsets
        counts[row0:row0 + h, col0:col0 + w] = self.hit_counts
        self.grid, self.hit_offsets, self.hit_counts = grid, offsets, counts
        self.version += 1

    def ensure_grid(self, start: Pose) -> OccupancyGrid:
        """The grid, created around `start` (or at the configured origin) the first time."""
        if self.grid is None:
            p = self.params
            width = max(1, round(p.width_m / p.meters_per_cell))
            height = max(1, round(p.height_m / p.meters_per_cell))
            ox = start.x - width * p.meters_per_cell / 2 if p.origin_x_m is None else p.origin_x_m
            oy = start.y - height * p.meters_per_cell / 2 if p.origin_y_m is None else p.origin_y_m
            self._set_grid(OccupancyGrid.unknown(width, height, p.meters_per_cell, ox, oy))
        assert self.grid is not None
        return self.grid

    def update(self, beams: Beams, pose: Pose) -> None:
        """Integrate one scan seen from `pose` (the robot at the scan's reference time)."""
        grid = self.ensure_grid(pose)
        if len(beams) == 0:
            return
        starts, ends = beams.transformed(pose)
        if self.params.grow:
            grid = self._grow_to_cover(np.vstack((starts, ends)))
        p = self.params
        self.beams_clipped += _kernels.trace_rays(
            grid.cells, self.hit_offsets, self.hit_counts, grid.origin_x_m, grid.origin_y_m, grid.meters_per_cell,
            starts, ends, beams.hits, p.hit_odds, p.miss_odds, p.hit_mean_window)
        self.version += 1

    def _grow_to_cover(self, points: np.ndarray) -> OccupancyGrid:
        """Enlarge the grid (whole cells, keeping every cell where it is) so that it holds all `points`."""
        grid = self.grid
        assert grid is not None
        mpc = grid.meters_per_cell
        lo = points.min(axis=0)
        hi = points.max(axis=0)
        x0, y0 = grid.origin_x_m, grid.origin_y_m
        if lo[0] >= x0 and lo[1] >= y0 and hi[0] < x0 + grid.width_m and hi[1] < y0 + grid.height_m:
            return grid
        margin = self.params.grow_margin_m
        add_left = max(0, math.ceil((x0 - lo[0] + margin) / mpc)) if lo[0] < x0 else 0
        add_bottom = max(0, math.ceil((y0 - lo[1] + margin) / mpc)) if lo[1] < y0 else 0
        over_right = hi[0] - (x0 + grid.width_m)
        over_top = hi[1] - (y0 + grid.height_m)
        add_right = math.ceil((over_right + margin) / mpc) if over_right >= 0 else 0
        add_top = math.ceil((over_top + margin) / mpc) if over_top >= 0 else 0
        width = grid.width + add_left + add_right
        height = grid.height + add_bottom + add_top
        max_cells = self.params.max_side_m / mpc
        if width > max_cells or height > max_cells:
            return grid  # too big: the kernel clips what lies outside and counts it
        cells = np.zeros((height, width), np.int8)
        cells[add_bottom:add_bottom + grid.height, add_left:add_left + grid.width] = grid.cells
        self._set_grid(OccupancyGrid(cells, x0 - add_left * mpc, y0 - add_bottom * mpc, mpc), add_bottom, add_left)
        self.times_grown += 1
        assert self.grid is not None
        return self.grid
