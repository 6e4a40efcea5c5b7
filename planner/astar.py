"""A* on an occupancy grid: safe cells only, the seed's obstacle-distance cost (eq 25), simplified safe paths.

    from planner.astar import AStarParams, plan_path, is_path_safe, path_costs
    from planner.distance import DistanceGrid

    result = plan_path(grid, start, goal)                        # one query
    distances = DistanceGrid.from_grid(grid)                     # many queries on one map: build once ...
    result = plan_path(grid, start, goal, params, distances)     # ... and pass it to every query
    result.found, result.path, result.cost_m, result.length_m, result.reason
    is_path_safe(result.path, distances, params.robot_radius_m)  # re-check a path against a newer map
    costs = path_costs(grid, start, params, distances)           # cost_m to every cell, one search

The search. Each cell is a node; 4- or 8-connected moves (`connectivity`), diagonal moves only where
both side cells are safe (no corner cutting). A cell is safe when its obstacle distance is greater than
`robot_radius_m` (see `planner.distance`: unknown cells are obstacles unless `unknown_is_obstacle=False`).
Moving into a cell costs the step length in metres plus, when the cell's obstacle distance od is below
md = `max_cost_distance_m`, the eq-25 cost (md - od) ** `distance_cost_exponent`. The heuristic is
Manhattan (4-connected) or octile (8-connected) distance in metres, or as chosen by `heuristic`.
Before searching, the start and goal are looked up in the connected regions of safe cells (computed
once per map and parameters), so a goal that cannot be reached fails at once instead of exhausting the
region.

Start and goal. Outside the grid or not finite: no path. In an unsafe cell: moved to the nearest safe
cell within `snap_radius_m` (for the goal, the nearest one reachable from the start), else no path.

The path (SPEC section 1, robot_path_t): pose 0 is the start as given; when the start was moved, pose 1
is the safe cell it was moved to. The last pose is the goal (its cell centre when it was moved). Between
them, cell centres where the path turns, after simplification: a straight segment replaces a stretch of
the path where every cell it touches is safe and it costs no more than the stretch (its length plus the
eq-25 cost of the cells it crosses, per cell travelled), so a shortcut never trades the search's distance
from obstacles for length it does not save.
Each pose's theta points to the next one; the last keeps the goal's theta, or the heading of the last
segment when the goal's theta is not finite. No path: `path == [start]` (length 1), `found` False and
`reason` saying why.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np

from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.robot.params import RobotParams
from planner import _kernels
from planner.distance import DistanceGrid, safe_threshold

_HEURISTICS = ("auto", "manhattan", "octile")
_MAX_GENERATION = 2**31 - 1  # the search stamps are int32


@dataclass(frozen=True)
class AStarParams:
    """Parameters of `plan_path`. Defaults: the seed report's section II.C.1 and the course's robot."""

    robot_radius_m: float = RobotParams.robot_radius_m
    connectivity: int = 8                 # 4 or 8 neighbours (the seed used both)
    heuristic: str = "auto"               # "manhattan", "octile", or "auto": Manhattan for 4, octile for 8
    # eq 25's md, "a scaled value of the robot's radius": three radii. (The course code used ten, 1 m,
    # which keeps paths a metre from walls wherever it can and makes A* search far wider.) 0: no cost.
    max_cost_distance_m: float = 0.3
    distance_cost_exponent: float = 1.0   # eq 25's dce
    snap_radius_m: float = 0.15           # how far an unsafe start or goal may be moved to a safe cell
    unknown_is_obstacle: bool = True      # for the distance grid `plan_path` builds when none is given
    simplify: bool = True                 # replace runs of cells by safe straight segments
    max_map_cells: int = 4_000_000        # larger maps are refused (memory: about 60 bytes a cell)

    def __post_init__(self) -> None:
        for name in ("robot_radius_m", "max_cost_distance_m", "distance_cost_exponent", "snap_radius_m"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value}")
            object.__setattr__(self, name, value)  # always a float, so the kernels compile once
        if self.connectivity not in (4, 8):
            raise ValueError(f"connectivity must be 4 or 8, got {self.connectivity}")
        if self.heuristic not in _HEURISTICS:
            raise ValueError(f"heuristic must be one of {_HEURISTICS}, got {self.heuristic!r}")
        if self.max_map_cells < 1:
            raise ValueError(f"max_map_cells must be at least 1, got {self.max_map_cells}")

    @property
    def octile(self) -> bool:
        return self.heuristic == "octile" or (self.heuristic == "auto" and self.connectivity == 8)


class PlanFailure(Enum):
    """Why `plan_path` found no path."""

    NOT_FINITE = "not_finite"
    EMPTY_MAP = "empty_map"
    MAP_TOO_LARGE = "map_too_large"
    START_OUTSIDE_MAP = "start_outside_map"
    GOAL_OUTSIDE_MAP = "goal_outside_map"
    START_UNSAFE = "start_unsafe"
    GOAL_UNSAFE = "goal_unsafe"
    UNREACHABLE = "unreachable"


@dataclass(frozen=True)
class PlanResult:
    """A planned path, or the start alone and the reason there is none."""

    path: list[Pose]            # pose 0 is the start; length 1 means no path
    found: bool
    cost_m: float               # the search's cost: metres of cell moves plus eq-25 costs; inf if not found
    length_m: float             # length of `path` in metres; 0 if not found
    reason: str = ""            # one line, empty when found
    failure: PlanFailure | None = None
    expanded_cells: int = 0     # cells the search expanded (0 when it never ran)


@dataclass
class _Surface:
    """What the search needs for one distance grid and one set of parameters, in padded flat layout."""

    enter_cost: np.ndarray      # float64 ((h+2)*(w+2),): eq-25 cost of entering a safe cell, inf elsewhere
    labels: np.ndarray          # int32, same layout: connected region of each safe cell, -1 elsewhere
    width_p: int


class _Workspace:
    """The search's per-cell work arrays, kept between queries on one grid (see `astar_search`)."""

    def __init__(self, cells: int) -> None:
        self.g = np.empty(cells, np.float64)
        self.parent = np.empty(cells, np.int32)
        self.pos = np.empty(cells, np.int32)
        self.stamp = np.zeros(cells, np.int32)
        self.heap_f = np.empty(cells, np.float64)
        self.heap_n = np.empty(cells, np.int32)
        self.generation = 0

    def next_generation(self) -> int:
        if self.generation == _MAX_GENERATION:
            self.stamp[:] = 0
            self.generation = 0
        self.generation += 1
        return self.generation


