"""Built-in worlds generated in code with seeded variations; each returns the world and a safe start pose.

Every generator leaves all of its free space reachable by the robot from the start (pockets the robot could
fit in but never reach are walled in), and keeps the grid small (0.05 m cells, rooms of a few metres).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from mbot.errors import UserError
from mbot.geometry import Pose
from mbot.robot import RobotParams
from mbot.sim.world import CARPET, TILE, SurfacePatch, World

CELL_M = 0.05
WALL_M = 0.1


class _Canvas:
    """A wall grid under construction with its origin at (0, 0): cell (i, j) covers [i*c, (i+1)*c)."""

    def __init__(self, width_m: float, height_m: float, cell_m: float = CELL_M) -> None:
        self.cell_m = cell_m
        self.walls = np.zeros((round(height_m / cell_m), round(width_m / cell_m)), bool)

    def cells(self, lo_m: float, hi_m: float) -> slice:
        return slice(max(0, round(lo_m / self.cell_m)), max(0, round(hi_m / self.cell_m)))

    def fill(self, x0: float, y0: float, x1: float, y1: float, wall: bool = True) -> None:
        """Wall in (or, with wall=False, clear) the rectangle [x0, x1) x [y0, y1), metres, snapped to cells."""
        self.walls[self.cells(y0, y1), self.cells(x0, x1)] = wall

    def border(self, thickness_m: float = WALL_M) -> None:
        h, w = self.walls.shape
        t = max(1, round(thickness_m / self.cell_m))
        self.walls[:t, :] = self.walls[h - t:, :] = True
        self.walls[:, :t] = self.walls[:, w - t:] = True

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        h, w = self.walls.shape
        return np.meshgrid((np.arange(w) + 0.5) * self.cell_m, (np.arange(h) + 0.5) * self.cell_m)

    def world(self, start: Pose, patches: tuple[SurfacePatch, ...] = ()) -> tuple[World, Pose]:
        world = World(self.walls, 0.0, 0.0, self.cell_m, patches)
        radius = RobotParams().robot_radius_m
        world.check_start(start, radius)
        return world.fill_unreachable(start, radius), start


def _convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise hull of (n, 2) points (Andrew's monotone chain)."""
    pts = sorted(map(tuple, points))

    def half(seq):
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def convex_room(seed: int = 0) -> tuple[World, Pose]:
    """A convex polygonal room of 3 to 5 m across; the robot starts at its centre."""
    rng = np.random.default_rng(seed)
    half_w, half_h = rng.uniform(1.5, 2.5, 2)
    corners = int(rng.integers(6, 11))
    angles = (np.arange(corners) + rng.uniform(-0.35, 0.35, corners)) * (2 * math.pi / corners)
    radii = rng.uniform(0.75, 1.0, angles.size)
    margin = WALL_M + CELL_M
    cx, cy = half_w + margin, half_h + margin
    hull = _convex_hull(np.stack([cx + half_w * radii * np.cos(angles), cy + half_h * radii * np.sin(angles)], 1))
    canvas = _Canvas(2 * cx, 2 * cy)
    xs, ys = canvas.centres()
    inside = np.ones(xs.shape, bool)
    for (ax, ay), (bx, by) in zip(hull, np.roll(hull, -1, axis=0)):
        inside &= (bx - ax) * (ys - ay) - (by - ay) * (xs - ax) >= 0
    canvas.walls = ~inside
    start_x, start_y = hull.mean(axis=0)
    return canvas.world(Pose(float(start_x), float(start_y), float(rng.uniform(-math.pi, math.pi))))


def room_with_boxes(seed: int = 0) -> tuple[World, Pose]:
    """A rectangular room of 3 to 5 m with 3 to 7 box obstacles, at least 0.5 m apart and from the walls."""
    rng = np.random.default_rng(seed)
    width, height = rng.uniform(3.0, 5.0), rng.uniform(3.0, 4.5)
    canvas = _Canvas(width, height)
    canvas.border()
    start = Pose(0.7, float(rng.uniform(0.7, height - 0.7)), float(rng.uniform(-math.pi, math.pi)))
    gap = 0.5
    boxes: list[tuple[float, float, float, float]] = []
    for _ in range(200):
        if len(boxes) >= rng.integers(3, 8):
            break
        w, h = rng.uniform(0.2, 0.7, 2)
        x0, y0 = rng.uniform(WALL_M + gap, width - WALL_M - gap - w), rng.uniform(WALL_M + gap, height - WALL_M - gap - h)
        clear_of_start = (start.x < x0 - 0.6 or start.x > x0 + w + 0.6 or start.y < y0 - 0.6 or start.y > y0 + h + 0.6)
        clear_of_boxes = all(x0 > bx1 + gap or x0 + w < bx0 - gap or y0 > by1 + gap or y0 + h < by0 - gap
                             for bx0, by0, bx1, by1 in boxes)
        if clear_of_start and clear_of_boxes:
            boxes.append((x0, y0, x0 + w, y0 + h))
            canvas.fill(x0, y0, x0 + w, y0 + h)
    return canvas.world(start)


