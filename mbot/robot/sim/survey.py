"""The map a complete lidar survey of a simulated world would give: what global-localization runs are given."""

from __future__ import annotations

import numpy as np

from mbot.grid import LOG_ODDS_MAX, LOG_ODDS_MIN, OccupancyGrid
from mbot.robot.sim.world import World


def surveyed_map(world: World) -> OccupancyGrid:
    """Floor free, the wall cells that touch the floor (8-neighbours) occupied, every other cell unknown.

    Unlike `World.to_grid`, whose walls are solid, this is what mapping the world with a lidar records: a
    lidar sees the faces of walls, never their insides or what lies behind them. The difference matters to
    a likelihood-field sensor model, which scores a beam ending anywhere inside a solid wall as a perfect
    hit, so that on a solid map a scan fits wrong places whose thick walls swallow its misfits.
    """
    walls = world.walls.astype(bool)
    floor = ~walls
    padded = np.pad(floor, 1)
    h, w = floor.shape
    near_floor = np.zeros_like(floor)
    for dj in (-1, 0, 1):
        for di in (-1, 0, 1):
            near_floor |= padded[1 + dj:1 + dj + h, 1 + di:1 + di + w]
    cells = np.zeros(floor.shape, np.int8)
    cells[floor] = LOG_ODDS_MIN
    cells[walls & near_floor] = LOG_ODDS_MAX
    return OccupancyGrid(cells, world.origin_x_m, world.origin_y_m, world.meters_per_cell)