def _build_surface(distances: DistanceGrid, params: AStarParams) -> _Surface:
    w = distances.grid.width
    enter = _kernels.enter_costs(distances.distances_m, safe_threshold(params.robot_radius_m),
                                 params.max_cost_distance_m, params.distance_cost_exponent)
    return _Surface(enter, _kernels.label_regions(enter, w + 2), w + 2)


def _surface(distances: DistanceGrid, params: AStarParams) -> _Surface:
    key = ("astar-surface", params.robot_radius_m, params.max_cost_distance_m, params.distance_cost_exponent)
    return distances.derived(key, lambda dg: _build_surface(dg, params))


def _workspace(distances: DistanceGrid) -> _Workspace:
    return distances.derived("astar-workspace", lambda dg: _Workspace((dg.grid.width + 2) * (dg.grid.height + 2)))


def prepare(distances: DistanceGrid, params: AStarParams = AStarParams()) -> None:
    """Build the search arrays for `params` now instead of at the first query (for timing, or ahead)."""
    _surface(distances, params)
    _workspace(distances)


def _no_path(start: Pose, failure: PlanFailure, reason: str) -> PlanResult:
    return PlanResult([start], False, math.inf, 0.0, reason, failure)


def _point(p: Pose) -> str:
    return f"({p.x:.2f}, {p.y:.2f})"


def _cell_of(grid: OccupancyGrid, p: Pose) -> tuple[int, int]:
    """`grid.cell_of` in plain floats (a query makes few of these; numpy scalars cost more than the search)."""
    return (math.floor((p.x - grid.origin_x_m) / grid.meters_per_cell),
            math.floor((p.y - grid.origin_y_m) / grid.meters_per_cell))


