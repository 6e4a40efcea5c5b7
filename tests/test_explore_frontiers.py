"""Frontiers against a slow, obvious reference on random and edge grids; goals, spans, the viewer's points."""

from __future__ import annotations

import math

import numpy as np
import pytest

from explore.frontier_masks import FrontierMasks
from explore.frontiers import (FrontierParams, find_frontiers, frontier_groups, frontier_mask, frontier_points,
                               shared_fraction)
from mbot.grid import OccupancyGrid

SIDES = ((1, 0), (-1, 0), (0, 1), (0, -1))


def slow_mask(cells):
    h, w = cells.shape
    return np.array([[cells[r, c] < 0 and any(0 <= r + dr < h and 0 <= c + dc < w and cells[r + dr, c + dc] == 0
                                               for dr, dc in SIDES) for c in range(w)] for r in range(h)], bool)


def slow_groups(cells):
    """8-connected groups by breadth-first search over Python sets, as sorted lists of (col, row)."""
    mask = slow_mask(cells)
    left = {(c, r) for r, c in zip(*np.nonzero(mask))}
    groups = []
    while left:
        seed = min(left, key=lambda cr: (cr[1], cr[0]))
        group, todo = {seed}, [seed]
        left.discard(seed)
        while todo:
            c, r = todo.pop()
            for dc in (-1, 0, 1):
                for dr in (-1, 0, 1):
                    if (c + dc, r + dr) in left:
                        left.discard((c + dc, r + dr))
                        group.add((c + dc, r + dr))
                        todo.append((c + dc, r + dr))
        groups.append(sorted(group, key=lambda cr: (cr[1], cr[0])))
    return groups


def slow_open(cells, c, r):
    h, w = cells.shape
    return not any(cells[rr, cc] > 0 for rr in range(max(r - 1, 0), min(r + 2, h)) for cc in range(max(c - 1, 0), min(c + 2, w)))


def slow_sees_reachable(cells, reachable, group):
    """Whether the free component (8-connected) of the group's cells has a cell with a reachable cell among
    itself and its eight neighbours, by breadth-first search over a Python set."""
    h, w = cells.shape
    component, todo = {group[0]}, [group[0]]
    while todo:
        c, r = todo.pop()
        for dc in (-1, 0, 1):
            for dr in (-1, 0, 1):
                cc, rr = c + dc, r + dr
                if 0 <= cc < w and 0 <= rr < h:
                    if reachable[rr, cc]:
                        return True
                    if cells[rr, cc] < 0 and (cc, rr) not in component:
                        component.add((cc, rr))
                        todo.append((cc, rr))
    return False


def slow_goal(reachable, search_cells, cx, cy, group):
    """The goal cell by brute force over every reachable cell: nearest the centroid (cell units), within the
    search radius of its cell; else nearest one of the group's cells, as far; else None."""
    h, w = reachable.shape
    ci, cj = math.floor(cx), math.floor(cy)
    near_centroid = [((i + 0.5 - cx) ** 2 + (j + 0.5 - cy) ** 2, j, i) for j in range(h) for i in range(w)
                     if reachable[j, i] and (i - ci) ** 2 + (j - cj) ** 2 <= search_cells ** 2]
    if near_centroid:
        return min(near_centroid)[2:0:-1]
    near_cells = [(min((i - c) ** 2 + (j - r) ** 2 for c, r in group), j, i) for j in range(h) for i in range(w)
                  if reachable[j, i]]
    near_cells = [d for d in near_cells if d[0] <= search_cells ** 2]
    return min(near_cells)[2:0:-1] if near_cells else None


def slow_frontiers(grid, reachable, min_span_m, search_cells):
    """(centroid, span, goal) of each counted group (open cells span enough, free cells join it to a
    reachable one), goal by brute force over every reachable cell."""
    out = []
    mpc = grid.meters_per_cell
    for group in slow_groups(grid.cells):
        opened = [(c, r) for c, r in group if slow_open(grid.cells, c, r)]
        if not opened:
            continue
        cols = [c for c, _ in opened]
        rows = [r for _, r in opened]
        span = math.hypot(max(cols) - min(cols) + 1, max(rows) - min(rows) + 1) * mpc
        if span < min_span_m or not slow_sees_reachable(grid.cells, reachable, group):
            continue
        cx, cy = sum(cols) / len(cols) + 0.5, sum(rows) / len(rows) + 0.5
        best = slow_goal(reachable, search_cells, cx, cy, group)
        goal = None if best is None else grid.cell_center(*best)
        out.append(((grid.origin_x_m + cx * mpc, grid.origin_y_m + cy * mpc), span, goal))
    return out


