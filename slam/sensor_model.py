"""Sensor models: how well a scan fits the map from each particle, as log-weights."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from mbot.grid_distance import nearest_obstacles, update_nearest_obstacles
from slam import _field_kernels, _kernels
from slam.beams import Beams
from slam.mapping import Mapper

SIMPLIFIED = "simplified"
LIKELIHOOD_FIELD = "likelihood_field"
MODELS = (LIKELIHOOD_FIELD, SIMPLIFIED)


@dataclass(frozen=True)
class SensorModelParams:
    """Which model scores the scans and its constants.

    `likelihood_field`: each beam end scores log(z_hit * N(d; 0, sigma_hit) + z_rand) unnormalised, d its
    distance to the nearest obstacle point (capped at max_distance_m; see `LikelihoodField`). `simplified` (seed II.B.2.b): a beam ending in an occupied cell scores its
    log-odds, else `neighbour_fraction` of the better of the cells just before and after the end.
    A particle's log-weight is the sum over beams times `log_weight_per_score_*`: beams are not
    independent, so a full weight of 1 per nat would make the filter overconfident.
    """

    model: str = LIKELIHOOD_FIELD
    max_beams: int = 120                     # beams scored per particle, spread evenly over the scan
    # 3 cm: about a real RPLidar A1's range noise at 3 m (1 %); the quieter simulated lidar measures a little
    # better still with 2 cm (docs/BENCHMARKS.md), 5 cm a little worse
    sigma_hit_m: float = 0.03
    z_hit: float = 0.9
    z_rand: float = 0.1
    max_distance_m: float = 0.3
    occupied_above_log_odds: int = 0         # a cell is an obstacle when its log-odds exceeds this
    merge_radius_cells: float = 0.75         # neighbouring returns this close count as one surface
    log_weight_per_score_field: float = 1.0
    # a particle whose log-weight can no longer come within this of the best one's is scored no further
    # (its weight is below e^-30 of the best's: it is never resampled and moves no estimate)
    negligible_log_weight: float = 30.0
    neighbour_fraction: float = 1.0 / 3.0
    log_weight_per_score_simplified: float = 0.02

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"sensor model must be one of {', '.join(MODELS)}, got '{self.model}'")
        if self.max_beams < 1:
            raise ValueError(f"max_beams must be at least 1, got {self.max_beams}")
        if not (self.sigma_hit_m > 0 and self.z_hit >= 0 and self.z_rand > 0 and self.max_distance_m > 0):
            raise ValueError("likelihood field needs sigma_hit_m > 0, z_hit >= 0, z_rand > 0, max_distance_m > 0")
        if not (self.negligible_log_weight > 0 and self.log_weight_per_score_field > 0):
            raise ValueError("negligible_log_weight and log_weight_per_score_field must be positive")


class SensorModel(Protocol):
    def log_weights(self, poses: np.ndarray, beams: Beams, world_map: Mapper) -> np.ndarray:
        """(n,) log-weights of particles `poses` ((n, 3) float64) for `beams` on the mapper's grid."""


def subsample(beams: Beams, max_beams: int) -> np.ndarray:
    """Indices of at most `max_beams` beams with a return, spread evenly over the scan."""
    picked = np.empty(max_beams, np.int64)
    return picked[:_kernels.spread_picks(np.ascontiguousarray(beams.hits, np.bool_), max_beams, picked)]


def _check_poses(poses: np.ndarray) -> None:
    if poses.dtype != np.float64 or poses.ndim != 2 or poses.shape[1] != 3:
        raise ValueError(f"poses must be (n, 3) float64, got {poses.dtype} {poses.shape}")


