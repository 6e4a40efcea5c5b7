"""The planner's numba kernels against slow, obvious Python references, on random and edge inputs."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from planner import _kernels


def padded(passable: np.ndarray, cost: np.ndarray | None = None) -> np.ndarray:
    """The kernels' layout: a one-cell impassable border, flattened; passable cells cost `cost` (0)."""
    h, w = passable.shape
    out = np.full((h + 2, w + 2), np.inf)
    out[1:-1, 1:-1][passable] = 0.0 if cost is None else cost[passable]
    return out.ravel()


def reference_regions(passable: np.ndarray) -> np.ndarray:
    """Flood fill with 4-neighbour moves, cell by cell."""
    h, w = passable.shape
    labels = np.full((h, w), -1)
    label = 0
    for y in range(h):
        for x in range(w):
            if passable[y, x] and labels[y, x] < 0:
                stack = [(x, y)]
                labels[y, x] = label
                while stack:
                    cx, cy = stack.pop()
                    for nx, ny in ((cx + 1, cy), (cx - 1, cy), (cx, cy + 1), (cx, cy - 1)):
                        if 0 <= nx < w and 0 <= ny < h and passable[ny, nx] and labels[ny, nx] < 0:
                            labels[ny, nx] = label
                            stack.append((nx, ny))
                label += 1
    return labels


def same_partition(a: np.ndarray, b: np.ndarray) -> bool:
    if not np.array_equal(a < 0, b < 0):
        return False
    pairs = set(zip(a[a >= 0].tolist(), b[b >= 0].tolist()))
    return len(pairs) == len(set(a[a >= 0].tolist())) == len(set(b[b >= 0].tolist()))


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 16), st.integers(1, 16), st.integers(0, 2**32 - 1), st.floats(0.0, 1.0))
def test_region_labels_match_a_flood_fill(h, w, seed, density):
    passable = np.random.default_rng(seed).random((h, w)) >= density
    labels = _kernels.label_regions(padded(passable), w + 2).reshape(h + 2, w + 2)
    assert (labels[0] == -1).all() and (labels[-1] == -1).all() and (labels[:, 0] == -1).all()
    assert same_partition(labels[1:-1, 1:-1], reference_regions(passable))
    assert labels.max() + 1 == reference_regions(passable).max() + 1   # labels are 0..regions-1
    # numbered in the raster order of each region's first cell, as the flood fill numbers them
    np.testing.assert_array_equal(labels[1:-1, 1:-1], reference_regions(passable))


@pytest.mark.parametrize("seed", range(4))
def test_region_labels_on_larger_maps_with_rooms_and_corridors(seed):
    rng = np.random.default_rng(seed)
    passable = np.ones((120, 90), bool)
    for _ in range(40):   # walls of random length and direction: U shapes, rooms, dead ends
        y, x, length = int(rng.integers(0, 120)), int(rng.integers(0, 90)), int(rng.integers(3, 60))
        if rng.random() < 0.5:
            passable[y, x:x + length] = False
        else:
            passable[y:y + length, x] = False
    passable &= rng.random(passable.shape) > 0.05
    labels = _kernels.label_regions(padded(passable), 92).reshape(122, 92)
    np.testing.assert_array_equal(labels[1:-1, 1:-1], reference_regions(passable))


def test_enter_costs_follow_eq_25():
    distances = np.array([[0.0, 0.1, 0.15], [0.2, 0.35, np.inf]])
    costs = _kernels.enter_costs(distances, 0.1, 0.3, 2.0).reshape(4, 5)[1:-1, 1:-1]
    expected = [[np.inf, np.inf, (0.3 - 0.15) ** 2], [(0.3 - 0.2) ** 2, 0.0, 0.0]]
    np.testing.assert_allclose(costs, expected, rtol=1e-12)
    zero_exponent = _kernels.enter_costs(distances, 0.1, 0.3, 0.0).reshape(4, 5)[1:-1, 1:-1]
    assert zero_exponent[0, 2] == 1.0 and zero_exponent[1, 1] == 0.0   # (md - od)^0 = 1 only where od < md



