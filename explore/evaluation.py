"""How well a map built by exploration agrees with the simulated world it was built in."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.robot.sim.world import World


@dataclass(frozen=True)
class MapAgreement:
    """`explored_fraction`: share of the reachable free space (world floor the robot's body can cover from
    the start) that the map knows (free or occupied: a wall's hits may land in the floor cell before it); `cell_accuracy`: share of the map's known cells over the world
    whose occupied/free call matches the world; `walls_mapped`: share of the wall cells facing that free
    space with an occupied map cell within one cell; `seen_fraction`: share of that reachable free space that a
    map made from the same scans at the true poses knows (NaN without one): what the lidar saw, where
    `explored_fraction` also loses the floor along walls that SLAM's drift drew displaced."""

    explored_fraction: float
    cell_accuracy: float
    walls_mapped: float
    reachable_free_cells: int
    known_cells: int
    seen_fraction: float = float("nan")


def map_on_world(grid: OccupancyGrid, world: World) -> np.ndarray:
    """The map's log-odds at each world cell's centre (int8, world shape; 0 where the map does not reach)."""
    mpc = world.meters_per_cell
    cols = (world.origin_x_m + (np.arange(world.width) + 0.5) * mpc - grid.origin_x_m) / grid.meters_per_cell
    rows = (world.origin_y_m + (np.arange(world.height) + 0.5) * mpc - grid.origin_y_m) / grid.meters_per_cell
    i, j = np.floor(cols).astype(np.int64), np.floor(rows).astype(np.int64)
    ok_i, ok_j = (i >= 0) & (i < grid.width), (j >= 0) & (j < grid.height)
    out = np.zeros(world.walls.shape, np.int8)
    out[np.ix_(ok_j, ok_i)] = grid.cells[np.ix_(j[ok_j], i[ok_i])]
    return out


def _dilate(mask: np.ndarray) -> np.ndarray:
    """Each cell or any of its eight neighbours."""
    padded = np.pad(mask, 1)
    h, w = mask.shape
    return np.logical_or.reduce([padded[1 + dj:1 + dj + h, 1 + di:1 + di + w]
                                 for dj in (-1, 0, 1) for di in (-1, 0, 1)])


def reachable_floor(world: World, start: Pose, robot_radius_m: float) -> np.ndarray:
    """The world's cells the robot's body can cover from `start` (bool, world shape)."""
    return world.swept(world.reachable(start, robot_radius_m), robot_radius_m) & (world.walls == 0)


def unexplored_floor_m2(grid: OccupancyGrid, world: World, start: Pose, robot_radius_m: float,
                        x_m: float, y_m: float, within_m: float = 1.0) -> float:
    """Reachable floor (m^2) within `within_m` of (x_m, y_m), in x and in y, that `grid` does not know: what
    a frontier given up there really left unexplored."""
    unknown = reachable_floor(world, start, robot_radius_m) & (map_on_world(grid, world) == 0)
    mpc = world.meters_per_cell
    i0, j0 = (np.floor(np.array([x_m - within_m - world.origin_x_m, y_m - within_m - world.origin_y_m]) / mpc)
              .astype(int).clip(0))
    i1, j1 = np.floor(np.array([x_m + within_m - world.origin_x_m, y_m + within_m - world.origin_y_m]) / mpc).astype(int) + 1
    return float(unknown[j0:max(j0, j1), i0:max(i0, i1)].sum() * mpc ** 2)


def agreement(grid: OccupancyGrid, world: World, start: Pose, robot_radius_m: float,
              seen: Sequence[OccupancyGrid] = ()) -> MapAgreement:
    """Compare `grid` with `world` (see `MapAgreement`); `start` is where the robot began; `seen`: maps made
    at the true poses (a cell known in any counts as seen)."""
    cells = map_on_world(grid, world)
    walls = world.walls != 0
    reachable_free = reachable_floor(world, start, robot_radius_m)
    known = cells != 0
    facing = walls & _dilate(reachable_free)
    n_free, n_known, n_facing = int(reachable_free.sum()), int(known.sum()), int(facing.sum())
    return MapAgreement(
        explored_fraction=float(known[reachable_free].sum() / n_free) if n_free else 1.0,
        cell_accuracy=float(((cells > 0) == walls)[known].sum() / n_known) if n_known else 1.0,
        walls_mapped=float((_dilate(cells > 0)[facing]).sum() / n_facing) if n_facing else 1.0,
        reachable_free_cells=n_free, known_cells=n_known,
        seen_fraction=_share_known(seen, world, reachable_free) if seen else float("nan"))


def _share_known(grids: Sequence[OccupancyGrid], world: World, floor: np.ndarray) -> float:
    """The share of `floor` (bool, world shape) that any of `grids` knows."""
    known = np.logical_or.reduce([map_on_world(g, world) != 0 for g in grids])
    return float(known[floor].sum() / floor.sum()) if floor.any() else 1.0
