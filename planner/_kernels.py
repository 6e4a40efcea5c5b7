"""Numba kernels of the planner: entering costs, region labels, A*, segment checks.

Private: `planner.distance` and `planner.astar` check shapes and dtypes and call these on plain arrays.
The search kernels work on "padded" flat arrays: the grid with a one-cell border that is never passable,
so that a neighbour index never leaves the array and the inner loops need no bounds checks.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_SQRT2 = np.sqrt(2.0)
_TIE_BREAK = 1e-7  # relative weight added to the A* heuristic to break ties toward deeper nodes


@njit(cache=True, inline="always")
def _obstacle_cost(distance, max_cost_distance, exponent):
    """Eq 25: (md - od) ** dce where the obstacle distance od is below md, else 0."""
    return (max_cost_distance - distance) ** exponent if distance < max_cost_distance else 0.0


@njit(cache=True)
def enter_costs(distances, radius, max_cost_distance, exponent):
    """Padded flat cost of entering each cell: inf unless its obstacle distance is above `radius`,
    else eq 25's obstacle cost. Each cell is written once (the grid is large, the pass memory-bound)."""
    h, w = distances.shape
    width_p = w + 2
    out = np.empty((h + 2) * width_p)
    out[:width_p] = np.inf
    out[(h + 1) * width_p:] = np.inf
    for y in range(h):
        base = (y + 1) * width_p
        out[base] = np.inf
        out[base + w + 1] = np.inf
        for x in range(w):
            d = distances[y, x]
            out[base + 1 + x] = _obstacle_cost(d, max_cost_distance, exponent) if d > radius else np.inf
    return out


@njit(cache=True)
def capped_roots(squared, meters_per_cell, cap, out):
    """out = min(sqrt(squared) * meters_per_cell, cap) elementwise, (h, w) into `out` (which may be a window
    of a larger array): no temporaries."""
    h, w = squared.shape
    for y in range(h):
        for x in range(w):
            out[y, x] = min(np.sqrt(squared[y, x]) * meters_per_cell, cap)


