"""Built-in worlds generated in code with seeded variations; each returns the world and a safe start pose.

Every generator leaves all of its free space reachable by the robot from the start (pockets the robot could
fit in but never reach are walled in), on 0.05 m cells. The small rooms, mazes and loops are a few metres
across; the large worlds (office floor, warehouse, building of loops, cluttered home) take their size as
arguments, with defaults of tens of metres, so that small versions of them serve in tests.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from mbot.errors import UserError
from mbot.geometry import Pose
from mbot.robot.params import RobotParams
from mbot.robot.sim.world import CARPET, TILE, SurfacePatch, World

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


def _wall_with_door(canvas: _Canvas, rng: np.random.Generator, along_x: bool, at_m: float, lo_m: float, hi_m: float,
                    door_m: tuple[float, float] = (0.6, 0.9)) -> None:
    """A wall (WALL_M thick) on the line x = `at_m` (or y = `at_m` when `along_x`) from `lo_m` to `hi_m`, with a
    door of a width drawn from `door_m` somewhere along it, 0.2 m at least from either end."""
    t = WALL_M / 2
    door = float(rng.uniform(*door_m))
    start = float(rng.uniform(lo_m + 0.2, max(lo_m + 0.2, hi_m - 0.2 - door)))
    for a, b in ((lo_m - t, start), (start + door, hi_m + t)):
        if along_x:
            canvas.fill(a, at_m - t, b, at_m + t)
        else:
            canvas.fill(at_m - t, a, at_m + t, b)


def _partitions(rng: np.random.Generator, lo_m: float, hi_m: float, width_m: tuple[float, float]) -> list[float]:
    """Cut [lo_m, hi_m] into pieces of widths drawn from `width_m` (the last one takes what is left, at
    least the smallest width): the cut positions inside."""
    cuts, x = [], lo_m
    while hi_m - x >= width_m[0] + width_m[1]:
        x += float(rng.uniform(*width_m))
        cuts.append(x)
    return cuts


def office(seed: int = 0, width_m: float = 40.0, height_m: float = 30.0) -> tuple[World, Pose]:
    """An office floor: east-west corridors (1.6 to 2 m wide) joined by north-south corridors at both ends
    (and every ~15 m between, making loops), with a row of rooms 3 to 5 m wide on each side of every
    east-west corridor, each room behind a door of 0.6 to 0.9 m in the corridor's wall; the robot starts at
    the south end of the western corridor."""
    rng = np.random.default_rng(seed)
    canvas = _Canvas(width_m, height_m)
    canvas.border()
    t = WALL_M / 2
    corridor = float(rng.uniform(1.6, 2.0))
    rows = max(1, round((height_m - 2 * WALL_M) / (9.0 + corridor)))   # east-west corridors; rooms ~4.5 m deep
    depth = (height_m - 2 * WALL_M - rows * corridor) / (2 * rows)
    shafts = np.linspace(WALL_M, width_m - WALL_M - corridor, max(2, round(width_m / 15.0) + 1))
    for row in range(rows):
        y0 = WALL_M + row * (2 * depth + corridor)
        y_corridor = y0 + depth
        for a, b in zip(shafts[:-1] + corridor, shafts[1:]):
            a, b = float(a), float(b)
            for lo, hi, door_y in ((y0, y_corridor, y_corridor),
                                   (y_corridor + corridor, y_corridor + corridor + depth, y_corridor + corridor)):
                cuts = _partitions(rng, a, b, (3.0, 5.0))
                edges = [a, *cuts, b]
                for r0, r1 in zip(edges, edges[1:]):
                    _wall_with_door(canvas, rng, True, door_y, r0, r1)
                for x in edges:
                    canvas.fill(x - t, lo - t, x + t, hi + t)
                back = hi if door_y == lo else lo
                canvas.fill(a - t, back - t, b + t, back + t)
    return canvas.world(Pose(WALL_M + corridor / 2, WALL_M + depth + corridor / 2, math.pi / 2))


def warehouse(seed: int = 0, width_m: float = 50.0, height_m: float = 30.0) -> tuple[World, Pose]:
    """A warehouse: blocks of long racks (1 m deep, in rows 1.6 to 2.4 m apart, broken by cross aisles every
    8 to 14 m) between open halls, and a walled office in a corner behind a door; the robot starts in the
    open loading area along the south wall."""
    rng = np.random.default_rng(seed)
    canvas = _Canvas(width_m, height_m)
    canvas.border()
    dock = min(4.0, height_m / 5)                                       # open loading area, south
    office_w, office_h = min(6.0, width_m / 4), min(5.0, height_m / 4)
    _wall_with_door(canvas, rng, False, width_m - office_w, height_m - office_h, height_m - WALL_M, (0.8, 0.9))
    _wall_with_door(canvas, rng, True, height_m - office_h, width_m - office_w, width_m - WALL_M, (0.8, 0.9))
    halls = _partitions(rng, 2.0, width_m - 2.0, (max(6.0, width_m / 4), max(8.0, width_m / 3)))
    edges = [2.0, *halls, width_m - 2.0]
    hall_m = float(rng.uniform(3.0, 6.0))                               # open hall between two blocks
    for k, (a, b) in enumerate(zip(edges, edges[1:])):
        x0, x1 = a + (hall_m / 2 if k else 0.0), b - (hall_m / 2 if k < len(edges) - 2 else 0.0)
        y_top = height_m - 2.0 - (office_h if k == len(edges) - 2 else 0.0)
        y = dock + float(rng.uniform(0.0, 1.0))
        while y + 1.0 <= y_top:
            cross = [x0, *_partitions(rng, x0, x1, (8.0, 14.0)), x1]
            for c0, c1 in zip(cross, cross[1:]):
                canvas.fill(c0 + (1.0 if c0 > x0 else 0.0), y, c1 - (1.0 if c1 < x1 else 0.0), y + 1.0)
            y += 1.0 + float(rng.uniform(1.6, 2.4))
    return canvas.world(Pose(1.5, dock / 2, 0.0))


def loops(seed: int = 0, width_m: float = 30.0, height_m: float = 24.0) -> tuple[World, Pose]:
    """A building of several loops: a grid of blocks, 5 to 7 m across, with corridors 1.2 to 2 m wide around
    each; a block is solid or holds a room behind a door, and a few corridor stretches are walled off
    (the rest still connect everything); the robot starts in the south-west corner."""
    rng = np.random.default_rng(seed)
    canvas = _Canvas(width_m, height_m)
    canvas.border()
    corridor = float(rng.uniform(1.2, 2.0))
    nx = max(1, round((width_m - corridor) / (6.0 + corridor)))
    ny = max(1, round((height_m - corridor) / (6.0 + corridor)))
    bw = (width_m - 2 * WALL_M - (nx + 1) * corridor) / nx
    bh = (height_m - 2 * WALL_M - (ny + 1) * corridor) / ny
    for r in range(ny):
        for c in range(nx):
            x0, y0 = WALL_M + corridor + c * (bw + corridor), WALL_M + corridor + r * (bh + corridor)
            canvas.fill(x0, y0, x0 + bw, y0 + bh)
            if rng.random() < 0.5:                                      # a room: hollow, with a door
                inset = WALL_M
                canvas.fill(x0 + inset, y0 + inset, x0 + bw - inset, y0 + bh - inset, wall=False)
                door = float(rng.uniform(0.6, 0.9))
                at = float(rng.uniform(x0 + 0.5, x0 + bw - 0.5 - door))
                y_door = y0 if rng.random() < 0.5 else y0 + bh - inset
                canvas.fill(at, y_door, at + door, y_door + inset, wall=False)
    for r in range(ny + 1):                                             # wall off a few corridor stretches
        for c in range(nx):
            if 0 < r < ny and rng.random() < 0.15:
                x = WALL_M + corridor + c * (bw + corridor) + bw / 2
                y0 = WALL_M + r * (bh + corridor)
                canvas.fill(x - WALL_M / 2, y0, x + WALL_M / 2, y0 + corridor)
    return canvas.world(Pose(WALL_M + corridor / 2, WALL_M + corridor / 2, 0.0))


def home(seed: int = 0, width_m: float = 12.0, height_m: float = 9.0) -> tuple[World, Pose]:
    """A cluttered home: a hallway (1.2 m) across the middle, rooms 3 to 5 m wide on both sides behind doors
    of 0.7 to 0.9 m, furniture in every room (beds, sofas and cupboards against the walls, tables and boxes
    standing free, all at least 0.5 m apart); the robot starts at the hallway's west end."""
    rng = np.random.default_rng(seed)
    canvas = _Canvas(width_m, height_m)
    canvas.border()
    hall = 1.2
    y_hall = (height_m - hall) / 2
    for y_wall, y_back in ((y_hall, WALL_M), (y_hall + hall, height_m - WALL_M)):
        t = WALL_M / 2
        cuts = _partitions(rng, WALL_M, width_m - WALL_M, (3.0, 5.0))
        edges = [WALL_M, *cuts, width_m - WALL_M]
        for a, b in zip(edges, edges[1:]):
            _wall_with_door(canvas, rng, True, y_wall, a, b, (0.7, 0.9))
            _furnish(canvas, rng, a + t, min(y_wall, y_back) + t, b - t, max(y_wall, y_back) - t)
        for x in cuts:
            canvas.fill(x - t, min(y_wall, y_back), x + t, max(y_wall, y_back))
    return canvas.world(Pose(0.5, height_m / 2, 0.0))