def random_cells(rng, shape):
    """Blobs of free, unknown and occupied cells (frontiers of every size), plus salt noise."""
    h, w = shape
    cells = np.zeros(shape, np.int8)
    for _ in range(rng.integers(1, 6)):
        r, c = rng.integers(0, h), rng.integers(0, w)
        cells[max(0, r - rng.integers(0, 12)):r + rng.integers(1, 12),
              max(0, c - rng.integers(0, 12)):c + rng.integers(1, 12)] = rng.choice([-128, -5, -1, 3, 127])
    noise = rng.random(shape) < 0.05
    cells[noise] = rng.choice(np.array([-20, 0, 20], np.int8), size=int(noise.sum()))
    return cells


EDGE_GRIDS = {
    "one unknown cell": np.zeros((1, 1), np.int8),
    "one free cell": np.full((1, 1), -1, np.int8),
    "all free": np.full((5, 7), -10, np.int8),
    "all occupied": np.full((5, 7), 10, np.int8),
    "free row over unknown": np.vstack([np.full((1, 9), -1, np.int8), np.zeros((1, 9), np.int8)]),
    "checkerboard": np.where((np.arange(8)[:, None] + np.arange(8)) % 2 == 0, -1, 0).astype(np.int8),
    "extremes": np.array([[-128, 0, 127], [0, -128, 0], [127, 0, -128]], np.int8),
}


@pytest.mark.parametrize("name", sorted(EDGE_GRIDS))
def test_edge_grids_match_the_reference(name):
    cells = EDGE_GRIDS[name]
    assert np.array_equal(frontier_mask(cells), slow_mask(cells))
    assert [sorted(map(tuple, g.tolist()), key=lambda cr: (cr[1], cr[0])) for g in frontier_groups(cells)] == \
        slow_groups(cells)


def test_edge_grid_values():
    assert not frontier_mask(EDGE_GRIDS["all free"]).any()           # the grid's edge is no frontier
    assert len(frontier_groups(EDGE_GRIDS["checkerboard"])) == 1       # diagonal neighbours join (8-connected)
    assert len(frontier_groups(EDGE_GRIDS["extremes"])) == 1
    assert frontier_groups(np.zeros((0, 0), np.int8)) == []


@pytest.mark.parametrize("shape", [(1, 40), (40, 1), (23, 31), (64, 48)])
def test_random_grids_match_the_reference(shape):
    rng = np.random.default_rng(shape[0] * 1000 + shape[1])
    for _ in range(6):
        cells = random_cells(rng, shape)
        assert np.array_equal(frontier_mask(cells), slow_mask(cells))
        groups = [sorted(map(tuple, g.tolist()), key=lambda cr: (cr[1], cr[0])) for g in frontier_groups(cells)]
        assert groups == slow_groups(cells)
        grid = OccupancyGrid(cells, -1.0, 0.5, 0.05)
        reachable = rng.random(shape) < 0.1
        for min_span, search in ((0.3, 20), (0.0, 3), (0.15, 0)):
            got = find_frontiers(grid, reachable, FrontierParams(min_span, search))
            want = slow_frontiers(grid, reachable, min_span, search)
            assert len(got) == len(want)
            for f, (centroid, span, goal) in zip(got, want):
                assert f.centroid_m == pytest.approx(centroid) and f.span_m == pytest.approx(span)
                assert f.goal_m == (None if goal is None else pytest.approx(goal))
                assert f.blacklisted == (goal is None)


