"""plan_path and is_path_safe: safe, correct paths; clear answers for every bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from planner.astar import AStarParams, PlanFailure, is_path_safe, path_costs, plan_path, reachable_cells
from planner import _kernels
from planner.distance import DistanceGrid

FREE, WALL = -100, 100


def room(width=60, height=40, mpc=0.05) -> OccupancyGrid:
    """A free room with a one-cell wall all round, origin at (0, 0)."""
    cells = np.full((height, width), FREE, np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = WALL
    return OccupancyGrid(cells, 0.0, 0.0, mpc)


def divided_room(gap_cells: int) -> OccupancyGrid:
    """The room split by a wall at x = 1.5 m with a gap of `gap_cells` cells around y = 1 m."""
    grid = room()
    grid.cells[1:-1, 30] = WALL
    grid.cells[20 - gap_cells // 2:20 - gap_cells // 2 + gap_cells, 30] = FREE
    return grid


def check_path_semantics(result, start: Pose, goal: Pose, distances: DistanceGrid, radius: float) -> None:
    path = result.path
    assert result.found and len(path) >= 2 and result.reason == "" and result.failure is None
    assert (path[0].x, path[0].y) == (start.x, start.y)
    for a, b in zip(path, path[1:]):
        assert a.theta == pytest.approx(math.atan2(b.y - a.y, b.x - a.x))
    assert result.length_m == pytest.approx(sum(a.distance_to(b) for a, b in zip(path, path[1:])))
    assert is_path_safe(path, distances, radius)


def test_straight_line_in_open_space_is_two_poses():
    grid = room()
    start, goal = Pose(0.5, 1.0, 0.0), Pose(2.5, 1.0, 1.0)
    result = plan_path(grid, start, goal)
    assert [(p.x, p.y) for p in result.path] == [(0.5, 1.0), (2.5, 1.0)]
    assert result.path[0].theta == 0.0 and result.path[-1].theta == 1.0   # the goal keeps its heading
    assert result.length_m == pytest.approx(2.0)
    assert result.cost_m >= result.length_m - 0.05


def test_path_goes_through_the_gap_and_every_segment_is_safe():
    grid = divided_room(gap_cells=8)
    distances = DistanceGrid.from_grid(grid)
    start, goal = Pose(0.5, 0.3, 0.0), Pose(2.5, 1.7, math.nan)
    result = plan_path(grid, start, goal, AStarParams(), distances)
    check_path_semantics(result, start, goal, distances, 0.1)
    assert (result.path[-1].x, result.path[-1].y) == (2.5, 1.7)
    assert result.path[-1].theta == result.path[-2].theta   # a NaN goal heading: keep the last heading
    assert len(result.path) >= 3   # it must turn at the gap
    crossing = [p for p in result.path if abs(p.x - 1.525) < 0.3]
    assert all(0.8 < p.y < 1.2 for p in crossing)


def test_goal_behind_a_too_narrow_gap_fails_without_searching():
    grid = divided_room(gap_cells=3)     # 0.15 m: narrower than the robot (0.2 m across)
    result = plan_path(grid, Pose(0.5, 1.0, 0.0), Pose(2.5, 1.0, 0.0))
    assert not result.found and result.failure is PlanFailure.UNREACHABLE
    assert result.expanded_cells == 0 and len(result.path) == 1
    assert "cannot be reached" in result.reason


def test_obstacle_cost_keeps_the_path_away_from_walls():
    grid = room(width=60, height=20)     # a corridor 18 cells (0.9 m) wide
    start, goal = Pose(0.3, 0.2, 0.0), Pose(2.7, 0.2, 0.0)   # both near the bottom wall
    near = plan_path(grid, start, goal, AStarParams(max_cost_distance_m=0.0))
    away = plan_path(grid, start, goal, AStarParams(max_cost_distance_m=0.4, distance_cost_exponent=1.0))
    distances = DistanceGrid.from_grid(grid)
    middle = lambda r: max(distances.distance_at(p.x, p.y) for p in r.path)  # noqa: E731
    assert middle(away) > middle(near) + 0.1


def test_4_connected_paths_move_along_the_axes():
    grid = divided_room(gap_cells=8)
    params = AStarParams(connectivity=4, simplify=False)
    result = plan_path(grid, Pose(0.525, 0.325, 0.0), Pose(2.525, 1.725, 0.0), params)
    assert result.found
    for a, b in zip(result.path, result.path[1:]):
        assert min(abs(b.x - a.x), abs(b.y - a.y)) < 1e-9
    assert AStarParams(connectivity=4).octile is False and AStarParams().octile is True


def test_unsafe_start_is_moved_to_the_nearest_safe_cell():
    grid = room()
    start = Pose(0.5, 0.08, 0.0)   # 0.05 m from the bottom wall's cells
    distances = DistanceGrid.from_grid(grid)
    result = plan_path(grid, start, Pose(2.5, 1.0, 0.0), AStarParams(), distances)
    assert result.found
    assert (result.path[0].x, result.path[0].y) == (0.5, 0.08)   # pose 0 is the start as given
    moved = result.path[1]
    assert distances.distance_at(moved.x, moved.y) > 0.1
    assert moved.distance_to(start) <= 0.15
    assert is_path_safe(result.path[1:], distances, 0.1) and not is_path_safe(result.path, distances, 0.1)


def test_unsafe_goal_moves_only_to_a_cell_reachable_from_the_start():
    grid = divided_room(gap_cells=3)   # the two halves are not connected
    goal = Pose(1.47, 0.5, 0.0)       # in the dividing wall's inflation, on the start's side
    result = plan_path(grid, Pose(0.5, 1.0, 0.0), goal)
    assert result.found and result.path[-1].x < 1.4
    other_side = plan_path(grid, Pose(2.5, 1.0, 0.0), Pose(1.47, 0.5, 0.0), AStarParams(snap_radius_m=0.1))
    assert other_side.found is False and other_side.failure is PlanFailure.UNREACHABLE
    no_snap = plan_path(grid, Pose(0.5, 1.0, 0.0), goal, AStarParams(snap_radius_m=0.0))
    assert no_snap.failure is PlanFailure.GOAL_UNSAFE and "within 0.10 m of an obstacle" in no_snap.reason


def test_start_and_goal_in_one_cell_is_a_path_of_two_poses():
    grid = room()
    result = plan_path(grid, Pose(1.01, 1.01, 0.0), Pose(1.02, 1.03, 0.5))
    assert result.found and [(p.x, p.y) for p in result.path] == [(1.01, 1.01), (1.02, 1.03)]
    same = plan_path(grid, Pose(1.0, 1.0, 0.3), Pose(1.0, 1.0, 0.7))
    assert same.found and len(same.path) == 2 and same.length_m == 0 and same.path[-1].theta == 0.7


@pytest.mark.parametrize("start, goal, failure, words", [
    (Pose(math.nan, 1.0, 0.0), Pose(1.0, 1.0, 0.0), PlanFailure.NOT_FINITE, "start (nan, 1.0) is not a finite"),
    (Pose(1.0, 1.0, 0.0), Pose(1.0, math.inf, 0.0), PlanFailure.NOT_FINITE, "goal (1.0, inf) is not a finite"),
    (Pose(-1.0, 1.0, 0.0), Pose(1.0, 1.0, 0.0), PlanFailure.START_OUTSIDE_MAP, "start (-1.00, 1.00) is outside"),
    (Pose(1.0, 1.0, 0.0), Pose(1.0, 9.0, 0.0), PlanFailure.GOAL_OUTSIDE_MAP, "goal (1.00, 9.00) is outside"),
    (Pose(0.01, 0.01, 0.0), Pose(1.0, 1.0, 0.0), PlanFailure.START_UNSAFE, "start (0.01, 0.01) is within 0.10 m"),
])
def test_bad_poses_give_the_start_alone_and_a_reason(start, goal, failure, words):
    result = plan_path(room(), start, goal)
    assert result.found is False and result.failure is failure and words in result.reason
    assert len(result.path) == 1 and result.path[0] is start
    assert result.cost_m == math.inf and result.length_m == 0


def test_empty_unknown_and_too_large_maps_give_clear_answers():
    start, goal = Pose(0.0, 0.0, 0.0), Pose(0.5, 0.5, 0.0)
    empty = plan_path(OccupancyGrid(np.zeros((0, 0), np.int8), 0.0, 0.0, 0.05), start, goal)
    assert empty.failure is PlanFailure.EMPTY_MAP and "no cells" in empty.reason
    unknown = plan_path(OccupancyGrid.unknown(40, 40, 0.05), start, goal)
    assert unknown.failure is PlanFailure.START_UNSAFE
    lenient = AStarParams(unknown_is_obstacle=False)
    assert plan_path(OccupancyGrid.unknown(40, 40, 0.05), start, goal, lenient).found
    large = plan_path(room(), Pose(1.0, 1.0, 0.0), goal, AStarParams(max_map_cells=1000))
    assert large.failure is PlanFailure.MAP_TOO_LARGE
    assert "60 x 40 cells exceed the planner's limit of 1000" in large.reason


def test_a_distance_grid_of_another_map_is_refused_and_parameters_are_checked():
    with pytest.raises(ValueError):
        plan_path(room(), Pose(1, 1, 0), Pose(2, 1, 0), AStarParams(), DistanceGrid.from_grid(room(width=50)))
    for bad in (dict(connectivity=6), dict(heuristic="euclid"), dict(robot_radius_m=-0.1),
                dict(snap_radius_m=math.nan), dict(max_map_cells=0)):
        with pytest.raises(ValueError):
            AStarParams(**bad)


def test_one_distance_grid_serves_many_queries_with_the_same_answers():
    grid = divided_room(gap_cells=8)
    distances = DistanceGrid.from_grid(grid)
    pairs = [(Pose(0.5, 0.5, 0), Pose(2.5, 1.5, 0)), (Pose(2.2, 0.4, 0), Pose(0.3, 1.6, 0))] * 3
    shared = [plan_path(grid, s, g, AStarParams(), distances) for s, g in pairs]
    fresh = [plan_path(grid, s, g) for s, g in pairs]
    assert [r.path for r in shared] == [r.path for r in fresh]
    assert [r.cost_m for r in shared] == [r.cost_m for r in fresh]


def test_is_path_safe_checks_segments_cell_by_cell():
    grid = divided_room(gap_cells=8)
    distances = DistanceGrid.from_grid(grid)
    through_wall = [Pose(0.5, 0.5, 0), Pose(2.5, 0.5, 0)]
    assert not is_path_safe(through_wall, distances, 0.1)
    around = [Pose(0.5, 0.5, 0), Pose(1.5, 1.0, 0), Pose(2.5, 0.5, 0)]
    assert is_path_safe(around, distances, 0.1)
    assert not is_path_safe(around, distances, 0.25)         # the gap is 0.4 m: too narrow for 0.25 m
    assert not is_path_safe([Pose(-1, 0, 0)], distances, 0.1) and is_path_safe([], distances, 0.1)
    assert not is_path_safe([Pose(math.nan, 0, 0), Pose(1, 1, 0)], distances, 0.1)


def path_cost(path, distances: DistanceGrid, params: AStarParams) -> float:
    """The search's cost carried over to the path's straight segments."""
    g = distances.grid
    xs = (np.array([p.x for p in path]) - g.origin_x_m) / g.meters_per_cell
    ys = (np.array([p.y for p in path]) - g.origin_y_m) / g.meters_per_cell
    return _kernels.polyline_cost(distances.distances_m, xs, ys, params.robot_radius_m, params.max_cost_distance_m,
                                  params.distance_cost_exponent, g.meters_per_cell)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([4, 8]), st.floats(0.0, 0.35))
def test_random_maps_paths_are_safe_and_simplifying_never_costs_more(seed, connectivity, density):
    rng = np.random.default_rng(seed)
    cells = np.where(rng.random((30, 30)) < density * 0.15, WALL, FREE).astype(np.int8)
    grid = OccupancyGrid(cells, -0.75, -0.75, 0.05)
    distances = DistanceGrid.from_grid(grid)
    safe = np.argwhere(distances.safe_mask(0.1))
    if len(safe) < 2:
        return
    (sj, si), (gj, gi) = safe[rng.integers(len(safe))], safe[rng.integers(len(safe))]
    start = Pose(*grid.cell_center(int(si), int(sj)), 0.0)
    goal = Pose(*grid.cell_center(int(gi), int(gj)), 0.0)
    params = AStarParams(connectivity=connectivity)
    result = plan_path(grid, start, goal, params, distances)
    cells_only = plan_path(grid, start, goal, AStarParams(connectivity=connectivity, simplify=False), distances)
    assert result.found == cells_only.found
    if not result.found:
        assert result.failure is PlanFailure.UNREACHABLE
        return
    check_path_semantics(result, start, goal, distances, 0.1)
    assert result.cost_m == cells_only.cost_m and len(result.path) <= len(cells_only.path)
    assert result.length_m <= cells_only.length_m + 1e-9
    assert path_cost(result.path, distances, params) <= path_cost(cells_only.path, distances, params) * (1 + 1e-6)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_exact_start_and_goal_anywhere_in_their_cells_keep_the_path_safe(seed, fx0, fy0, fx1, fy1):
    rng = np.random.default_rng(seed)
    cells = np.where(rng.random((24, 24)) < 0.04, WALL, FREE).astype(np.int8)
    grid = OccupancyGrid(cells, 0.0, 0.0, 0.05)
    distances = DistanceGrid.from_grid(grid)
    safe = np.argwhere(distances.safe_mask(0.1))
    if len(safe) < 2:
        return
    (sj, si), (gj, gi) = safe[rng.integers(len(safe))], safe[rng.integers(len(safe))]
    start = Pose((si + min(fx0, 0.999)) * 0.05, (sj + min(fy0, 0.999)) * 0.05, 0.0)
    goal = Pose((gi + min(fx1, 0.999)) * 0.05, (gj + min(fy1, 0.999)) * 0.05, 0.0)
    result = plan_path(grid, start, goal, AStarParams(), distances)
    if result.found:
        check_path_semantics(result, start, goal, distances, 0.1)
        assert (result.path[-1].x, result.path[-1].y) == (goal.x, goal.y)


def test_path_costs_give_every_cell_the_cost_plan_path_finds():
    grid = divided_room(gap_cells=8)
    distances = DistanceGrid.from_grid(grid)
    start = Pose(0.5, 0.5, 0.0)
    for connectivity in (4, 8):
        params = AStarParams(connectivity=connectivity)
        costs = path_costs(grid, start, params, distances)
        assert costs.shape == grid.cells.shape
        for goal in (Pose(2.5, 1.5, 0), Pose(0.7, 1.8, 0), Pose(2.8, 0.2, 0)):
            i, j = grid.cell_of(goal.x, goal.y)
            assert costs[j, i] == pytest.approx(plan_path(grid, start, goal, params, distances).cost_m, rel=1e-6)
        assert np.isinf(costs[~distances.safe_mask(0.1)]).all()
    closed = divided_room(gap_cells=3)
    far_side = path_costs(closed, start)
    assert np.isinf(far_side[:, 31:]).all() and np.isfinite(far_side[20, 10])
    assert np.isinf(path_costs(grid, Pose(-1.0, 0.0, 0.0))).all()
    assert np.isinf(path_costs(grid, Pose(0.01, 0.01, 0.0))).all()   # unsafe, nothing safe near


@pytest.mark.parametrize("seed", range(12))
def test_reachable_cells_are_where_path_costs_are_finite(seed):
    rng = np.random.default_rng(seed)
    cells = np.where(rng.random((30, 26)) < (0.02, 0.06, 0.12)[seed % 3], WALL, FREE).astype(np.int8)
    cells[rng.random(cells.shape) < 0.03] = 0   # some unknown cells
    grid = OccupancyGrid(cells, -0.4, 0.2, 0.05)
    distances = DistanceGrid.from_grid(grid)
    for connectivity in (4, 8):
        params = AStarParams(connectivity=connectivity)
        for _ in range(6):   # starts anywhere: safe, unsafe (moved or not), outside the map
            start = Pose(rng.uniform(-0.5, 1.0), rng.uniform(0.1, 1.8), 0.0)
            assert np.array_equal(reachable_cells(grid, start, params, distances),
                                  np.isfinite(path_costs(grid, start, params, distances)))