@pytest.mark.parametrize("seed", range(6))
def test_enter_costs_match_reference_cell_by_cell(seed):
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(1, 30)), int(rng.integers(1, 30))
    distances = rng.choice([0.0, 0.05, 0.1, 0.3, np.inf, np.nan], (h, w))
    uniform = rng.random((h, w)) < 0.5
    distances[uniform] = rng.uniform(0, 1.0, uniform.sum())
    radius, md, exponent = 0.1, float(rng.choice([0.3, 0.5])), float(rng.choice([0.0, 1.0, 2.0, 1.7]))
    expected = np.full((h + 2, w + 2), np.inf)
    for y in range(h):
        for x in range(w):
            d = distances[y, x]
            if d > radius:
                expected[y + 1, x + 1] = (md - d) ** exponent if d < md else 0.0
    np.testing.assert_array_equal(_kernels.enter_costs(distances, radius, md, exponent), expected.ravel())

def reference_cost(passable: np.ndarray, enter: np.ndarray, start, goal, eight: bool, mpc: float) -> float:
    """Dijkstra over cells: a move costs its length plus the cost of the cell entered; diagonal moves
    need both side cells passable."""
    h, w = passable.shape
    best = {start: 0.0}
    heap = [(0.0, start)]
    moves = [(1, 0), (-1, 0), (0, 1), (0, -1)] + ([(1, 1), (1, -1), (-1, 1), (-1, -1)] if eight else [])
    while heap:
        g, (x, y) = heapq.heappop(heap)
        if (x, y) == goal:
            return g
        if g > best[(x, y)]:
            continue
        for dx, dy in moves:
            nx, ny = x + dx, y + dy
            if not (0 <= nx < w and 0 <= ny < h and passable[ny, nx]):
                continue
            if dx and dy and not (passable[y, nx] and passable[ny, x]):
                continue
            ng = g + math.hypot(dx, dy) * mpc + enter[ny, nx]
            if ng < best.get((nx, ny), math.inf):
                best[(nx, ny)] = ng
                heapq.heappush(heap, (ng, (nx, ny)))
    return math.inf