def test_span_and_goal_of_a_straight_frontier():
    """A room whose right part is unknown: one frontier along x = 1.0 m, 1 m long; its goal is the reachable
    cell nearest its centre, and a frontier shorter than min_span does not count."""
    cells = np.zeros((40, 60), np.int8)
    cells[9:31, 4:21] = 100                      # walls on three sides ...
    cells[10:30, 5:21] = -50                     # ... of a free room open to the right: frontier column 20
    grid = OccupancyGrid(cells, 0.0, 0.0, 0.05)
    reachable = np.zeros(cells.shape, bool)
    reachable[12:28, 7:15] = True                # safe cells well inside the room
    [f] = find_frontiers(grid, reachable)
    assert sorted(f.cells[:, 1]) == list(range(10, 30)) and set(f.cells[:, 0]) == {20}
    assert f.span_m == pytest.approx(math.hypot(1, 18) * 0.05)    # the end cells touch the walls
    assert f.centroid_m == pytest.approx((20.5 * 0.05, 20.0 * 0.05))
    assert f.goal_m == pytest.approx(grid.cell_center(14, 19))  # nearest reachable; the tie goes to the lower row
    assert not find_frontiers(grid, reachable, FrontierParams(min_span_m=0.91))
    assert find_frontiers(grid, np.zeros(cells.shape, bool)) == []   # nothing reachable: nothing looks into it


def test_cells_hugging_a_wall_do_not_count():
    """A strip of free cells inside a wall (left by grazing rays) looks into no open space: no frontier. A
    doorway's two end cells touch the door frame: its span is that of the cells between."""
    cells = np.full((30, 30), -50, np.int8)
    cells[:, 10:14] = 100                          # a wall ...
    cells[5:25, 11] = -3                           # ... with free cells left inside it ...
    cells[5:25, 12] = 0                            # ... beside never-seen ones
    grid = OccupancyGrid(cells, 0.0, 0.0, 0.05)
    reachable = np.ones(cells.shape, bool)
    assert frontier_mask(cells)[5:25, 11].all() and find_frontiers(grid, reachable) == []
    assert frontier_points(grid).shape == (0, 2)
    door = np.full((30, 30), -50, np.int8)
    door[:, 15:] = 0
    door[:10, 14] = door[20:, 14] = 100            # the frontier is the doorway: rows 10..19 of column 14
    [f] = find_frontiers(OccupancyGrid(door, 0.0, 0.0, 0.05), reachable)
    assert len(f.cells) == 10 and f.span_m == pytest.approx(math.hypot(1, 8) * 0.05)


def test_shared_fraction_tells_the_same_frontier_on_a_newer_map():
    a = np.column_stack((np.full(10, 1.025), 0.025 + 0.05 * np.arange(10)))
    assert shared_fraction(a, a, 0.05) == 1.0
    assert shared_fraction(a, a + [0.1, 0.0], 0.05, reach_cells=2) == 1.0      # moved by two cells
    assert shared_fraction(a, a + [0.15, 0.0], 0.05, reach_cells=2) == 0.0
    assert shared_fraction(a, a[:5], 0.05, reach_cells=0) == 0.5               # half of it is gone
    assert shared_fraction(a, a[:5] - [3.0, 0.0], 0.05) == 0.0 and shared_fraction(a[:0], a, 0.05) == 0.0
    assert shared_fraction(-a, -a, 0.05) == 1.0                                # negative coordinates


@pytest.mark.parametrize("seed", range(20))
def test_shared_fraction_matches_a_cell_by_cell_reference(seed):
    rng = np.random.default_rng(seed)
    spread = (0.5, 1.0, 4.0)[seed % 3]                  # near, overlapping, and often apart
    a = rng.uniform(-1, 1, (rng.integers(1, 30), 2)) * [spread, 1.0]
    b = rng.uniform(-1, 1, (rng.integers(1, 30), 2)) * [1.0, spread] + rng.uniform(-0.3, 0.3, 2)
    reach = int(seed % 3)
    cell = lambda p: np.floor(p / 0.05).astype(int)  # noqa: E731
    near = [any(np.abs(cell(p) - cell(q)).max() <= reach for q in b) for p in a]
    assert shared_fraction(a, b, 0.05, reach) == pytest.approx(np.mean(near), abs=1e-12)


def test_goal_search_radius_is_respected():
    cells = np.zeros((50, 50), np.int8)
    cells[:, 40:] = -1                                    # frontier: column 40
    grid = OccupancyGrid(cells, 0.0, 0.0, 0.05)
    reachable = np.zeros(cells.shape, bool)
    reachable[25, 45] = True                              # 5 cells from the frontier's centre
    assert find_frontiers(grid, reachable, FrontierParams(goal_search_cells=5))[0].goal_m == grid.cell_center(45, 25)
    assert find_frontiers(grid, reachable, FrontierParams(goal_search_cells=4))[0].goal_m is None


