"""The simulated world: a grid of walls and rectangular floor patches of other surfaces."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mbot.errors import UserError
from mbot.geometry import Pose
from mbot.grid import LOG_ODDS_MAX, LOG_ODDS_MIN, OccupancyGrid
from mbot.maps.load import load_map
from mbot.robot.sim import _kernels


@dataclass(frozen=True)
class Surface:
    """How a floor treats the wheels.

    `motor_gain` scales every motor's steady-state wheel speed (a thick carpet loads the motors);
    `slip_fraction` is a constant share of wheel travel lost to slip; `slip_scale` multiplies the slip that
    grows with wheel acceleration and turn rate (see `mbot.robot.sim.slip`).
    """

    name: str = "floor"
    motor_gain: float = 1.0
    slip_fraction: float = 0.0
    slip_scale: float = 1.0


FLOOR = Surface()
CARPET = Surface("carpet", motor_gain=0.9, slip_fraction=0.02, slip_scale=1.5)
TILE = Surface("tile", motor_gain=1.02, slip_fraction=0.005, slip_scale=2.0)


@dataclass(frozen=True)
class SurfacePatch:
    """An axis-aligned rectangle of floor, in metres, covered by another surface."""

    x_min_m: float
    y_min_m: float
    x_max_m: float
    y_max_m: float
    surface: Surface

    def contains(self, x_m: float, y_m: float) -> bool:
        return self.x_min_m <= x_m < self.x_max_m and self.y_min_m <= y_m < self.y_max_m


class World:
    """Walls on a grid (row = y index, like `OccupancyGrid`) plus floor patches.

    Outside the grid the world ends: the robot's body cannot go there and the lidar sees nothing there.
    Where patches overlap, the one listed last wins; elsewhere the floor is `base_surface`.
    """

    def __init__(self, walls: np.ndarray, origin_x_m: float, origin_y_m: float, meters_per_cell: float,
                 patches: tuple[SurfacePatch, ...] = (), base_surface: Surface = FLOOR) -> None:
        walls = np.asarray(walls)
        if walls.ndim != 2 or walls.size == 0:
            raise ValueError(f"walls must be a non-empty 2-D array, got shape {walls.shape}")
        if not (math.isfinite(meters_per_cell) and meters_per_cell > 0):
            raise ValueError(f"meters_per_cell must be positive, got {meters_per_cell}")
        self.walls = np.ascontiguousarray(walls != 0, dtype=np.uint8)
        self.walls.setflags(write=False)
        self.origin_x_m = float(origin_x_m)
        self.origin_y_m = float(origin_y_m)
        self.meters_per_cell = float(meters_per_cell)
        self.patches = tuple(patches)
        self.base_surface = base_surface

    @classmethod
    def from_grid(cls, grid: OccupancyGrid, patches: tuple[SurfacePatch, ...] = ()) -> World:
        """Occupied cells (log-odds > 0) are walls; free and unknown cells are open floor."""
        return cls(grid.occupied(), grid.origin_x_m, grid.origin_y_m, grid.meters_per_cell, patches)

    @classmethod
    def from_map_file(cls, path: str | Path, patches: tuple[SurfacePatch, ...] = ()) -> World:
        return cls.from_grid(load_map(path), patches)

    def with_patches(self, *patches: SurfacePatch) -> World:
        """The same walls with more floor patches on top of the existing ones."""
        return World(self.walls, self.origin_x_m, self.origin_y_m, self.meters_per_cell,
                     self.patches + patches, self.base_surface)

    @property
    def height(self) -> int:
        return self.walls.shape[0]

    @property
    def width(self) -> int:
        return self.walls.shape[1]

    @property
    def size_m(self) -> tuple[float, float]:
        return self.width * self.meters_per_cell, self.height * self.meters_per_cell

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int]:
        """(column, row) of the cell holding a point; may lie outside the grid."""
        return (math.floor((x_m - self.origin_x_m) / self.meters_per_cell),
                math.floor((y_m - self.origin_y_m) / self.meters_per_cell))

    def surface_at(self, x_m: float, y_m: float) -> Surface:
        for patch in reversed(self.patches):
            if patch.contains(x_m, y_m):
                return patch.surface
        return self.base_surface

    def disc_is_free(self, x_m: float, y_m: float, radius_m: float) -> bool:
        """True when a disc of `radius_m` at the point touches no wall and stays on the grid."""
        return not _kernels.disc_hits_wall(self.walls, self.origin_x_m, self.origin_y_m, self.meters_per_cell,
                                           float(x_m), float(y_m), float(radius_m))

    def raycast(self, xs: np.ndarray, ys: np.ndarray, angles_rad: np.ndarray, max_range_m: float) -> np.ndarray:
        """Distance in metres from each origin along each world angle to the first wall; inf when none."""
        xs = np.ascontiguousarray(xs, np.float64)
        ys = np.ascontiguousarray(ys, np.float64)
        angles = np.ascontiguousarray(angles_rad, np.float64)
        if not (xs.ndim == 1 and xs.shape == ys.shape == angles.shape):
            raise ValueError(f"raycast needs three 1-D arrays of one length, got {xs.shape}, {ys.shape}, "
                             f"{angles.shape}")
        out = np.empty(xs.shape[0], np.float64)
        _kernels.raycast(self.walls, self.origin_x_m, self.origin_y_m, self.meters_per_cell, xs, ys, angles,
                         float(max_range_m), out)
        return out

    def configuration_space(self, radius_m: float) -> np.ndarray:
        """Boolean mask of the cells whose centre can hold the robot's disc."""
        out = np.zeros(self.walls.shape, np.uint8)
        _kernels.clearance_mask(self.walls, self.origin_x_m, self.origin_y_m, self.meters_per_cell,
                                float(radius_m), out)
        return out.astype(bool)

    def reachable(self, start: Pose, radius_m: float) -> np.ndarray:
        """Boolean mask of the cell centres a disc of `radius_m` can drive to from `start`."""
        free = self.configuration_space(radius_m).astype(np.uint8)
        i, j = self.cell_of(start.x, start.y)
        out = np.zeros(self.walls.shape, np.uint8)
        _kernels.flood_fill(free, i, j, out)
        return out.astype(bool)

    def swept(self, centres: np.ndarray, radius_m: float) -> np.ndarray:
        """Boolean mask of the cells a disc of `radius_m` overlaps when centred on any of `centres`' cells."""
        reach = int(math.ceil(radius_m / self.meters_per_cell + 0.5))
        out = np.zeros_like(centres, dtype=bool)
        h, w = centres.shape
        for dj in range(-reach, reach + 1):
            for di in range(-reach, reach + 1):
                gap_m = math.hypot(max(abs(di) - 0.5, 0.0), max(abs(dj) - 0.5, 0.0)) * self.meters_per_cell
                if gap_m >= radius_m:
                    continue
                # out[j + dj, i + di] |= centres[j, i]
                out[max(dj, 0):h + min(dj, 0), max(di, 0):w + min(di, 0)] |= \
                    centres[max(-dj, 0):h - max(dj, 0), max(-di, 0):w - max(di, 0)]
        return out

    def fill_unreachable(self, start: Pose, radius_m: float) -> World:
        """This world with every floor cell the robot's body never comes within a cell of, driving from `start`,
        turned to wall (pockets it cannot get into; square corners it cannot quite touch stay floor)."""
        near = self.swept(self.reachable(start, radius_m), radius_m + self.meters_per_cell)
        unreachable = (self.walls == 0) & ~near
        return World(self.walls.astype(bool) | unreachable, self.origin_x_m, self.origin_y_m, self.meters_per_cell,
                     self.patches, self.base_surface)

    def check_start(self, start: Pose, radius_m: float) -> None:
        """Raise UserError when the robot's disc does not fit at `start`."""
        if not (start.is_finite() and self.disc_is_free(start.x, start.y, radius_m)):
            raise UserError(f"start pose ({start.x:.3f}, {start.y:.3f}) puts the robot (radius {radius_m} m) "
                            f"in a wall or off the map")

    def to_grid(self) -> OccupancyGrid:
        """The ground-truth map: walls fully occupied, everything else fully free."""
        cells = np.where(self.walls != 0, LOG_ODDS_MAX, LOG_ODDS_MIN).astype(np.int8)
        return OccupancyGrid(cells, self.origin_x_m, self.origin_y_m, self.meters_per_cell)

    def __repr__(self) -> str:
        w, h = self.size_m
        return (f"World({self.width}x{self.height} cells of {self.meters_per_cell} m = {w:.2f} x {h:.2f} m, "
                f"{int(self.walls.sum())} wall cells, {len(self.patches)} patches)")

