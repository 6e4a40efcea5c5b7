"""Sample maps and poses files in the original course's layout, made by the tests: the same four kinds as the
course's `botlab` folder (a convex room, an empty and a filled square, a wall with a 0.5 m gap), so the
course-format tests run where that folder is absent."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mbot.grid import OccupancyGrid
from mbot.maps.mapfile import write_map

# (start x, start y, goal x, goal y, a path should exist), in metres
POSES = {
    "convex": [(0, 0, 1, 1, 1), (0, 0, 3, 0, 0), (0.5, 0, 0, 0, 1), (0, 3, 0, 0, 0)],
    "empty": [(-5, 0, 5, 0, 1), (0, -5, 0, 5, 1), (-20, 0, 0, 0, 0), (0, 0, 0, 20, 0), (-5, -5, 5, 5, 1)],
    "filled": [(-5, 0, 5, 0, 0), (0, -5, 0, 5, 0), (-15, 0, 0, 0, 0), (-15, 0, 0, 15, 0), (-5, -5, 5, 5, 0)],
    "wide": [(-5, 5, 5, 5, 1), (-5, -2, 5, -3, 1), (0, -5, 0, 5, 1), (-5, -1, -5, -0.05, 0)],
}
CELL_M = 0.05


def _square(value: int) -> OccupancyGrid:
    return OccupancyGrid(np.full((300, 300), value, np.int8), -7.5, -7.5, CELL_M)


def _convex_room() -> OccupancyGrid:
    """An octagonal room of radius 1.6 m around (0.4, 0.4): walls 127, inside -128, outside unknown (0)."""
    grid = OccupancyGrid(np.zeros((200, 200), np.int8), -5.0, -5.0, CELL_M)
    ys, xs = np.mgrid[0:200, 0:200]
    x, y = -5.0 + (xs + 0.5) * CELL_M - 0.4, -5.0 + (ys + 0.5) * CELL_M - 0.4
    # an octagon's support distance: the largest projection on its eight face normals
    reach = np.max([x * math.cos(k * math.pi / 4) + y * math.sin(k * math.pi / 4) for k in range(8)], axis=0)
    grid.cells[reach < 1.6] = -128
    grid.cells[(reach >= 1.6) & (reach < 1.7)] = 127
    return grid


def _wide_wall() -> OccupancyGrid:
    """Free space split at y = 0 by a wall 0.25 m thick with a gap 0.5 m wide at x = -0.15..0.35."""
    grid = _square(-127)
    grid.cells[148:153, :] = 127
    grid.cells[148:153, 147:157] = -127
    return grid


def write_course_samples(folder: Path) -> Path:
    """Write `NAME.map` and `NAME_poses.txt` for the four samples into `folder`; returns it."""
    maps = {"convex": _convex_room(), "empty": _square(-127), "filled": _square(127), "wide": _wide_wall()}
    for name, grid in maps.items():
        write_map(grid, folder / f"{name}.map")
        lines = [str(len(POSES[name]))] + [" ".join(f"{v:g}" for v in pair) for pair in POSES[name]]
        (folder / f"{name}_poses.txt").write_text("\n".join(lines) + "\n")
    return folder