def test_bad_input_is_refused_clearly():
    with pytest.raises(ValueError, match="int8"):
        frontier_mask(np.zeros((3, 3), np.int32))
    grid = OccupancyGrid(np.zeros((3, 3), np.int8), 0.0, 0.0, 0.05)
    with pytest.raises(ValueError, match="bool mask"):
        find_frontiers(grid, np.zeros((2, 2), bool))
    with pytest.raises(ValueError):
        FrontierParams(min_span_m=-1)


def test_viewer_points_are_the_counted_frontiers_cells():
    cells = np.zeros((30, 30), np.int8)
    cells[5:25, 5:15] = -1          # a big frontier ring around this block
    cells[2, 20:22] = -1            # a two-cell frontier: too small to count
    grid = OccupancyGrid(cells, 1.0, 2.0, 0.1)
    points = frontier_points(grid)
    mask = frontier_mask(cells)
    mask[2, 20:22] = False
    rows, cols = np.nonzero(mask)
    assert sorted(map(tuple, points.round(6).tolist())) == \
        sorted(zip((1.0 + (cols + 0.5) * 0.1).round(6).tolist(), (2.0 + (rows + 0.5) * 0.1).round(6).tolist()))
    assert frontier_points(OccupancyGrid(np.full((4, 4), -1, np.int8), 0.0, 0.0, 0.1)).shape == (0, 2)


@pytest.mark.parametrize("seed", range(8))
def test_group_labels_and_open_bounds_match_the_reference(seed):
    from explore import _kernels
    rng = np.random.default_rng(seed)
    cells = random_cells(rng, (30, 37))
    mask = slow_mask(cells)
    open_mask = mask & np.array([[slow_open(cells, c, r) for c in range(37)] for r in range(30)], bool)
    labels = np.full(cells.shape, -1, np.int32)
    count, stats = _kernels.label_8_connected(mask, open_mask, np.flatnonzero(mask), labels)
    groups = slow_groups(cells)
    assert count == len(groups) and (labels >= 0).sum() == mask.sum()
    for label, group in enumerate(groups):   # in order of their first cell
        assert {(c, r) for c, r in group} == {(c, r) for r, c in zip(*np.nonzero(labels == label))}
        opened = [(c, r) for c, r in group if open_mask[r, c]]
        assert stats[label, 0] == len(opened)
        if opened:
            cols, rows = zip(*opened)
            assert stats[label, 1:].tolist() == [min(cols), max(cols), min(rows), max(rows)]


def test_free_cells_walled_off_from_the_robot_are_no_frontier():
    """A noisy map's free cells outside a room's two-cell wall, beside the never-seen outside, and a solid
    block's interior reached by a free strip inside its wall, are joined to no reachable cell by free cells:
    no frontier. A doorway in the same wall is one, and so are the free cells once a gap joins them."""
    cells = np.zeros((60, 60), np.int8)
    cells[10:50, 10:50] = 100                     # the room's walls, two cells thick ...
    cells[12:48, 12:48] = -50                     # ... around its free floor
    cells[8, 15:40] = -20                         # free cells left beyond the south wall, beside unknown
    cells[30:40, 30:40] = 100                     # a solid block in the room ...
    cells[32:38, 32:38] = 0                       # ... never seen inside ...
    cells[32:38, 31] = -20                        # ... with a free strip inside its west face
    grid = OccupancyGrid(cells, 0.0, 0.0, 0.05)
    reachable = np.zeros(cells.shape, bool)
    reachable[15:28, 15:45] = True
    strip = frontier_mask(cells)
    assert strip[8, 15:40].all() and strip[32:38, 31].all()        # frontier cells, ...
    assert find_frontiers(grid, reachable) == []                     # ... but walled off
    door = cells.copy()
    door[9:12, 20:30] = -50                       # a doorway in the south wall: the free cells beyond join
    [f] = find_frontiers(OccupancyGrid(door, 0.0, 0.0, 0.05), reachable)
    assert set(range(15, 40)) <= set(f.cells[f.cells[:, 1] == 8, 0]) and f.goal_m is not None