def _snap(surface: _Surface, distances: DistanceGrid, i: int, j: int, radius_m: float,
          label: int | None) -> tuple[int, int] | None:
    """The safe cell nearest to (i, j) within `radius_m` (in region `label` when given), or None.

    Ties go to the cell farther from obstacles, then to the lower row and column.
    """
    x, y = _kernels.nearest_labelled_cell(surface.labels, surface.width_p, i, j,
                                          radius_m / distances.grid.meters_per_cell,
                                          -1 if label is None else label, distances.distances_m)
    return None if x < 0 else (int(x), int(y))


def _headings(points: list[tuple[float, float]], start: Pose, goal: Pose) -> list[float]:
    """Theta of each point toward the next; the last keeps the goal's theta or the previous heading."""
    thetas = []
    previous = start.theta
    for (x0, y0), (x1, y1) in zip(points, points[1:]):
        if x1 != x0 or y1 != y0:
            previous = math.atan2(y1 - y0, x1 - x0)
        thetas.append(previous)
    thetas.append(goal.theta if math.isfinite(goal.theta) else previous)
    return thetas


def _check_map(grid: OccupancyGrid, start: Pose, params: AStarParams) -> PlanResult | None:
    """The answer when the start is not a finite point in the map or the map cannot be planned on."""
    if not (math.isfinite(start.x) and math.isfinite(start.y)):
        return _no_path(start, PlanFailure.NOT_FINITE, f"start ({start.x}, {start.y}) is not a finite position")
    if grid.width == 0 or grid.height == 0:
        return _no_path(start, PlanFailure.EMPTY_MAP, f"the map has no cells ({grid.width} x {grid.height})")
    if grid.width * grid.height > params.max_map_cells:
        return _no_path(start, PlanFailure.MAP_TOO_LARGE, f"the map's {grid.width} x {grid.height} cells exceed "
                        f"the planner's limit of {params.max_map_cells}")
    if not grid.contains_cell(*_cell_of(grid, start)):
        return _no_path(start, PlanFailure.START_OUTSIDE_MAP, f"start {_point(start)} is outside the map")
    return None


def _distance_grid(grid: OccupancyGrid, params: AStarParams, distances: DistanceGrid | None) -> DistanceGrid:
    if distances is None:
        return DistanceGrid.from_grid(grid, params.unknown_is_obstacle)
    if not distances.grid.same_geometry(grid):
        raise ValueError("distances were computed for a grid of another size, origin or resolution")
    return distances


def _unsafe(params: AStarParams) -> str:
    return (f"within {params.robot_radius_m:.2f} m of an obstacle (robot radius) and no safe cell is within "
            f"{params.snap_radius_m:.2f} m")


def _start_cell(surface: _Surface, distances: DistanceGrid, start: Pose,
                params: AStarParams) -> tuple[int, int, bool] | None:
    """The start's cell, moved to the nearest safe cell when it is unsafe (True), or None if none is near."""
    si, sj = _cell_of(distances.grid, start)
    if surface.labels[(sj + 1) * surface.width_p + si + 1] >= 0:
        return si, sj, False
    moved = _snap(surface, distances, si, sj, params.snap_radius_m, None)
    return None if moved is None else (*moved, True)


