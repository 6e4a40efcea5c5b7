"""Frontiers of an occupancy grid (seed II.C.2.a): groups of free cells beside unknown space, each with a goal.

    from explore.frontiers import FrontierParams, find_frontiers
    reachable = np.isfinite(planner.astar.path_costs(grid, robot_pose, astar_params, distances))
    frontiers = find_frontiers(grid, reachable, FrontierParams())
    for f in frontiers: f.cells, f.centroid_m, f.span_m, f.goal_m (None: no reachable goal, blacklisted)

A frontier cell is a free cell (log-odds < 0) with an unknown cell (0) among its four side neighbours;
cells beyond the grid's edge are not unknown. Frontier cells are grouped by 8-connectivity. A frontier cell
is open when none of its eight neighbours is occupied: the cells of a group that hug a wall (free cells
that grazing rays leave inside or behind a wall, the two ends of a doorway) look into no open space. A
group counts as a frontier when its open cells span at least `min_span_m`: the diagonal of the rectangle
they cover (so a straight run of n cells spans about n cells). Its centroid is that of its open cells; its
goal is the reachable cell (a safe cell the robot can drive to, from the planner) whose centre is nearest
to the centroid, searching up to `goal_search_cells` cells from the centroid's cell, else (a long or bent
frontier whose centroid lies behind a wall) the reachable cell nearest one of its cells, as far; a frontier
without one is blacklisted.

A group that no path of free cells (8-connected) joins to a reachable cell is no frontier at all: it is
walled off from every place the robot can reach, so no lidar ray from there can look into its unknown
side (free cells a noisy map left behind a wall or inside a solid block, facing the block's never-seen
interior or the outside of the world; they hold no floor the robot could reach). Exploration that ignores
them is still complete: completed only when no reachable frontier is left.

Frontiers change shape from map to map; `shared_fraction` tells whether two are the same one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from explore import _kernels
from explore.frontier_masks import FrontierMasks, check_cells
from mbot.grid import OccupancyGrid


@dataclass(frozen=True)
class FrontierParams:
    """Seed II.C.2.a: frontiers span at least 30 cm; goals are searched for up to 20 cells around the centre."""

    min_span_m: float = 0.3
    goal_search_cells: int = 20

    def __post_init__(self) -> None:
        if not (math.isfinite(self.min_span_m) and self.min_span_m >= 0):
            raise ValueError(f"min_span_m must be a finite number >= 0, got {self.min_span_m}")
        if self.goal_search_cells < 0:
            raise ValueError(f"goal_search_cells must be >= 0, got {self.goal_search_cells}")


@dataclass(frozen=True, eq=False)
class Frontier:
    """One frontier: its cells ((n, 2) int column, row on the map it was found on) and their centres in metres
    ((n, 2) `points_m`), the centroid and span in metres of its open cells, and its goal (the centre of a
    reachable cell, metres) or None when no reachable cell is near enough (blacklisted)."""

    cells: np.ndarray
    points_m: np.ndarray
    centroid_m: tuple[float, float]
    span_m: float
    goal_m: tuple[float, float] | None

    @property
    def blacklisted(self) -> bool:
        return self.goal_m is None


def shared_fraction(points_m: np.ndarray, other_m: np.ndarray, cell_m: float, reach_cells: int = 1) -> float:
    """Share of the points (n, 2) whose cell (of side `cell_m`) lies within `reach_cells` cells (in x and in y)
    of the cell of one of `other_m`'s points: how much of one frontier is still (or already) another."""
    if len(points_m) == 0 or len(other_m) == 0:
        return 0.0
    ij = np.floor(np.asarray(other_m) / cell_m).astype(np.int64)
    mine = np.floor(np.asarray(points_m) / cell_m).astype(np.int64)
    if ((mine.min(axis=0) > ij.max(axis=0) + reach_cells).any()
            or (mine.max(axis=0) < ij.min(axis=0) - reach_cells).any()):
        return 0.0  # the boxes the two cover, one grown by the reach, are apart: no cell is near (most pairs)
    offsets = np.arange(-reach_cells, reach_cells + 1)
    di, dj = np.meshgrid(offsets, offsets)
    near = ((ij[:, :1] + di.ravel()) << 32) + (ij[:, 1:] + dj.ravel())
    return float(np.isin((mine[:, 0] << 32) + mine[:, 1], near.ravel()).mean())


def frontier_mask(cells: np.ndarray) -> np.ndarray:
    """Boolean mask of the frontier cells of an int8 log-odds grid (free, beside unknown, 4-connected)."""
    cells = check_cells(cells)
    out = np.empty(cells.shape, np.bool_)
    _kernels.frontier_mask(cells, out)
    return out