def _furnish(canvas: _Canvas, rng: np.random.Generator, x0: float, y0: float, x1: float, y1: float) -> None:
    """Two to five pieces of furniture in the room [x0, x1] x [y0, y1], at least 0.5 m from each other and
    from the walls (unless against one), none within 1 m of the wall with the door (y0 or y1, whichever is
    nearer the middle of the canvas)."""
    h = canvas.walls.shape[0] * canvas.cell_m
    door_y = y0 if abs(y0 - h / 2) < abs(y1 - h / 2) else y1
    gap = 0.5
    placed: list[tuple[float, float, float, float]] = []
    for _ in range(100):
        if len(placed) >= rng.integers(2, 6):
            break
        w, d = (float(v) for v in rng.choice([(1.4, 2.0), (0.9, 2.0), (0.6, 1.2), (0.8, 1.2), (0.4, 0.4)]))
        if rng.random() < 0.5:
            w, d = d, w
        against = rng.random() < 0.6
        fx = float(rng.uniform(x0, x1 - w)) if x1 - x0 > w else x0
        fy = (y0 if door_y == y1 else y1 - d) if against else float(rng.uniform(y0 + gap, max(y0 + gap, y1 - gap - d)))
        box = (fx, fy, fx + w, fy + d)
        inside = box[0] >= x0 and box[2] <= x1 and box[1] >= y0 and box[3] <= y1
        clear_door = box[1] > door_y + 1.0 or box[3] < door_y - 1.0
        walls_ok = all(v == edge or abs(v - edge) >= gap for v, edge in ((box[0], x0), (box[2], x1)))
        apart = all(box[0] > b[2] + gap or box[2] < b[0] - gap or box[1] > b[3] + gap or box[3] < b[1] - gap
                    for b in placed)
        if inside and clear_door and walls_ok and apart:
            placed.append(box)
            canvas.fill(*box)


LARGE_GENERATORS: dict[str, Callable[..., tuple[World, Pose]]] = {   # (seed, width_m, height_m)
    "office": office,
    "warehouse": warehouse,
    "building": loops,
    "home": home,
}

GENERATORS: dict[str, Callable[[int], tuple[World, Pose]]] = {
    "convex": convex_room,
    "boxes": room_with_boxes,
    "maze": maze,
    "loop": corridor_loop,
    "surfaces": two_surfaces,
    **LARGE_GENERATORS,
}


def make_world(name: str, seed: int = 0) -> tuple[World, Pose]:
    """A built-in world by name (see GENERATORS), raising UserError for an unknown name."""
    try:
        generator = GENERATORS[name]
    except KeyError:
        raise UserError(f"unknown world '{name}' (choose from {', '.join(GENERATORS)})") from None
    return generator(seed)