def plan_path(grid: OccupancyGrid, start: Pose, goal: Pose, params: AStarParams = AStarParams(),
              distances: DistanceGrid | None = None) -> PlanResult:
    """A safe path from `start` to `goal` on `grid` (see the module docstring); never raises on bad poses.

    `distances` is the grid's `DistanceGrid`, to share between queries on the same map (its
    `unknown_is_obstacle` then applies rather than the params'); it must have the grid's geometry.
    """
    failure = _check_map(grid, start, params)
    if failure is not None:
        return failure
    if not (math.isfinite(goal.x) and math.isfinite(goal.y)):
        return _no_path(start, PlanFailure.NOT_FINITE, f"goal ({goal.x}, {goal.y}) is not a finite position")
    gi, gj = _cell_of(grid, goal)
    if not grid.contains_cell(gi, gj):
        return _no_path(start, PlanFailure.GOAL_OUTSIDE_MAP, f"goal {_point(goal)} is outside the map")
    distances = _distance_grid(grid, params, distances)
    surface = _surface(distances, params)
    wp = surface.width_p
    start_cell = _start_cell(surface, distances, start, params)
    if start_cell is None:
        return _no_path(start, PlanFailure.START_UNSAFE, f"start {_point(start)} is {_unsafe(params)}")
    si, sj, start_moved = start_cell
    start_label = int(surface.labels[(sj + 1) * wp + si + 1])
    goal_label = int(surface.labels[(gj + 1) * wp + gi + 1])
    goal_moved = goal_label < 0
    if goal_moved:
        moved = _snap(surface, distances, gi, gj, params.snap_radius_m, start_label)
        if moved is None:
            if _snap(surface, distances, gi, gj, params.snap_radius_m, None) is None:
                return _no_path(start, PlanFailure.GOAL_UNSAFE, f"goal {_point(goal)} is {_unsafe(params)}")
            return _no_path(start, PlanFailure.UNREACHABLE,
                            f"no safe cell near goal {_point(goal)} can be reached from the start")
        gi, gj = moved
    elif goal_label != start_label:
        return _no_path(start, PlanFailure.UNREACHABLE, f"goal {_point(goal)} cannot be reached from the start "
                        f"on a path keeping more than {params.robot_radius_m:.2f} m from obstacles")

    work = _workspace(distances)
    goal_p = (gj + 1) * wp + gi + 1
    found, cost, expanded = _search(surface, work, params, grid, (sj + 1) * wp + si + 1, goal_p)
    if not found:  # the labels said the goal is reachable; the search cannot disagree
        raise AssertionError("A* exhausted a region its labels call connected")
    mpc = grid.meters_per_cell
    px, py = _kernels.path_points(work.parent, goal_p, wp, (start.x - grid.origin_x_m) / mpc,
                                  (start.y - grid.origin_y_m) / mpc, (goal.x - grid.origin_x_m) / mpc,
                                  (goal.y - grid.origin_y_m) / mpc, not start_moved, not goal_moved,
                                  distances.distances_m, safe_threshold(params.robot_radius_m),
                                  params.max_cost_distance_m, params.distance_cost_exponent, mpc, params.simplify)
    xs = [grid.origin_x_m + x * mpc for x in px.tolist()]
    ys = [grid.origin_y_m + y * mpc for y in py.tolist()]
    if start_moved:  # pose 0 is the start as given, then the safe cell it was moved to
        xs.insert(0, start.x)
        ys.insert(0, start.y)
    xs[0], ys[0] = start.x, start.y       # exactly as given, not through cell units
    if not goal_moved:
        xs[-1], ys[-1] = goal.x, goal.y
    points = [(x, y) for k, (x, y) in enumerate(zip(xs, ys)) if k == 0 or (x, y) != (xs[k - 1], ys[k - 1])]
    if len(points) == 1:  # start and goal coincide: a path of two poses (length 1 would mean no path)
        points.append(points[0])
    path = [Pose(x, y, theta, start.utime) for (x, y), theta in zip(points, _headings(points, start, goal))]
    length = sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(points, points[1:]))
    return PlanResult(path, True, float(cost), length, "", None, int(expanded))


def path_costs(grid: OccupancyGrid, start: Pose, params: AStarParams = AStarParams(),
               distances: DistanceGrid | None = None) -> np.ndarray:
    """The search's cost (`PlanResult.cost_m`) from `start` to every cell, in one Dijkstra search: float64
    (height, width), inf where a cell is unsafe or cannot be reached (everywhere when the start cannot be
    used: outside the map, not finite, or unsafe with no safe cell near; an unsafe start counts from the
    safe cell it is moved to). For choosing among many goals (frontiers) by path cost; `plan_path` then
    gives the path to the chosen one (a goal in an unsafe cell is moved first: look its cost up at the
    cell it is moved to, or plan it)."""
    costs = np.full(grid.cells.shape, math.inf)
    begin = _region_start(grid, start, params, distances)
    if begin is None:
        return costs
    distances, surface, start_p = begin
    work = _workspace(distances)
    _search(surface, work, params, grid, start_p, -1)
    reached = (work.stamp == work.generation).reshape(grid.height + 2, surface.width_p)[1:-1, 1:-1]
    costs[reached] = work.g.reshape(grid.height + 2, surface.width_p)[1:-1, 1:-1][reached]
    return costs


