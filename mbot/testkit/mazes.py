"""Test maps of our own for the A* benchmarks, in the course's formats (X.map and X_poses.txt).

    python -m mbot.testkit.mazes OUT_DIR      # writes the maps below, then: mbot astar-test OUT_DIR

- maze: a lab-sized perfect maze (6 x 6 cells of 0.6 m, walls 0.05 m) in the middle of a 300 x 300 map
  whose rest is unknown, as a SLAM map of the BotLab maze would be; pairs between random maze cells.
- maze_large: a perfect maze filling the whole 300 x 300 map (15 x 15 cells of 1 m): long paths.
- narrow: a free 300 x 300 map crossed by a wall with a 0.15 m gap, narrower than the robot (the seed's
  "narrow constriction"): pairs across the wall must fail, pairs on one side succeed.
- maze_600: the large maze at 600 x 600 cells (2.5 cm each), four times the cells.
Every map also gets a pair whose goal is in an obstacle (unknown space or the edge wall) and one whose
goal is outside the map.
"""

from __future__ import annotations

import random
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mbot.grid import OccupancyGrid
from mbot.maps.mapfile import write_map

FREE, WALL = -100, 100


@dataclass
class TestMap:
    name: str
    grid: OccupancyGrid
    pairs: list[tuple[float, float, float, float, int]]


def _perfect_maze(n: int, rng: random.Random) -> set[tuple[tuple[int, int], tuple[int, int]]]:
    """Open passages between neighbouring cells of an n x n maze (randomised depth-first search)."""
    seen, stack, passages = {(0, 0)}, [(0, 0)], set()
    while stack:
        x, y = stack[-1]
        options = [(x + dx, y + dy) for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))
                   if 0 <= x + dx < n and 0 <= y + dy < n and (x + dx, y + dy) not in seen]
        if not options:
            stack.pop()
            continue
        nxt = rng.choice(options)
        passages.add(tuple(sorted(((x, y), nxt))))
        seen.add(nxt)
        stack.append(nxt)
    return passages


def maze_map(name: str, n: int, cell_m: float, wall_m: float, map_cells: int, mpc: float, seed: int,
             pairs: int = 10) -> TestMap:
    """An n x n perfect maze of `cell_m` cells with `wall_m` walls, centred in a square map of unknown."""
    rng = random.Random(seed)
    cells = np.zeros((map_cells, map_cells), np.int8)
    side = round(n * cell_m / mpc)
    wall = max(1, round(wall_m / mpc))
    lo = (map_cells - side) // 2
    cells[lo:lo + side + wall, lo:lo + side + wall] = FREE
    step = side // n
    for k in range(n + 1):   # every wall line, then the passages are cut out of it
        cells[lo + k * step:lo + k * step + wall, lo:lo + side + wall] = WALL
        cells[lo:lo + side + wall, lo + k * step:lo + k * step + wall] = WALL
    for (ax, ay), (bx, by) in _perfect_maze(n, rng):
        if ax != bx:   # a vertical wall between horizontally adjacent cells
            x = lo + max(ax, bx) * step
            cells[lo + ay * step + wall:lo + (ay + 1) * step, x:x + wall] = FREE
        else:
            y = lo + max(ay, by) * step
            cells[y:y + wall, lo + ax * step + wall:lo + (ax + 1) * step] = FREE
    origin = -map_cells * mpc / 2
    grid = OccupancyGrid(cells, origin, origin, mpc)

    def centre(cx: int, cy: int) -> tuple[float, float]:
        middle = (step + wall) / 2
        return origin + (lo + cx * step + middle) * mpc, origin + (lo + cy * step + middle) * mpc

    chosen = []
    for _ in range(pairs):
        a = centre(rng.randrange(n), rng.randrange(n))
        b = centre(rng.randrange(n), rng.randrange(n))
        chosen.append((*a, *b, 1))
    # A goal the robot cannot reach: in the unknown 0.5 m west of the maze, or in the map's edge wall.
    blocked_x = origin + (lo - 10) * mpc if lo >= 10 else origin + 0.5 * mpc
    chosen.append((*centre(0, 0), blocked_x, centre(0, 0)[1], 0))
    chosen.append((*centre(0, 0), -origin + 1.0, 0.0, 0))
    return TestMap(name, grid, chosen)


def narrow_map(map_cells: int = 300, mpc: float = 0.05, gap_m: float = 0.15) -> TestMap:
    cells = np.full((map_cells, map_cells), FREE, np.int8)
    middle = map_cells // 2
    cells[middle - 2:middle + 3, :] = WALL
    gap = round(gap_m / mpc)
    cells[middle - 2:middle + 3, middle - gap // 2:middle - gap // 2 + gap] = FREE
    origin = -map_cells * mpc / 2
    pairs = [(-5, -5, 5, 5, 0), (0, -5, 0, 5, 0), (-5, 5, 5, 5, 1), (-5, -2, 5, -3, 1), (0, -1, 0, 1, 0),
             (-6, -6, 6, -1, 1), (6, 6, -6, 1, 1), (3, -4, -3, 4, 0), (0, -0.05, 0, 3, 0), (0, 9, 0, 0, 0)]
    return TestMap("narrow", OccupancyGrid(cells, origin, origin, mpc),
                   [tuple(map(float, p[:4])) + (p[4],) for p in pairs])


def all_maps() -> list[TestMap]:
    return [maze_map("maze", 6, 0.6, 0.05, 300, 0.05, seed=16),
            maze_map("maze_large", 15, 1.0, 0.1, 300, 0.05, seed=14),
            narrow_map(),
            maze_map("maze_600", 15, 1.0, 0.1, 600, 0.025, seed=14)]


def write_maps(folder: Path, maps: list[TestMap] | None = None) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for m in maps or all_maps():
        write_map(m.grid, folder / f"{m.name}.map")
        lines = [str(len(m.pairs))] + [" ".join(f"{v:g}" for v in p) for p in m.pairs]
        (folder / f"{m.name}_poses.txt").write_text("\n".join(lines) + "\n")
        written.append(folder / f"{m.name}.map")
    return written


if __name__ == "__main__":
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/mazes")
    for path in write_maps(out):
        print(f"wrote {path} and its poses")