def run_search(passable, enter, start, goal, eight, octile, mpc):
    h, w = passable.shape
    flat = padded(passable, enter)
    n = flat.size
    work = dict(g=np.empty(n), parent=np.empty(n, np.int32), pos=np.empty(n, np.int32),
                stamp=np.zeros(n, np.int32), heap_f=np.empty(n), heap_n=np.empty(n, np.int32))
    s = (start[1] + 1) * (w + 2) + start[0] + 1
    g = (goal[1] + 1) * (w + 2) + goal[0] + 1
    found, cost, expanded = _kernels.astar_search(flat, w + 2, s, g, eight, octile, mpc, work["g"], work["parent"],
                                                  work["pos"], work["stamp"], 1, work["heap_f"], work["heap_n"])
    cells = _kernels.trace_path(work["parent"], g) if found else np.zeros(0, np.int64)
    return found, cost, expanded, [(c % (w + 2) - 1, c // (w + 2) - 1) for c in cells.tolist()]


@settings(max_examples=80, deadline=None)
@given(st.integers(2, 14), st.integers(2, 14), st.integers(0, 2**32 - 1), st.floats(0.0, 0.45), st.booleans())
def test_astar_cost_is_optimal_and_its_path_is_made_of_legal_moves(h, w, seed, density, eight):
    rng = np.random.default_rng(seed)
    passable = rng.random((h, w)) >= density
    enter = np.where(rng.random((h, w)) < 0.5, rng.random((h, w)) * 0.2, 0.0)
    cells = np.argwhere(passable)
    if len(cells) < 2:
        return
    (sy, sx), (gy, gx) = cells[rng.integers(len(cells))], cells[rng.integers(len(cells))]
    start, goal = (int(sx), int(sy)), (int(gx), int(gy))
    expected = reference_cost(passable, enter, start, goal, eight, 0.05)
    found, cost, _expanded, path = run_search(passable, enter, start, goal, eight, eight, 0.05)
    assert found == math.isfinite(expected)
    if not found:
        return
    assert cost == pytest.approx(expected, rel=1e-6)
    assert path[0] == start and path[-1] == goal
    total = 0.0
    for (x0, y0), (x1, y1) in zip(path, path[1:]):
        dx, dy = x1 - x0, y1 - y0
        assert max(abs(dx), abs(dy)) == 1 and (eight or abs(dx) + abs(dy) == 1)
        assert passable[y1, x1] and (not (dx and dy) or (passable[y0, x1] and passable[y1, x0]))
        total += math.hypot(dx, dy) * 0.05 + enter[y1, x1]
    assert total == pytest.approx(cost, rel=1e-9)


def test_astar_with_the_manhattan_heuristic_on_8_connected_moves_still_reaches_the_goal():
    passable = np.ones((10, 10), bool)
    passable[5, 1:] = False
    found, _cost, _expanded, path = run_search(passable, np.zeros((10, 10)), (9, 9), (9, 0), True, False, 1.0)
    assert found and path[0] == (9, 9) and path[-1] == (9, 0)


def test_astar_reuses_its_work_arrays_across_generations():
    passable = np.ones((6, 6), bool)
    flat = padded(passable)
    n = flat.size
    g, parent, pos, stamp = np.empty(n), np.empty(n, np.int32), np.empty(n, np.int32), np.zeros(n, np.int32)
    heap_f, heap_n = np.empty(n), np.empty(n, np.int32)
    results = []
    for generation, goal in ((1, 8 * 6 + 6), (2, 8 + 1), (3, 8 * 6 + 6)):
        results.append(_kernels.astar_search(flat, 8, 8 + 1, goal, False, False, 1.0, g, parent, pos, stamp,
                                             generation, heap_f, heap_n)[:2])
    assert results[0] == results[2] == (True, 10.0) and results[1] == (True, 0.0)


def touched_cells(x0, y0, x1, y1) -> set[tuple[int, int]]:
    """Cells whose square the segment crosses over a positive length (Liang-Barsky clipping), plus the
    cells of its ends."""
    cells = {(math.floor(x0), math.floor(y0)), (math.floor(x1), math.floor(y1))}
    dx, dy = x1 - x0, y1 - y0
    for i in range(math.floor(min(x0, x1)) - 1, math.floor(max(x0, x1)) + 2):
        for j in range(math.floor(min(y0, y1)) - 1, math.floor(max(y0, y1)) + 2):
            t0, t1 = 0.0, 1.0
            for p, q in ((-dx, x0 - i), (dx, i + 1 - x0), (-dy, y0 - j), (dy, j + 1 - y0)):
                if p == 0:
                    if q < 0:
                        t0, t1 = 1.0, 0.0
                elif p < 0:
                    t0 = max(t0, q / p)
                else:
                    t1 = min(t1, q / p)
            if t1 - t0 > 1e-9:
                cells.add((i, j))
    return cells


def passes_near_a_lattice_point(x0, y0, x1, y1, tolerance=1e-6) -> bool:
    """Whether a segment (or an end) lies within `tolerance` of a grid line crossing, where which cells it
    touches is a convention (tested on its own below)."""
    if any(abs(v - round(v)) < tolerance for v in (x0, y0, x1, y1)):
        return True
    for a0, b0, a1, b1 in ((x0, y0, x1, y1), (y0, x0, y1, x1)):
        if a1 != a0:
            for a in range(math.ceil(min(a0, a1)), math.floor(max(a0, a1)) + 1):
                b = b0 + (b1 - b0) * (a - a0) / (a1 - a0)
                if abs(b - round(b)) < tolerance:
                    return True
    return False


def clear(clearance, x0, y0, x1, y1, radius) -> bool:
    return _kernels.segment_cost(clearance, x0, y0, x1, y1, radius, 0.0, 1.0, 1.0) < np.inf


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([0.02, 1.0, 14.0]))
def test_segment_cost_matches_the_cells_a_segment_crosses(seed, reach):
    rng = np.random.default_rng(seed)
    clearance = rng.random((12, 12))
    x0, y0 = rng.uniform(-1.0, 13.0, 2)   # random reals: (almost) never through a lattice point
    x1, y1 = np.clip([x0, y0] + rng.uniform(-reach, reach, 2), -1.0, 13.0)
    assume(not passes_near_a_lattice_point(x0, y0, x1, y1))
    cells = touched_cells(x0, y0, x1, y1)
    safe = all(0 <= i < 12 and 0 <= j < 12 and clearance[j, i] > 0.2 for i, j in cells)
    assert clear(clearance, x0, y0, x1, y1, 0.2) == safe
    cost = _kernels.segment_cost(clearance, x0, y0, x1, y1, 0.2, 0.7, 2.0, 0.05)
    if safe:   # the length inside each cell times (metres per cell + eq-25 cost), summed
        expected = sum(inside_length(x0, y0, x1, y1, i, j) * (0.05 + max(0.7 - clearance[j, i], 0.0) ** 2)
                       for i, j in cells)
        assert cost == pytest.approx(expected, rel=1e-9, abs=1e-12)
    else:
        assert cost == np.inf


def inside_length(x0, y0, x1, y1, i, j) -> float:
    """Length of the segment inside the square of cell (i, j)."""
    dx, dy = x1 - x0, y1 - y0
    t0, t1 = 0.0, 1.0
    for p, q in ((-dx, x0 - i), (dx, i + 1 - x0), (-dy, y0 - j), (dy, j + 1 - y0)):
        if p == 0:
            if q < 0:
                return 0.0
        elif p < 0:
            t0 = max(t0, q / p)
        else:
            t1 = min(t1, q / p)
    return max(t1 - t0, 0.0) * math.hypot(dx, dy)


def test_segment_through_a_corner_checks_both_side_cells():
    clearance = np.ones((3, 3))
    clearance[0, 1] = clearance[1, 0] = 0.0   # a diagonal gap between cells (1, 0) and (0, 1)
    assert not clear(clearance, 0.5, 0.5, 1.5, 1.5, 0.5)
    clearance[0, 1] = 1.0
    assert not clear(clearance, 0.5, 0.5, 1.5, 1.5, 0.5)
    clearance[1, 0] = 1.0
    assert clear(clearance, 0.5, 0.5, 2.5, 2.5, 0.5)
    assert _kernels.segment_cost(clearance, 0.5, 0.5, 2.5, 2.5, 0.5, 0.0, 1.0, 1.0) == pytest.approx(2 * math.sqrt(2))


def test_polyline_cost_covers_single_points_and_every_segment():
    clearance = np.ones((4, 4))
    clearance[3, 0] = 0.0
    def cost(xs, ys):
        return _kernels.polyline_cost(clearance, np.array(xs), np.array(ys), 0.5, 0.0, 1.0, 1.0)

    assert cost([1.5], [1.5]) == 0.0 and cost([0.5], [3.5]) == np.inf and cost([5.0], [0.5]) == np.inf
    assert cost([0.5, 3.5, 3.5], [0.5, 0.5, 3.5]) == pytest.approx(6.0)
    assert cost([0.5, 3.5, 0.5], [0.5, 0.5, 3.5]) == np.inf   # the second segment ends in the blocked cell


L_X = np.array([0, 1, 2, 3, 4, 4, 4, 4, 4])   # an L-shaped run of cells: (0,0)..(4,0), then (4,1)..(4,4)
L_Y = np.array([0, 0, 0, 0, 0, 1, 2, 3, 4])


def simplify(clearance, max_cost_distance=0.0):
    return _kernels.simplify_path(L_X, L_Y, L_X + 0.5, L_Y + 0.5, clearance, 0.5, max_cost_distance, 1.0,
                                  1.0).tolist()


def test_simplify_keeps_the_ends_and_the_turn_where_a_shortcut_would_cut_a_corner():
    clearance = np.full((5, 5), 1.0)
    clearance[1:, :4] = 0.0
    assert simplify(clearance) == [0, 4, 8]
    clearance[:] = 1.0   # nothing in the way: one straight segment
    assert simplify(clearance) == [0, 8]


def test_simplify_takes_a_shortcut_only_when_it_costs_no_more_than_the_path():
    clearance = np.full((5, 5), 3.0)
    clearance[1:4, 1:4] = 0.6   # safe (radius 0.5) but near obstacles: eq-25 cost 2.4 a cell below md = 3
    assert simplify(clearance, max_cost_distance=3.0) == [0, 4, 8]
    assert simplify(clearance, max_cost_distance=0.0) == [0, 8]   # no obstacle cost: shorter is better


def test_nearest_labelled_cell_matches_a_search_of_the_window():
    rng = np.random.default_rng(11)
    for _ in range(40):
        passable = rng.random((9, 9)) < 0.3
        labels = _kernels.label_regions(padded(passable), 11)
        clearance = rng.integers(0, 3, (9, 9)).astype(float)
        i, j = rng.integers(0, 9, 2)
        radius = float(rng.uniform(0, 4))
        candidates = [((x - i) ** 2 + (y - j) ** 2, -clearance[y, x], y, x) for y in range(9) for x in range(9)
                      if passable[y, x] and (x - i) ** 2 + (y - j) ** 2 <= radius ** 2 + 1e-6]
        expected = (min(candidates)[3], min(candidates)[2]) if candidates else (-1, -1)
        assert _kernels.nearest_labelled_cell(labels, 11, i, j, radius, -1, clearance) == expected


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("unknown_is_obstacle", [True, False])
def test_update_obstacle_tiles_matches_reference(seed, unknown_is_obstacle):
    rng = np.random.default_rng(seed)
    h, w, tile = int(rng.integers(1, 40)), int(rng.integers(1, 40)), int(rng.integers(1, 9))
    cells = rng.choice(np.array([-128, -1, 0, 1, 127], np.int8), (h, w))
    obstacle = rng.random((h, w)) < 0.5
    before = obstacle.copy()
    dirty = np.zeros((-(-h // tile), -(-w // tile)), bool)
    flipped = _kernels.update_obstacle_tiles(cells, unknown_is_obstacle, obstacle, tile, dirty)
    expected = cells >= 0 if unknown_is_obstacle else cells > 0
    np.testing.assert_array_equal(obstacle, expected)
    changed = expected != before
    assert flipped == changed.sum()
    expected_dirty = np.zeros_like(dirty)
    for j, i in zip(*np.nonzero(changed)):
        expected_dirty[j // tile, i // tile] = True
    np.testing.assert_array_equal(dirty, expected_dirty)


def reference_tile_groups(dirty: np.ndarray, join: int) -> list[tuple[int, int, int, int]]:
    """(first row, last row, first column, last column) of each group of dirty tiles at most `join` apart."""
    seen, groups = np.zeros(dirty.shape, bool), []
    for start in zip(*np.nonzero(dirty)):
        if seen[start]:
            continue
        seen[start] = True
        stack, members = [start], []
        while stack:
            r, c = stack.pop()
            members.append((r, c))
            for rr in range(max(r - join, 0), min(r + join + 1, dirty.shape[0])):
                for cc in range(max(c - join, 0), min(c + join + 1, dirty.shape[1])):
                    if dirty[rr, cc] and not seen[rr, cc]:
                        seen[rr, cc] = True
                        stack.append((rr, cc))
        rows, cols = np.array(members).T
        groups.append((rows.min(), rows.max(), cols.min(), cols.max()))
    return groups


@pytest.mark.parametrize("seed", range(8))
def test_tile_group_bounds_match_a_flood_fill(seed):
    rng = np.random.default_rng(seed)
    dirty = rng.random((int(rng.integers(1, 25)), int(rng.integers(1, 25)))) < rng.uniform(0, 0.3)
    join = int(rng.integers(0, 4))
    bounds = np.empty((dirty.size, 4), np.int64)
    count = _kernels.tile_group_bounds(dirty, join, bounds)
    assert [tuple(b) for b in bounds[:count].tolist()] == reference_tile_groups(dirty, join)


@pytest.mark.parametrize("seed", range(4))
def test_capped_roots_match_numpy_into_a_window(seed):
    rng = np.random.default_rng(seed)
    squared = rng.choice([0.0, 1.0, 2.0, 400.0, 401.0, np.inf], (13, 17))
    mixed = rng.random(squared.shape) < 0.5
    squared[mixed] = rng.integers(0, 900, mixed.sum())
    out = np.full((20, 30), -1.0)
    _kernels.capped_roots(squared, 0.05, 1.0, out[3:16, 5:22])
    np.testing.assert_array_equal(out[3:16, 5:22], np.minimum(np.sqrt(squared) * 0.05, 1.0))
    out[3:16, 5:22] = -1.0
    assert (out == -1.0).all()