def test_goal_falls_back_to_the_cell_nearest_the_frontiers_cells():
    """A frontier bent round a wall's end has its centroid behind the wall, far from every reachable cell:
    its goal is the reachable cell nearest one of its own cells."""
    cells = np.zeros((60, 60), np.int8)
    cells[:, :31] = -50                           # free to the west; its east edge (column 30) is frontier ...
    cells[25:35, 10:31] = 100                     # ... and a wall sticks out from it, hiding its middle
    grid = OccupancyGrid(cells, 0.0, 0.0, 0.05)
    reachable = np.zeros(cells.shape, bool)
    reachable[2:6, 2:24] = True                   # the robot's corner, far from the frontier's centroid
    fronts = find_frontiers(grid, reachable, FrontierParams(goal_search_cells=10))
    south = [f for f in fronts if f.cells[:, 1].max() < 25]
    assert len(south) == 1 and south[0].goal_m == grid.cell_center(23, 5)   # nearest to cell (30, 5)...(30, 0)
    north = [f for f in fronts if f.cells[:, 1].min() >= 35]
    assert len(north) == 1 and north[0].goal_m is None    # more than 10 cells from any reachable cell


@pytest.mark.parametrize("seed", range(10))
def test_nearest_cell_to_cells_matches_the_reference(seed):
    from explore import _kernels
    rng = np.random.default_rng(seed)
    h, w = rng.integers(1, 30, 2)
    mask = rng.random((h, w)) < (0.002, 0.02, 0.2)[seed % 3]
    n = int(rng.integers(1, 8))
    cols, rows = rng.integers(-3, w + 3, n), rng.integers(-3, h + 3, n)
    radius = int(rng.integers(0, 12))
    candidates = [((i - c) ** 2 + (j - r) ** 2, j, i) for j in range(h) for i in range(w) if mask[j, i]
                  for c, r in zip(cols, rows) if (i - c) ** 2 + (j - r) ** 2 <= radius ** 2]
    want = min(candidates)[2:0:-1] if candidates else (-1, -1)
    assert _kernels.nearest_cell_to_cells(mask, cols.astype(np.int64), rows.astype(np.int64), radius) == want


@pytest.mark.parametrize("seed", range(8))
def test_masks_redone_where_the_grid_changed_match_the_whole_grid(seed):
    """A sequence of grids, each changing a random patch of the last (and now and then nothing, every cell,
    or the shape), and of reachable masks changing now and then in a patch: the kept masks equal those of
    the whole grid, and the frontiers found with them (and the walled-off components kept) are those found
    afresh."""
    rng = np.random.default_rng(seed)
    shape = (int(rng.integers(1, 40)), int(rng.integers(1, 40))) if seed < 2 else (48 + seed, 60)
    masks = FrontierMasks()
    cells = random_cells(rng, shape)
    reachable = np.zeros((0, 0), bool)
    for step in range(40):
        if step % 9 == 8:
            shape = (shape[0] + 1, shape[1])
            cells = random_cells(rng, shape)
        elif step % 7 == 6:
            cells = random_cells(rng, shape)
        elif step % 5 != 4:
            cells = cells.copy()
            r, c = rng.integers(0, shape[0]), rng.integers(0, shape[1])
            patch = np.s_[r:r + rng.integers(1, 6), c:c + rng.integers(1, 6)]
            cells[patch] = rng.choice(np.array([-60, -1, 0, 0, 1, 60], np.int8), size=cells[patch].shape)
        mask, opened = masks.update(cells)
        want = slow_mask(cells)
        assert np.array_equal(mask, want)
        h, w = shape
        assert np.array_equal(opened, want & np.array([[slow_open(cells, c, r) for c in range(w)] for r in range(h)],
                                                      bool))
        grid = OccupancyGrid(cells, 0.0, 0.0, 0.05)
        if step % 3 == 0 or reachable.shape != shape:      # the reachable cells change now and then, in a patch
            if reachable.shape != shape:                    # on the larger grids, only in the west third
                reachable = (rng.random(shape) < 0.1) & (np.arange(shape[1]) < (shape[1] if seed < 2 else 20))
            else:
                reachable = reachable.copy()
            r, c = rng.integers(0, shape[0]), rng.integers(0, shape[1])
            reachable[r:r + rng.integers(1, 8), c:c + rng.integers(1, 8)] = rng.random() < 0.5
        fresh = find_frontiers(grid, reachable)
        kept = find_frontiers(grid, reachable, masks=masks)
        assert [(f.centroid_m, f.span_m, f.goal_m) for f in kept] == [(f.centroid_m, f.span_m, f.goal_m) for f in fresh]