def maze(seed: int = 0, rows: int | None = None, cols: int | None = None, cell_size_m: float = 0.6) -> tuple[World, Pose]:
    """A maze of square cells (default 0.6 m, corridors 0.5 m wide) carved by a randomized depth-first search,
    with a few extra openings so that it has loops; the robot starts in the bottom-left cell."""
    rng = np.random.default_rng(seed)
    rows = int(rows or rng.integers(4, 7))
    cols = int(cols or rng.integers(4, 7))
    if rows < 1 or cols < 1:
        raise UserError(f"a maze needs at least one row and column, got {rows} x {cols}")
    # open_east[r, c]: no wall between (r, c) and (r, c+1); open_north[r, c]: none between (r, c) and (r+1, c)
    open_east = np.zeros((rows, cols), bool)
    open_north = np.zeros((rows, cols), bool)
    visited = np.zeros((rows, cols), bool)
    stack = [(0, 0)]
    visited[0, 0] = True
    while stack:
        r, c = stack[-1]
        options = [(r + dr, c + dc) for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))
                   if 0 <= r + dr < rows and 0 <= c + dc < cols and not visited[r + dr, c + dc]]
        if not options:
            stack.pop()
            continue
        nr, nc = options[rng.integers(len(options))]
        if nr != r:
            open_north[min(r, nr), c] = True
        else:
            open_east[r, min(c, nc)] = True
        visited[nr, nc] = True
        stack.append((nr, nc))
    open_east[:, :-1] |= rng.random((rows, cols - 1)) < 0.1   # braid: a few more openings make loops
    open_north[:-1, :] |= rng.random((rows - 1, cols)) < 0.1

    canvas = _Canvas(cols * cell_size_m, rows * cell_size_m)
    canvas.border(WALL_M / 2)
    t = WALL_M / 2
    for r in range(rows):
        for c in range(cols):
            x, y = c * cell_size_m, r * cell_size_m
            if c < cols - 1 and not open_east[r, c]:
                canvas.fill(x + cell_size_m - t, y - t, x + cell_size_m + t, y + cell_size_m + t)
            if r < rows - 1 and not open_north[r, c]:
                canvas.fill(x - t, y + cell_size_m - t, x + cell_size_m + t, y + cell_size_m + t)
    heading = 0.0 if open_east[0, 0] else math.pi / 2
    return canvas.world(Pose(cell_size_m / 2, cell_size_m / 2, heading))


def corridor_loop(seed: int = 0) -> tuple[World, Pose]:
    """A corridor around a central block (corridors 0.6 to 1.0 m wide, 4 to 6 m outside), with a few
    alcoves in the outer wall; the robot starts in the bottom corridor heading along it."""
    rng = np.random.default_rng(seed)
    width, height = rng.uniform(4.0, 6.0), rng.uniform(3.0, 4.5)
    south, east, north, west = rng.uniform(0.6, 1.0, 4)
    a = 0.5                                           # alcove depth, and the margin kept for alcoves
    canvas = _Canvas(width + 2 * a, height + 2 * a)
    canvas.walls[:] = True
    x_lo, y_lo, x_hi, y_hi = a + WALL_M, a + WALL_M, a + width - WALL_M, a + height - WALL_M
    canvas.fill(x_lo, y_lo, x_hi, y_hi, wall=False)
    canvas.fill(x_lo + west, y_lo + south, x_hi - east, y_hi - north)
    for _ in range(rng.integers(1, 4)):               # alcoves cut into the outer wall
        side, length = rng.integers(4), rng.uniform(0.4, 0.8)
        along_x = rng.uniform(x_lo + 0.4, x_hi - 0.4 - length)
        along_y = rng.uniform(y_lo + 0.4, y_hi - 0.4 - length)
        if side == 0:
            canvas.fill(along_x, y_lo - a, along_x + length, y_lo, wall=False)
        elif side == 1:
            canvas.fill(x_hi, along_y, x_hi + a, along_y + length, wall=False)
        elif side == 2:
            canvas.fill(along_x, y_hi, along_x + length, y_hi + a, wall=False)
        else:
            canvas.fill(x_lo - a, along_y, x_lo, along_y + length, wall=False)
    canvas.border()
    return canvas.world(Pose(a + width / 2, y_lo + south / 2, 0.0))


def two_surfaces(seed: int = 0) -> tuple[World, Pose]:
    """An open 6 x 2.5 m hall, carpet up to x = 2.5 m and tile beyond (the seed report's multi-surface test);
    the robot starts on the carpet heading +x toward the tile."""
    rng = np.random.default_rng(seed)
    width, height = 6.0, 2.5
    canvas = _Canvas(width, height)
    canvas.border()
    boundary = 2.5 + float(rng.uniform(-0.1, 0.1))
    patches = (SurfacePatch(0.0, 0.0, boundary, height, CARPET), SurfacePatch(boundary, 0.0, width, height, TILE))
    return canvas.world(Pose(0.5, height / 2, 0.0), patches)


GENERATORS: dict[str, Callable[[int], tuple[World, Pose]]] = {
    "convex": convex_room,
    "boxes": room_with_boxes,
    "maze": maze,
    "loop": corridor_loop,
    "surfaces": two_surfaces,
}


def make_world(name: str, seed: int = 0) -> tuple[World, Pose]:
    """A built-in world by name (see GENERATORS), raising UserError for an unknown name."""
    try:
        generator = GENERATORS[name]
    except KeyError:
        raise UserError(f"unknown world '{name}' (choose from {', '.join(GENERATORS)})") from None
    return generator(seed)