class LikelihoodField:
    """Gaussian likelihood of each beam end's distance to the nearest obstacle point.

    Obstacle points are the occupied cells' mean return positions (cell centres on a map read from a file),
    so the field keeps sub-cell detail; per map change an exact feature transform finds, for every cell,
    the nearest one (updated only around the cells that changed: those that flipped or took a return), and
    each beam then scores its own exact distance to it.
    """

    _PER_CELL_SQ = 64         # resolution of the score table: 1/64 cell^2 of squared distance
    _TILE_CELLS = 8           # a refresh redoes the tiles (this many cells a side) near the cells that changed

    def __init__(self, params: SensorModelParams = SensorModelParams()) -> None:
        self.params = params
        self._key: tuple | None = None                # (map version, grid id) the arrays below belong to
        self._obstacle: np.ndarray | None = None      # the obstacle mask the transform belongs to
        self._tile_obstacles: np.ndarray | None = None  # (tiles_h, tiles_w) int32: obstacle cells per tile
        self._transform: tuple | None = None          # (squared distance, column, row) of the nearest obstacle
        self._surface: np.ndarray | None = None       # (h, w, 2) obstacle point of each obstacle cell
        self._points: np.ndarray | None = None        # (h, w, 2) the nearest obstacle point of each cell
        self._table: np.ndarray | None = None
        self._table_cell_m: float | None = None

    def nearest_points(self, world_map: Mapper) -> np.ndarray:
        """(h, w, 2) float32: per cell, the nearest obstacle point in cell units (NaN beyond max distance).

        Refreshed where the map changed since the last call (`Mapper.changed_since`, `Mapper.hit_cells_since`):
        around the cells whose obstacle state flipped or that took a return, by the reach of the field; from
        scratch on a new or grown grid.
        """
        grid = world_map.grid
        assert grid is not None
        key = (world_map.version, id(grid))
        if self._key == key and self._points is not None:
            return self._points
        window = hit_cells = None
        if self._key is not None and self._key[1] == id(grid) and self._points is not None \
                and self._points.shape[:2] == grid.cells.shape:
            window = world_map.changed_since(self._key[0])
            hit_cells = world_map.hit_cells_since(self._key[0])
        if window is None or hit_cells is None or not self._refresh(world_map, window, hit_cells):
            self._rebuild(world_map)
        self._key = key
        assert self._points is not None
        return self._points

    def _reach_cells(self, meters_per_cell: float) -> float:
        return self.params.max_distance_m / meters_per_cell + 1.5

    def _rebuild(self, world_map: Mapper) -> None:
        """Every array from scratch."""
        grid = world_map.grid
        assert grid is not None
        h, w = grid.cells.shape
        self._obstacle = grid.cells > self.params.occupied_above_log_odds
        tile = self._TILE_CELLS
        padded = np.zeros((-(-h // tile) * tile, -(-w // tile) * tile), np.int32)
        padded[:h, :w] = self._obstacle
        self._tile_obstacles = padded.reshape(padded.shape[0] // tile, tile, -1, tile).sum(axis=(1, 3), dtype=np.int32)
        self._transform = nearest_obstacles(self._obstacle)
        self._surface = np.zeros((h, w, 2), np.float32)
        _kernels.surface_points(self._obstacle, world_map.hit_offsets, world_map.hit_counts,
                                self.params.merge_radius_cells, 0, h, 0, w, self._surface)
        self._points = np.empty((h, w, 2), np.float32)
        _kernels.nearest_point_table(*self._transform, self._surface, self._reach_cells(grid.meters_per_cell) ** 2,
                                     0, h, 0, w, self._points)

    def _refresh(self, world_map: Mapper, window: tuple[int, int, int, int],
                 hit_cells: tuple[np.ndarray, np.ndarray]) -> bool:
        """Bring the arrays up to date for changes inside `window`, in place; False when rebuilding is cheaper.

        Each kernel works on the whole grid's arrays within its own bounds (no copies of the windows)."""
        r0, r1, c0, c1 = window
        if r1 <= r0 or c1 <= c0:
            return True
        flipped = self._flip(world_map, window, hit_cells)
        if flipped is None:
            return False
        self._redo(world_map, window, hit_cells, flipped)
        return True

    def _flip(self, world_map: Mapper, window: tuple[int, int, int, int],
              hit_cells: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray] | None:
        """The obstacle mask and the transform brought up to date in `window`; (rows, cols) of the cells that
        flipped, in row-major order (the order a scan of the window finds them in: the transform's update
        breaks ties by it), or None when so many flipped that rebuilding is cheaper. Only the window's tiles
        that hold obstacles (a beam's pass can wear one away anywhere) and the cells that took a return (the
        only ones that can become obstacles) are looked at."""
        grid = world_map.grid
        assert grid is not None and self._obstacle is not None and self._transform is not None
        assert self._tile_obstacles is not None
        r0, r1, c0, c1 = window
        reach = self._reach_cells(grid.meters_per_cell)
        rows = np.empty((r1 - r0) * (c1 - c0), np.int64)
        cols = np.empty_like(rows)
        flipped = _field_kernels.flip_obstacles_near(grid.cells, self.params.occupied_above_log_odds, self._obstacle,
                                                     self._tile_obstacles, self._TILE_CELLS, r0, r1, c0, c1,
                                                     *hit_cells, rows, cols)
        # each flipped cell updates the transform over a (2 reach + 1)^2 window: beyond the grid's size, redo it
        if flipped * (2 * math.ceil(reach) + 1) ** 2 > grid.cells.size:
            return None
        order = np.argsort(rows[:flipped] * grid.width + cols[:flipped])
        rows, cols = rows[order], cols[order]
        if flipped:
            update_nearest_obstacles(self._obstacle, rows, cols, *self._transform, reach)
        return rows, cols

    def _redo(self, world_map: Mapper, window: tuple[int, int, int, int], hit_cells: tuple[np.ndarray, np.ndarray],
              flipped: tuple[np.ndarray, np.ndarray]) -> None:
        """The obstacle points and the nearest-point table where they may have changed. Only the cells that
        flipped and those that took a return (`hit_cells`: every other cell of the window only lost log-odds)
        move an obstacle point: the points of their 3 x 3 blocks, and with them the table of the cells within
        the field's reach (and the transform, around flipped cells). So only the tiles of `_TILE_CELLS`
        cells a side that those reach are redone, not the whole window."""
        grid = world_map.grid
        assert grid is not None and self._obstacle is not None and self._transform is not None
        assert self._surface is not None and self._points is not None
        reach = self._reach_cells(grid.meters_per_cell)
        changed_rows = np.concatenate((hit_cells[0], flipped[0]))
        changed_cols = np.concatenate((hit_cells[1], flipped[1]))
        tile = self._TILE_CELLS
        tiles = (-(-grid.height // tile), -(-grid.width // tile))
        surface_tiles, table_tiles = np.zeros(tiles, np.bool_), np.zeros(tiles, np.bool_)
        _field_kernels.mark_tiles(changed_rows, changed_cols, 1, tile, surface_tiles)
        _field_kernels.mark_tiles(changed_rows, changed_cols, math.ceil(reach) + 1, tile, table_tiles)
        _field_kernels.refresh_tiles(surface_tiles, table_tiles, tile, self._obstacle, world_map.hit_offsets,
                                     world_map.hit_counts, self.params.merge_radius_cells, *self._transform,
                                     reach ** 2, self._surface, self._points)

    def score_table(self, meters_per_cell: float) -> np.ndarray:
        """Log-likelihood of a beam end at squared distance k / 64 cells^2 from an obstacle point."""
        if self._table is None or self._table_cell_m != meters_per_cell:
            p = self.params
            cap_sq_cells = (p.max_distance_m / meters_per_cell) ** 2
            d_sq_m = np.minimum(np.arange(int(np.ceil(cap_sq_cells * self._PER_CELL_SQ)) + 1) / self._PER_CELL_SQ,
                                cap_sq_cells) * meters_per_cell ** 2
            self._table = np.log(p.z_hit * np.exp(-d_sq_m / (2 * p.sigma_hit_m ** 2)) + p.z_rand)
            self._table_cell_m = meters_per_cell
        return self._table

    def far_log_likelihood(self) -> float:
        """What a beam ending off the map (or far from every obstacle) scores."""
        p = self.params
        return float(np.log(p.z_hit * np.exp(-p.max_distance_m ** 2 / (2 * p.sigma_hit_m ** 2)) + p.z_rand))

    def log_weights(self, poses: np.ndarray, beams: Beams, world_map: Mapper) -> np.ndarray:
        _check_poses(poses)
        grid = world_map.grid
        assert grid is not None
        points = self.nearest_points(world_map)
        picked = subsample(beams, self.params.max_beams)
        ends = np.ascontiguousarray(beams.ends[picked] / grid.meters_per_cell)
        scores = np.empty(poses.shape[0], np.float64)
        _kernels.score_nearest_points(poses, ends, points, grid.origin_x_m, grid.origin_y_m, grid.meters_per_cell,
                                      self.score_table(grid.meters_per_cell), float(self._PER_CELL_SQ),
                                      self.far_log_likelihood(),
                                      self.params.negligible_log_weight / self.params.log_weight_per_score_field, scores)
        return scores * self.params.log_weight_per_score_field


class SimplifiedLikelihoodField:
    """The seed's model: log-odds at the beam end, or a fraction of the better neighbour along the beam."""

    def __init__(self, params: SensorModelParams = SensorModelParams(model=SIMPLIFIED)) -> None:
        self.params = params

    def log_weights(self, poses: np.ndarray, beams: Beams, world_map: Mapper) -> np.ndarray:
        _check_poses(poses)
        grid = world_map.grid
        assert grid is not None
        picked = subsample(beams, self.params.max_beams)
        ends = np.ascontiguousarray(beams.ends[picked] / grid.meters_per_cell)
        directions = beams.ends[picked] - beams.starts[picked]
        steps = np.ascontiguousarray(directions / beams.ranges[picked, None])  # one cell along the beam
        scores = np.empty(poses.shape[0], np.float64)
        _kernels.score_simplified(poses, ends, steps, grid.cells, grid.origin_x_m, grid.origin_y_m,
                                  grid.meters_per_cell, self.params.neighbour_fraction, scores)
        return scores * self.params.log_weight_per_score_simplified


def make_sensor_model(params: SensorModelParams) -> SensorModel:
    return LikelihoodField(params) if params.model == LIKELIHOOD_FIELD else SimplifiedLikelihoodField(params)