def _region_start(grid: OccupancyGrid, start: Pose, params: AStarParams, distances: DistanceGrid | None
                  ) -> tuple[DistanceGrid, _Surface, int] | None:
    """The distance grid, search surface and padded start cell (moved when unsafe) of a search over the
    start's region; None when the start cannot be used."""
    if _check_map(grid, start, params) is not None:
        return None
    distances = _distance_grid(grid, params, distances)
    surface = _surface(distances, params)
    start_cell = _start_cell(surface, distances, start, params)
    if start_cell is None:
        return None
    si, sj, _moved = start_cell
    return distances, surface, (sj + 1) * surface.width_p + si + 1


def reachable_cells(grid: OccupancyGrid, start: Pose, params: AStarParams = AStarParams(),
                    distances: DistanceGrid | None = None) -> np.ndarray:
    """Where `path_costs` is finite, without the search: (height, width) bool, the safe cells of the region
    of the start's cell (or of the safe cell an unsafe start is moved to); all False when the start cannot
    be used. The regions are labelled once per distance grid and parameters, so this costs one comparison
    over the grid."""
    reachable = np.zeros(grid.cells.shape, bool)
    begin = _region_start(grid, start, params, distances)
    if begin is not None:
        _distances, surface, start_p = begin
        labels = surface.labels.reshape(grid.height + 2, surface.width_p)[1:-1, 1:-1]
        np.equal(labels, surface.labels[start_p], out=reachable)
    return reachable


def _search(surface: _Surface, work: _Workspace, params: AStarParams, grid: OccupancyGrid, start_p: int,
            goal_p: int) -> tuple[bool, float, int]:
    """The search kernel between two padded cell indices (goal -1: costs to the whole region)."""
    return _kernels.astar_search(surface.enter_cost, surface.width_p, start_p, goal_p, params.connectivity == 8,
                                 params.octile, grid.meters_per_cell, work.g, work.parent, work.pos, work.stamp,
                                 work.next_generation(), work.heap_f, work.heap_n)


def warm_up() -> None:
    """Load every compiled kernel (numba's cache) with two small plans, so no timed query pays for it."""
    cells = np.full((12, 12), -100, np.int8)
    cells[2, 6] = 100
    grid = OccupancyGrid(cells, 0.0, 0.0, 0.1)
    distances = DistanceGrid.from_grid(grid)
    params = AStarParams(robot_radius_m=0.1, snap_radius_m=0.15)
    for start in (Pose(0.65, 0.35, 0.0), Pose(0.25, 0.25, 0.0)):  # beside the obstacle (moved), then free
        result = plan_path(grid, start, Pose(0.65, 0.95, 0.0), params, distances)
        is_path_safe(result.path, distances, params.robot_radius_m)


def is_path_safe(path: Sequence[Pose], distances: DistanceGrid, radius_m: float) -> bool:
    """Whether every pose and every straight segment between poses keeps farther than `radius_m` from
    obstacles on `distances`' map, checked cell by cell (a pose outside the map is unsafe; [] is safe)."""
    if not path:
        return True
    grid = distances.grid
    xs = (np.array([p.x for p in path], np.float64) - grid.origin_x_m) / grid.meters_per_cell
    ys = (np.array([p.y for p in path], np.float64) - grid.origin_y_m) / grid.meters_per_cell
    if not (np.isfinite(xs).all() and np.isfinite(ys).all()):
        return False
    return bool(_kernels.polyline_cost(distances.distances_m, xs, ys, safe_threshold(radius_m), 0.0, 1.0, 1.0)
                < math.inf)
