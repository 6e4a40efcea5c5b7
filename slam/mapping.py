"""Occupancy-grid mapping: log-odds updates along Bresenham rays (SPEC section 3), growing the grid as needed."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.scan import MAX_RANGE_TOLERANCE_M, MIN_VALID_RANGE_M, RPLIDAR_MAX_RANGE_M
from slam import _field_kernels, _kernels
from slam.beams import Beams


SEED, PROBABILISTIC = "seed", "probabilistic"
MAP_RULES = (PROBABILISTIC, SEED)


@dataclass(frozen=True)
class MappingParams:
    """How scans become log-odds and how big the map is.

    `seed` (seed II.B.1): +`hit_odds` on the cell a beam ends in, -`miss_odds` on every cell it passes.
    `probabilistic`: an inverse sensor model in log-odds, `log_odds_per_nat` int8 units per nat: a return
    adds logit(`hit_probability`), a pass adds logit(`miss_probability`) (negative), except on occupied
    cells within `guard_m` before a return (the face itself, and the cells beside it that a grazing beam
    runs along: often-hit walls would end free otherwise; free and unknown cells there are cleared, or
    narrow passages would close), and every cell stays within `clamp_log_odds`, so a wall cleared often
    before still comes back after a few hits.

    Beams reading `max_range_m` (within `max_range_tolerance_m`: a lidar reports its maximum when nothing is in
    reach) or more clear free space up to their range, at most `max_range_m`, and mark no obstacle: the lidar
    saw nothing nearer. Beams without a return (range 0) are skipped: a dark or glassy
    surface returns nothing too, and clearing through it would erase a real obstacle.
    """

    rule: str = PROBABILISTIC
    hit_odds: int = 3                 # seed rule: added to the cell a beam ends in
    miss_odds: int = 1                # seed rule: taken from every cell a beam passes
    hit_probability: float = 0.7      # probabilistic rule: P(occupied) of the cell a return lands in ...
    miss_probability: float = 0.45    # ... and of a cell a beam passes
    log_odds_per_nat: float = 8.0     # int8 log-odds units per nat: 0.7 -> +7, 0.45 -> -2
    guard_m: float = 0.1              # passes this close to the return's cell leave occupied cells alone
    clamp_log_odds: tuple[int, int] = (-40, 120)
    min_range_m: float = MIN_VALID_RANGE_M
    max_range_m: float = RPLIDAR_MAX_RANGE_M
    max_range_tolerance_m: float = MAX_RANGE_TOLERANCE_M   # a reading this close to max_range_m is a no-return
    meters_per_cell: float = 0.05
    width_m: float = 10.0
    height_m: float = 10.0
    origin_x_m: float | None = None   # None: the map is centred on the start pose
    origin_y_m: float | None = None
    grow: bool = True                 # grow the map when a beam leaves it (else beams are clipped)
    grow_margin_m: float = 2.0        # extra room added beyond the beam that left the map ...
    grow_fraction: float = 0.5        # ... or this share of the map's side, if more: copies amortise
    max_side_m: float = 200.0         # the map never grows beyond this (beams are then clipped)
    hit_mean_window: int = 50         # each cell's mean return position averages about this many returns

    def __post_init__(self) -> None:
        if self.rule not in MAP_RULES:
            raise ValueError(f"map rule must be one of {', '.join(MAP_RULES)}, got '{self.rule}'")
        if not (0.5 < self.hit_probability < 1 and 0 < self.miss_probability < 0.5 and self.log_odds_per_nat > 0
                and self.guard_m >= 0):
            raise ValueError("need 0.5 < hit_probability < 1, 0 < miss_probability < 0.5, log_odds_per_nat > 0, "
                             "guard_m >= 0")
        lowest, highest = self.clamp_log_odds
        if not -128 <= lowest < 0 < highest <= 127:
            raise ValueError(f"clamp_log_odds must satisfy -128 <= low < 0 < high <= 127, got {self.clamp_log_odds}")
        if not (0 <= self.hit_odds <= 127 and 0 <= self.miss_odds <= 128):
            raise ValueError(f"odds must lie in 0..127 (hit) and 0..128 (miss), got {self.hit_odds}, {self.miss_odds}")
        if not 0 <= self.min_range_m < self.max_range_m:
            raise ValueError(f"need 0 <= min_range_m < max_range_m, got {self.min_range_m}, {self.max_range_m}")
        if not (self.meters_per_cell > 0 and self.width_m > 0 and self.height_m > 0):
            raise ValueError("map cell size and extent must be positive")
        if not 1 <= self.hit_mean_window <= 255:
            raise ValueError(f"hit_mean_window must lie in 1..255, got {self.hit_mean_window}")
        if self.grow_fraction < 0:
            raise ValueError(f"grow_fraction must be >= 0, got {self.grow_fraction}")

    def ray_update(self) -> tuple[int, int, float, int, int]:
        """(hit, miss, guard in metres, lowest, highest) for the ray kernel, by the rule."""
        if self.rule == SEED:
            return self.hit_odds, self.miss_odds, 0.0, -128, 127
        hit = round(self.log_odds_per_nat * math.log(self.hit_probability / (1 - self.hit_probability)))
        miss = round(self.log_odds_per_nat * math.log((1 - self.miss_probability) / self.miss_probability))
        return max(1, hit), max(1, miss), self.guard_m, *self.clamp_log_odds


class Mapper:
    """Owns the occupancy grid and integrates scans into it.

    Beside the log-odds it keeps, for each cell, where inside the cell its returns landed on average
    (`hit_offsets`, (h, w, 2) in cell units, 0.5 for a cell without returns): a wall face on a cell boundary
    fills the cells on both sides, and only these means still say where the face is.

    It also remembers which window of cells each recent update touched (`changed_since`), so that what is
    derived from the grid (the likelihood field) is refreshed there only: the cost of a scan then does not
    grow with the map.
    """

    _HISTORY = 64   # updates whose changed windows are remembered

    def __init__(self, params: MappingParams = MappingParams(), grid: OccupancyGrid | None = None) -> None:
        self.params = params
        self.grid: OccupancyGrid | None = None
        self.hit_offsets = np.zeros((0, 0, 2), np.float32)
        self.hit_counts = np.zeros((0, 0), np.uint8)
        self.version = 0          # increases with every change of the grid (the sensor model caches on it)
        self.times_grown = 0
        self.beams_clipped = 0    # beams whose end lay outside a map that could not grow
        # (version, changed window, (rows, cols) of the cells that took a return) of the recent updates
        self._changes: deque[tuple[int, tuple[int, int, int, int], tuple[np.ndarray, np.ndarray]]] = \
            deque(maxlen=self._HISTORY)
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
        self._changes.clear()   # a new grid: everything changed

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
        hit, miss, guard_m, lowest, highest = p.ray_update()
        self.beams_clipped += _kernels.trace_rays(
            grid.cells, self.hit_offsets, self.hit_counts, grid.origin_x_m, grid.origin_y_m, grid.meters_per_cell,
            starts, ends, beams.hits, hit, miss, p.hit_mean_window, guard_m / grid.meters_per_cell, lowest, highest)
        self.version += 1
        self._changes.append((self.version, self._window(np.vstack((starts, ends))), self._end_cells(ends, beams)))

    def _end_cells(self, ends: np.ndarray, beams: Beams) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) of the cells inside the grid where the beams with a return end: the only cells whose
        log-odds rose and whose mean return positions moved."""
        grid = self.grid
        assert grid is not None
        rows = np.empty(len(beams), np.int64)
        cols = np.empty_like(rows)
        count = _field_kernels.end_cells(np.ascontiguousarray(ends, np.float64), np.ascontiguousarray(beams.hits),
                                         grid.origin_x_m, grid.origin_y_m, grid.meters_per_cell, grid.height,
                                         grid.width, rows, cols)
        return rows[:count], cols[:count]

    def _window(self, points: np.ndarray) -> tuple[int, int, int, int]:
        """(row0, row1, col0, col1), ends excluded: the cells of the box around `points`, within the grid."""
        grid = self.grid
        assert grid is not None
        lo = np.floor((points.min(axis=0) - (grid.origin_x_m, grid.origin_y_m)) / grid.meters_per_cell)
        hi = np.floor((points.max(axis=0) - (grid.origin_x_m, grid.origin_y_m)) / grid.meters_per_cell) + 1
        col0, row0 = (int(v) for v in np.clip(lo, 0, (grid.width, grid.height)))
        col1, row1 = (int(v) for v in np.clip(hi, 0, (grid.width, grid.height)))
        return row0, max(row0, row1), col0, max(col0, col1)

    def _changes_after(self, version: int) -> list | None:
        """The remembered updates after `version` of the same grid; None when not all are remembered."""
        later = [change for change in self._changes if change[0] > version]
        if version != self.version and (not self._changes or self._changes[0][0] > version + 1
                                        or len(later) != self.version - version):
            return None
        return later

    def changed_since(self, version: int) -> tuple[int, int, int, int] | None:
        """The window (row0, row1, col0, col1, ends excluded) holding every cell changed after `version` of the
        same grid; None when that is not known (too long ago, or the grid was replaced or grown since)."""
        later = self._changes_after(version)
        if later is None:
            return None
        if not later:
            return 0, 0, 0, 0
        windows = [window for _v, window, _cells in later]
        return (min(w[0] for w in windows), max(w[1] for w in windows), min(w[2] for w in windows),
                max(w[3] for w in windows))

    def hit_cells_since(self, version: int) -> tuple[np.ndarray, np.ndarray] | None:
        """(rows, cols) int64 of the cells that took a return after `version` of the same grid (a cell may come
        more than once): of the changed cells, the only ones whose log-odds rose or whose mean return
        position (`hit_offsets`, `hit_counts`) moved; every other changed cell only lost log-odds. None when
        not known, as for `changed_since`."""
        later = self._changes_after(version)
        if later is None:
            return None
        if not later:
            return np.empty(0, np.int64), np.empty(0, np.int64)
        return (np.concatenate([rows for _v, _w, (rows, _cols) in later]),
                np.concatenate([cols for _v, _w, (_rows, cols) in later]))

    def often_hit_free_share(self, min_hits: int = 20) -> tuple[float, int]:
        """(share, count) of the cells hit at least `min_hits` times whose log-odds end <= 0 (NaN share
        without such cells): walls that passing beams wore away. Needs min_hits <= hit_mean_window, the
        most each cell's count goes to."""
        if not 1 <= min_hits <= self.params.hit_mean_window:
            raise ValueError(f"min_hits must lie in 1..hit_mean_window={self.params.hit_mean_window}, got {min_hits}")
        if self.grid is None:
            return float("nan"), 0
        often = self.hit_counts >= min_hits
        count = int(often.sum())
        if count == 0:
            return float("nan"), 0
        return float((self.grid.cells[often] <= 0).sum()) / count, count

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
        p = self.params
        max_cells = int(p.max_side_m / mpc)
        # what the points need, plus the margin or a share of the side (geometric growth: a map that keeps
        # growing is copied O(log size) times, not once per few metres), within the largest map allowed
        need_left = math.ceil((x0 - lo[0]) / mpc) if lo[0] < x0 else 0
        need_bottom = math.ceil((y0 - lo[1]) / mpc) if lo[1] < y0 else 0
        over_right, over_top = hi[0] - (x0 + grid.width_m), hi[1] - (y0 + grid.height_m)
        need_right = math.floor(over_right / mpc) + 1 if over_right >= 0 else 0
        need_top = math.floor(over_top / mpc) + 1 if over_top >= 0 else 0
        if grid.width + need_left + need_right > max_cells or grid.height + need_bottom + need_top > max_cells:
            return grid  # too big: the kernel clips what lies outside and counts it
        extra_x = max(math.ceil(p.grow_margin_m / mpc), math.ceil(p.grow_fraction * grid.width))
        extra_y = max(math.ceil(p.grow_margin_m / mpc), math.ceil(p.grow_fraction * grid.height))
        add_left, add_right = _room(need_left, need_right, extra_x, max_cells - grid.width)
        add_bottom, add_top = _room(need_bottom, need_top, extra_y, max_cells - grid.height)
        width = grid.width + add_left + add_right
        height = grid.height + add_bottom + add_top
        cells = np.zeros((height, width), np.int8)
        cells[add_bottom:add_bottom + grid.height, add_left:add_left + grid.width] = grid.cells
        self._set_grid(OccupancyGrid(cells, x0 - add_left * mpc, y0 - add_bottom * mpc, mpc), add_bottom, add_left)
        self.times_grown += 1
        assert self.grid is not None
        return self.grid


def _room(need_low: int, need_high: int, extra: int, spare: int) -> tuple[int, int]:
    """Cells to add below and above along one axis: each side that needs cells gets them plus `extra`, the
    extra shrunk so that all fits within `spare` cells (what is needed fits: the caller checked)."""
    sides = (need_low > 0) + (need_high > 0)
    if sides == 0:
        return 0, 0
    extra = max(0, min(extra, (spare - need_low - need_high) // sides))
    return need_low + (extra if need_low else 0), need_high + (extra if need_high else 0)