@njit(cache=True)
def update_obstacle_tiles(cells, unknown_is_obstacle, obstacle, tile, dirty):
    """obstacle[j, i] = cell (i, j) is an obstacle (log-odds > 0, or >= 0 when unknown cells count as
    obstacles), in place over the whole grid; dirty[j // tile, i // tile] = True where a cell flipped.
    Returns the number of cells that flipped."""
    h, w = cells.shape
    lowest = 0 if unknown_is_obstacle else 1    # an obstacle's least log-odds (int8 cells)
    flipped = 0
    for j in range(h):
        for i in range(w):
            now = cells[j, i] >= lowest
            if now != obstacle[j, i]:
                obstacle[j, i] = now
                dirty[j // tile, i // tile] = True
                flipped += 1
    return flipped


@njit(cache=True)
def tile_group_bounds(dirty, join, out):
    """Groups of the True tiles of `dirty`, tiles at most `join` apart (in x and in y) in one group (a flood
    fill over the grid of tiles): out[g] = (first row, last row, first column, last column) of group g's
    tiles, the groups in the raster order of their first tile. Returns the number of groups."""
    tiles_h, tiles_w = dirty.shape
    seen = np.zeros((tiles_h, tiles_w), np.bool_)
    stack = np.empty(tiles_h * tiles_w, np.int64)
    groups = 0
    for t in range(tiles_h):
        for u in range(tiles_w):
            if not dirty[t, u] or seen[t, u]:
                continue
            seen[t, u] = True
            stack[0] = t * tiles_w + u
            top = 1
            r0, r1, c0, c1 = t, t, u, u
            while top > 0:
                top -= 1
                r = stack[top] // tiles_w
                c = stack[top] % tiles_w
                r0, r1, c0, c1 = min(r0, r), max(r1, r), min(c0, c), max(c1, c)
                for rr in range(max(r - join, 0), min(r + join + 1, tiles_h)):
                    for cc in range(max(c - join, 0), min(c + join + 1, tiles_w)):
                        if dirty[rr, cc] and not seen[rr, cc]:
                            seen[rr, cc] = True
                            stack[top] = rr * tiles_w + cc
                            top += 1
            out[groups, 0], out[groups, 1], out[groups, 2], out[groups, 3] = r0, r1, c0, c1
            groups += 1
    return groups


@njit(cache=True)
def _neighbour_tables(width_p, eight):
    """Offsets, step lengths (cells) and, for diagonal moves, the two side cells that must be passable."""
    count = 8 if eight else 4
    offsets = np.empty(count, np.int64)
    steps = np.empty(count, np.float64)
    side_a = np.zeros(count, np.int64)
    side_b = np.zeros(count, np.int64)
    offsets[0], offsets[1], offsets[2], offsets[3] = 1, -1, width_p, -width_p
    steps[:4] = 1.0
    if eight:
        k = 4
        for dy in (width_p, -width_p):
            for dx in (1, -1):
                offsets[k], steps[k], side_a[k], side_b[k] = dx + dy, _SQRT2, dx, dy
                k += 1
    return offsets, steps, side_a, side_b


@njit(cache=True)
def _find_root(parent, x):
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


@njit(cache=True)
def label_regions(enter_cost, width_p):
    """Connected regions of passable cells (finite `enter_cost`, padded layout); impassable cells get -1.

    4-connected regions, which are also the search's 8-connected ones: a diagonal move needs both side
    cells passable, so its two cells are joined through a side cell anyway. Regions are numbered 0, 1, ...
    in the raster order of their first cell. Two passes over runs of passable cells along the rows: each
    run takes a provisional label (a new one, or that of a cell above it), runs touching other labels above
    join them by union-find (a root is always the smallest label of its set, which is its region's first
    run's), then runs whose final label differs are filled again. Work per cell is a read and a fill; the
    union-find works per run.
    """
    n = enter_cost.size
    labels = np.full(n, -1, np.int32)
    most = n // 2 + 2                         # a run is followed by an impassable cell: at most n/2 + 1
    parent = np.empty(most, np.int32)
    run_start = np.empty(most, np.int64)
    run_end = np.empty(most, np.int64)
    run_label = np.empty(most, np.int32)
    runs = 0
    count = 0
    for row in range(width_p, n - width_p, width_p):
        i = row
        row_end = row + width_p
        while i < row_end:
            if enter_cost[i] == np.inf:
                i += 1
                continue
            start = i
            label = -1
            while i < row_end and enter_cost[i] != np.inf:
                up = labels[i - width_p]
                if up >= 0 and up != label:
                    if label < 0:
                        label = up
                    else:
                        a, b = _find_root(parent, label), _find_root(parent, up)
                        if a < b:
                            parent[b] = a
                        elif b < a:
                            parent[a] = b
                i += 1
            if label < 0:
                parent[count] = count
                label = count
                count += 1
            labels[start:i] = label
            run_start[runs], run_end[runs], run_label[runs] = start, i, label
            runs += 1
    compact = np.empty(count, np.int32)
    regions = 0
    for r in range(count):  # parents are smaller, so in this order each parent is already a root
        root = parent[parent[r]]
        parent[r] = root
        if root == r:
            compact[r] = regions
            regions += 1
    for k in range(runs):
        final = compact[parent[run_label[k]]]
        if final != run_label[k]:
            labels[run_start[k]:run_end[k]] = final
    return labels


@njit(cache=True, inline="always")
def _heuristic_cells(node, gx, gy, width_p, octile):
    dx = abs(node % width_p - gx)
    dy = abs(node // width_p - gy)
    if octile:
        return max(dx, dy) + (_SQRT2 - 1.0) * min(dx, dy)
    return float(dx + dy)


# The open list is a 4-ary min-heap of (key, cell) with each cell's place in `pos`, so a cell whose cost
# drops moves up in place (decrease-key). Four children a node: half the levels of a binary heap, with a
# node's children side by side in memory; searches run about 30% faster than with a binary heap.
_ARITY = 4


@njit(cache=True, inline="always")
def _sift_up(heap_f, heap_n, pos, i):
    f, node = heap_f[i], heap_n[i]
    while i > 0:
        parent = (i - 1) // _ARITY
        if heap_f[parent] <= f:
            break
        heap_f[i], heap_n[i] = heap_f[parent], heap_n[parent]
        pos[heap_n[i]] = i
        i = parent
    heap_f[i], heap_n[i] = f, node
    pos[node] = i


@njit(cache=True, inline="always")
def _sift_down(heap_f, heap_n, pos, i, size):
    f, node = heap_f[i], heap_n[i]
    while True:
        first = _ARITY * i + 1
        if first >= size:
            break
        best, best_f = first, heap_f[first]
        for child in range(first + 1, min(first + _ARITY, size)):
            if heap_f[child] < best_f:
                best, best_f = child, heap_f[child]
        if best_f >= f:
            break
        heap_f[i], heap_n[i] = best_f, heap_n[best]
        pos[heap_n[i]] = i
        i = best
    heap_f[i], heap_n[i] = f, node
    pos[node] = i


@njit(cache=True)
def astar_search(enter_cost, width_p, start, goal, eight, octile, meters_per_cell,
                 g, parent, pos, stamp, generation, heap_f, heap_n):
    """A* over padded cells; returns (found, cost, expanded cells).

    Moving into cell c costs the step length in metres plus `enter_cost[c]` (the eq-25 obstacle cost,
    inf where c is impassable). The heuristic is Manhattan or octile distance in metres, times
    1 + `_TIE_BREAK`: among paths of (nearly) equal cost the deeper node goes first, so open space is
    crossed along one path instead of a band of equal ones; the cost stays within 1e-7 (relative) of optimal.
    The work arrays (`g`, `parent`, `pos`, `stamp`, the heap's keys and cells, all of the padded size) are
    reused between searches: a cell's entries count only where `stamp == generation`, so nothing is
    cleared. `pos` is a cell's place in the heap, or -2 once expanded. `trace_path` reads the path back.
    With `goal` = -1 there is no heuristic and no goal: Dijkstra, leaving in `g` the cost from the start
    to every cell of its region.
    """
    offsets, steps, side_a, side_b = _neighbour_tables(width_p, eight)
    steps = steps * meters_per_cell
    h_scale = meters_per_cell * (1.0 + _TIE_BREAK) if goal >= 0 else 0.0
    gx, gy = max(goal, 0) % width_p, max(goal, 0) // width_p
    stamp[start] = generation
    g[start] = 0.0
    parent[start] = -1
    heap_f[0], heap_n[0] = _heuristic_cells(start, gx, gy, width_p, octile) * h_scale, start
    pos[start] = 0
    size = 1
    expanded = 0
    while size > 0:
        cur = heap_n[0]
        size -= 1
        if size > 0:
            heap_f[0], heap_n[0] = heap_f[size], heap_n[size]
            _sift_down(heap_f, heap_n, pos, 0, size)
        pos[cur] = -2
        expanded += 1
        if cur == goal:
            return True, g[cur], expanded
        g_cur = g[cur]
        for k in range(offsets.size):
            nb = cur + offsets[k]
            cost = enter_cost[nb]
            if cost == np.inf:
                continue
            if k >= 4 and (enter_cost[cur + side_a[k]] == np.inf or enter_cost[cur + side_b[k]] == np.inf):
                continue
            g_new = g_cur + steps[k] + cost
            if stamp[nb] != generation:
                stamp[nb] = generation
                g[nb], parent[nb] = g_new, cur
                heap_f[size] = g_new + _heuristic_cells(nb, gx, gy, width_p, octile) * h_scale
                heap_n[size] = nb
                _sift_up(heap_f, heap_n, pos, size)
                size += 1
            elif pos[nb] >= 0 and g_new < g[nb]:
                i = pos[nb]
                heap_f[i] += g_new - g[nb]
                g[nb], parent[nb] = g_new, cur
                _sift_up(heap_f, heap_n, pos, i)
    return False, np.inf, expanded


@njit(cache=True)
def trace_path(parent, goal):
    """The cells from the search's start to `goal`, following `parent` back to -1."""
    count = 0
    node = goal
    while node >= 0:
        count += 1
        node = parent[node]
    path = np.empty(count, np.int64)
    node = goal
    for i in range(count - 1, -1, -1):
        path[i] = node
        node = parent[node]
    return path


@njit(cache=True, inline="always")
def _cell_cost(clearance, x, y, length, radius, max_cost_distance, exponent, meters_per_cell):
    """What `length` cells of travel inside cell (x, y) cost, as the search counts it (metres plus the
    eq-25 cost per cell travelled); inf outside the grid or where the clearance is not above `radius`."""
    h, w = clearance.shape
    if x < 0 or y < 0 or x >= w or y >= h:
        return np.inf
    c = clearance[y, x]
    if not c > radius:
        return np.inf
    return length * (meters_per_cell + _obstacle_cost(c, max_cost_distance, exponent))


@njit(cache=True)
def segment_cost(clearance, x0, y0, x1, y1, radius, max_cost_distance, exponent, meters_per_cell):
    """The search's cost carried over to a straight segment; inf when the segment touches an unsafe cell.

    Coordinates are in cells (cell (i, j) spans [i, i+1) x [j, j+1)); `clearance` is (h, w) in metres.
    Cells are walked in order (Amanatides-Woo), each costing the length of segment inside it times
    (meters_per_cell + eq-25 cost). Where the segment passes exactly through a cell corner both side
    cells must be safe too (at no length), so a diagonal squeeze between two obstacles is refused.
    """
    ix, iy = int(np.floor(x0)), int(np.floor(y0))
    ex, ey = int(np.floor(x1)), int(np.floor(y1))
    dx, dy = x1 - x0, y1 - y0
    length = np.sqrt(dx * dx + dy * dy)
    step_x = 1 if dx > 0 else -1
    step_y = 1 if dy > 0 else -1
    t_dx = abs(1.0 / dx) if dx != 0 else np.inf
    t_dy = abs(1.0 / dy) if dy != 0 else np.inf
    t_x = ((ix + 1 - x0) if dx > 0 else (x0 - ix)) * t_dx if dx != 0 else np.inf
    t_y = ((iy + 1 - y0) if dy > 0 else (y0 - iy)) * t_dy if dy != 0 else np.inf
    tolerance = 1e-9
    total = 0.0
    t_in = 0.0
    while ix != ex or iy != ey:
        # Each axis moves only until it reaches the end cell, so rounding can never overshoot.
        move_x = iy == ey or (ix != ex and t_x < t_y - tolerance)
        move_y = ix == ex or (not move_x and t_y < t_x - tolerance)
        t_out = min(max(min(t_x, t_y) if not (move_x or move_y) else (t_x if move_x else t_y), t_in), 1.0)
        total += _cell_cost(clearance, ix, iy, (t_out - t_in) * length, radius, max_cost_distance, exponent,
                            meters_per_cell)
        if not (move_x or move_y):  # through a corner
            total += _cell_cost(clearance, ix + step_x, iy, 0.0, radius, max_cost_distance, exponent,
                                meters_per_cell)
            total += _cell_cost(clearance, ix, iy + step_y, 0.0, radius, max_cost_distance, exponent,
                                meters_per_cell)
            move_x = move_y = True
        if total == np.inf:
            return np.inf
        if move_x:
            ix += step_x
            t_x += t_dx
        if move_y:
            iy += step_y
            t_y += t_dy
        t_in = t_out
    return total + _cell_cost(clearance, ix, iy, (1.0 - t_in) * length, radius, max_cost_distance, exponent,
                              meters_per_cell)


@njit(cache=True)
def polyline_cost(clearance, xs, ys, radius, max_cost_distance, exponent, meters_per_cell):
    """`segment_cost` summed over consecutive points (a single point: 0, or inf where it is unsafe)."""
    if xs.size == 1:
        return segment_cost(clearance, xs[0], ys[0], xs[0], ys[0], radius, max_cost_distance, exponent,
                            meters_per_cell)
    total = 0.0
    for k in range(xs.size - 1):
        total += segment_cost(clearance, xs[k], ys[k], xs[k + 1], ys[k + 1], radius, max_cost_distance, exponent,
                              meters_per_cell)
        if total == np.inf:
            break
    return total


@njit(cache=True)
def simplify_path(cells_x, cells_y, points_x, points_y, clearance, radius, max_cost_distance, exponent,
                  meters_per_cell):
    """Indices of the path points to keep: the rest are replaced by straight segments.

    `cells_x/y` are the search's cells (ints), `points_x/y` the points in cells (their centres, or the
    exact start and goal). Points along a straight run of moves are dropped outright (the run is the
    search's own cells); then each kept point looks as far ahead over the turning points as a straight
    segment is safe and costs, by `segment_cost`, no more than the stretch of path it replaces: a
    shortcut never trades the search's distance from obstacles for length it does not save.
    """
    n = cells_x.size
    turns = np.empty(n, np.int64)
    count = 0
    for i in range(n):
        if (i == 0 or i == n - 1 or cells_x[i] - cells_x[i - 1] != cells_x[i + 1] - cells_x[i]
                or cells_y[i] - cells_y[i - 1] != cells_y[i + 1] - cells_y[i]):
            turns[count] = i
            count += 1
    along = np.zeros(n, np.float64)  # cost along the unsimplified path up to each point
    for i in range(1, n):
        along[i] = along[i - 1] + segment_cost(clearance, points_x[i - 1], points_y[i - 1], points_x[i],
                                               points_y[i], radius, max_cost_distance, exponent, meters_per_cell)
    keep = np.empty(count, np.int64)
    keep[0] = 0
    kept = 1
    anchor = 0
    reach = 1            # the anchor's segment reaches turn `reach` (the run from the anchor always does)
    while reach < count - 1:
        a, b = turns[anchor], turns[reach + 1]
        shortcut = segment_cost(clearance, points_x[a], points_y[a], points_x[b], points_y[b], radius,
                                max_cost_distance, exponent, meters_per_cell)
        if shortcut <= (along[b] - along[a]) * (1.0 + 1e-9):
            reach += 1
        else:
            keep[kept] = turns[reach]
            kept += 1
            anchor = reach
            reach = anchor + 1
    if count > 1:
        keep[kept] = turns[count - 1]
        kept += 1
    return keep[:kept]


@njit(cache=True)
def path_points(parent, goal, width_p, start_x, start_y, goal_x, goal_y, exact_start, exact_goal,
                clearance, radius, max_cost_distance, exponent, meters_per_cell, simplify):
    """The path's points in cells: the search's cells from its start to `goal` (padded indices, read back
    through `parent`), as cell centres, except the exact start and goal where `exact_start/goal`;
    simplified by `simplify_path` when `simplify`. Start and goal in one cell give two points."""
    cells = trace_path(parent, goal)
    n = max(cells.size, 2)
    cells_x = np.empty(n, np.int64)
    cells_y = np.empty(n, np.int64)
    for i in range(n):
        c = cells[min(i, cells.size - 1)]
        cells_x[i] = c % width_p - 1
        cells_y[i] = c // width_p - 1
    points_x = cells_x + 0.5
    points_y = cells_y + 0.5
    if exact_start:
        points_x[0], points_y[0] = start_x, start_y
    if exact_goal:
        points_x[n - 1], points_y[n - 1] = goal_x, goal_y
    if not simplify or n <= 2:
        return points_x, points_y
    keep = simplify_path(cells_x, cells_y, points_x, points_y, clearance, radius, max_cost_distance, exponent,
                         meters_per_cell)
    return points_x[keep], points_y[keep]


@njit(cache=True)
def nearest_labelled_cell(labels, width_p, i, j, radius_cells, label, clearance):
    """The cell nearest to (i, j), within `radius_cells`, that has a region label (`label` itself when
    `label` >= 0); ties go to the larger clearance, then the lower row and column. (-1, -1) if none."""
    h, w = clearance.shape
    reach = radius_cells + 1e-6  # 0.15 m over a float32 0.05 m is 2.99999996 cells: still 3
    r = int(np.floor(reach))
    limit = reach * reach
    best_d2, best_clearance, best_i, best_j = np.inf, -np.inf, -1, -1
    for y in range(max(j - r, 0), min(j + r + 1, h)):
        for x in range(max(i - r, 0), min(i + r + 1, w)):
            d2 = float((x - i) * (x - i) + (y - j) * (y - j))
            if d2 > limit:
                continue
            found = labels[(y + 1) * width_p + x + 1]
            if found < 0 or (label >= 0 and found != label):
                continue
            c = clearance[y, x]
            if d2 < best_d2 or (d2 == best_d2 and c > best_clearance):
                best_d2, best_clearance, best_i, best_j = d2, c, x, y
    return best_i, best_j