def _labelled(cells: np.ndarray, masks: FrontierMasks | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The frontier groups of `cells` (int8, checked): labels, the frontier cells (flat, row-major), each
    group's open-cell count and bounds (`_kernels.label_8_connected`), and the open mask; the masks from
    `masks` (brought up to date with `cells`) when given."""
    if masks is None:
        masks = FrontierMasks()
    mask, open_mask = masks.update(cells)
    flat = np.flatnonzero(mask)
    labels = np.full(cells.shape, -1, np.int32)
    _count, stats = _kernels.label_8_connected(mask, open_mask, flat, labels)
    return labels, flat, stats, open_mask


def _groups(labels: np.ndarray, flat: np.ndarray, keep: np.ndarray) -> list[np.ndarray]:
    """The cells ((n, 2) column, row, row-major) of the groups where `keep` (bool per label), by label."""
    label_of = labels.ravel()[flat]
    chosen = keep[label_of]
    flat, label_of = flat[chosen], label_of[chosen]
    order = np.argsort(label_of, kind="stable")
    flat, label_of = flat[order], label_of[order]
    rows, cols = np.divmod(flat, labels.shape[1])
    splits = np.flatnonzero(np.diff(label_of)) + 1
    return [np.column_stack((c, r)) for c, r in zip(np.split(cols, splits), np.split(rows, splits))] if flat.size else []


def frontier_groups(cells: np.ndarray) -> list[np.ndarray]:
    """The 8-connected groups of frontier cells, each an (n, 2) int array of column, row, in row-major order
    of their cells; groups ordered by their first cell."""
    labels, flat, stats, _ = _labelled(check_cells(cells))
    return _groups(labels, flat, np.ones(len(stats), bool))


def span_cells(cells: np.ndarray) -> float:
    """Diagonal, in cells, of the rectangle an (n, 2) column-row group of cells covers."""
    lo, hi = cells.min(axis=0), cells.max(axis=0)
    return float(math.hypot(hi[0] - lo[0] + 1, hi[1] - lo[1] + 1))


def counted_groups(grid: OccupancyGrid, params: FrontierParams = FrontierParams(), masks: FrontierMasks | None = None
                   ) -> list[tuple[np.ndarray, np.ndarray]]:
    """(cells, open cells) of every group of frontier cells whose open cells span at least `min_span_m`
    (`masks`: see `_labelled`)."""
    labels, flat, stats, open_mask = _labelled(check_cells(grid.cells), masks)
    # Most groups are specks: the kernel's bounds of their open cells rule them out without a look at their
    # cells (with a margin for rounding: the span of the cells decides).
    spans = np.hypot(stats[:, 2] - stats[:, 1] + 1, stats[:, 4] - stats[:, 3] + 1) * grid.meters_per_cell
    candidates = (stats[:, 0] > 0) & (spans >= params.min_span_m - 1e-9)
    out = []
    for group in _groups(labels, flat, candidates):
        opened = group[open_mask[group[:, 1], group[:, 0]]]
        if len(opened) and span_cells(opened) * grid.meters_per_cell >= params.min_span_m:
            out.append((group, opened))
    return out


def _centres(grid: OccupancyGrid, cells: np.ndarray) -> np.ndarray:
    mpc = grid.meters_per_cell
    return np.column_stack((grid.origin_x_m + (cells[:, 0] + 0.5) * mpc, grid.origin_y_m + (cells[:, 1] + 0.5) * mpc))


def find_frontiers(grid: OccupancyGrid, reachable: np.ndarray, params: FrontierParams = FrontierParams(),
                   masks: FrontierMasks | None = None) -> list[Frontier]:
    """Every frontier of `grid` whose open cells span at least `min_span_m` and that a path of free cells
    joins to the `reachable` cells ((height, width) bool: where `planner.astar.path_costs` is finite), with
    its goal among them; see the module docstring. `masks`: the `FrontierMasks` of the grids before (the
    masks are then redone only where the grid changed), else they are computed whole."""
    if reachable.shape != grid.cells.shape or reachable.dtype != np.bool_:
        raise ValueError(f"reachable must be a bool mask of the grid's shape {grid.cells.shape}, "
                         f"got {reachable.dtype} {reachable.shape}")
    reachable = np.ascontiguousarray(reachable)
    mpc = grid.meters_per_cell
    groups = counted_groups(grid, params, masks)
    # free components found walled off, or not, so far (walled-off ones kept from the grids before)
    seen = masks.walled_off_marks(reachable) if masks is not None else np.zeros(grid.cells.shape, np.int8)
    frontiers = []
    for cells, opened in groups:
        sees, searched = _kernels.sees_reachable(grid.cells, reachable, int(cells[0, 1] * grid.width + cells[0, 0]),
                                                 seen)
        if not sees:                                 # walled off: no place the robot can reach looks into it
            if masks is not None:
                masks.remember_walled_off(searched, grid.width)
            continue
        cx, cy = opened.mean(axis=0) + 0.5          # centroid in cell units
        i, j = _kernels.nearest_cell_to_point(reachable, float(cx), float(cy), params.goal_search_cells)
        if i < 0:                                    # a long or bent frontier, its centroid behind a wall
            i, j = _kernels.nearest_cell_to_cells(reachable, np.ascontiguousarray(cells[:, 0]),
                                                  np.ascontiguousarray(cells[:, 1]), params.goal_search_cells)
        goal = None if i < 0 else grid.cell_center(int(i), int(j))
        frontiers.append(Frontier(cells, _centres(grid, cells), (grid.origin_x_m + cx * mpc, grid.origin_y_m + cy * mpc),
                                  span_cells(opened) * mpc, goal))
    return frontiers


def frontier_points(grid: OccupancyGrid, params: FrontierParams = FrontierParams()) -> np.ndarray:
    """(n, 2) x, y centres in metres of the cells of every frontier that counts (what the viewer draws)."""
    groups = [cells for cells, _ in counted_groups(grid, params)]
    return _centres(grid, np.concatenate(groups)) if groups else np.zeros((0, 2))
