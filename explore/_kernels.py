"""Numba kernels of frontier detection, on plain arrays; `explore.frontiers` checks shapes and dtypes."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def frontier_mask(cells, out):
    """out[r, c] = cells[r, c] < 0 (free) and one of its four side neighbours inside the grid is 0 (unknown)."""
    h, w = cells.shape
    for r in range(h):
        for c in range(w):
            out[r, c] = cells[r, c] < 0 and ((r > 0 and cells[r - 1, c] == 0) or (r < h - 1 and cells[r + 1, c] == 0)
                                             or (c > 0 and cells[r, c - 1] == 0) or (c < w - 1 and cells[r, c + 1] == 0))


@njit(cache=True)
def open_frontier_mask(cells, frontier, out):
    """out[r, c] = frontier[r, c] and none of the cell's eight neighbours inside the grid is occupied (> 0)."""
    h, w = cells.shape
    for r in range(h):
        for c in range(w):
            ok = frontier[r, c]
            if ok:
                for rr in range(max(r - 1, 0), min(r + 2, h)):
                    for cc in range(max(c - 1, 0), min(c + 2, w)):
                        if cells[rr, cc] > 0:
                            ok = False
            out[r, c] = ok


@njit(cache=True)
def label_8_connected(mask, open_mask, flat, labels):
    """Label the 8-connected groups of True cells of `mask` 0, 1, ... in row-major order of their first cell,
    given `flat`, the flat indices of its True cells in row-major order; `labels` must hold -1 everywhere
    (the other cells keep it). Returns (count, and per group the count, least and greatest column, least
    and greatest row of its cells that are True in `open_mask`: an int64 (count, 5) array; a group without
    such cells has a count of 0 and meaningless bounds). Only the True cells are visited."""
    h, w = mask.shape
    n = flat.size
    stack = np.empty(n, np.int64)   # each cell is pushed once
    stats = np.empty((n, 5), np.int64)
    count = 0
    for k in range(n):
        r0, c0 = divmod(flat[k], w)
        if labels[r0, c0] >= 0:
            continue
        stats[count, 0], stats[count, 1], stats[count, 2], stats[count, 3], stats[count, 4] = 0, w, -1, h, -1
        labels[r0, c0] = count
        stack[0] = flat[k]
        top = 1
        while top > 0:
            top -= 1
            r, c = divmod(stack[top], w)
            if open_mask[r, c]:
                stats[count, 0] += 1
                stats[count, 1] = min(stats[count, 1], c)
                stats[count, 2] = max(stats[count, 2], c)
                stats[count, 3] = min(stats[count, 3], r)
                stats[count, 4] = max(stats[count, 4], r)
            for dr in range(-1, 2):
                for dc in range(-1, 2):
                    rr, cc = r + dr, c + dc
                    if 0 <= rr < h and 0 <= cc < w and mask[rr, cc] and labels[rr, cc] < 0:
                        labels[rr, cc] = count
                        stack[top] = rr * w + cc
                        top += 1
        count += 1
    return count, stats[:count]


@njit(cache=True)
def nearest_cell_to_point(mask, x_cells, y_cells, radius_cells):
    """The True cell of `mask` whose centre is nearest the point (x_cells, y_cells) (cell units: cell (i, j)
    covers [i, i+1) x [j, j+1)), among those within `radius_cells` of the point's own cell; ties go to the
    lower row, then column. (-1, -1) if there is none."""
    h, w = mask.shape
    ci, cj = int(np.floor(x_cells)), int(np.floor(y_cells))
    best_d2, best_i, best_j = np.inf, -1, -1
    for j in range(max(cj - radius_cells, 0), min(cj + radius_cells + 1, h)):
        for i in range(max(ci - radius_cells, 0), min(ci + radius_cells + 1, w)):
            if not mask[j, i] or (i - ci) ** 2 + (j - cj) ** 2 > radius_cells * radius_cells:
                continue
            d2 = (i + 0.5 - x_cells) ** 2 + (j + 0.5 - y_cells) ** 2
            if d2 < best_d2:
                best_d2, best_i, best_j = d2, i, j
    return best_i, best_j


@njit(cache=True)
def nearest_cell_to_cells(mask, cols, rows, radius_cells):
    """The True cell of `mask` nearest (by squared distance in cells) to one of the cells (cols[k], rows[k]),
    among those within `radius_cells` of it; ties go to the lower row, then column. (-1, -1) if there is none."""
    h, w = mask.shape
    best_d2, best_i, best_j = radius_cells * radius_cells + 1, -1, -1
    if cols.size == 0:
        return best_i, best_j
    # no True cell in the box the search covers (a frontier far from every reachable cell): none, at once
    i0, i1 = max(cols.min() - radius_cells, 0), min(cols.max() + radius_cells + 1, w)
    j0, j1 = max(rows.min() - radius_cells, 0), min(rows.max() + radius_cells + 1, h)
    any_true = False
    for j in range(j0, j1):
        for i in range(i0, i1):
            if mask[j, i]:
                any_true = True
                break
        if any_true:
            break
    if not any_true:
        return best_i, best_j
    for k in range(cols.size):
        ci, cj = cols[k], rows[k]
        r = radius_cells
        while r > 0 and (r - 1) * (r - 1) >= best_d2:   # nothing farther than the best so far can win
            r -= 1
        for j in range(max(cj - r, 0), min(cj + r + 1, h)):
            for i in range(max(ci - r, 0), min(ci + r + 1, w)):
                if mask[j, i]:
                    d2 = (i - ci) ** 2 + (j - cj) ** 2
                    if d2 < best_d2 or (d2 == best_d2 and (j < best_j or (j == best_j and i < best_i))):
                        best_d2, best_i, best_j = d2, i, j
    return best_i, best_j


@njit(cache=True)
def sees_reachable(cells, reachable, start, seen):
    """Whether a path of free cells (log-odds < 0, 8-connected) leads from the free cell `start` (a flat
    row-major index) to a cell that is, or has an eight-neighbour that is, `reachable`; and the flat indices
    of the free cells searched (when it does not: all of the start's component; none when `seen` knew).
    `seen` (int8, the grid's shape) carries what earlier calls on the same grid learned: the free cells
    searched are marked 1 (their component sees no reachable cell) or 2 (it does), and are not searched again."""
    h, w = cells.shape
    r0, c0 = divmod(start, w)
    if seen[r0, c0] != 0:
        return seen[r0, c0] == 2, np.empty(0, np.int64)
    stack = np.empty(64, np.int64)      # cells to visit, then (below `top`) every cell queued so far
    stack[0] = start
    seen[r0, c0] = 3                    # queued in this search
    queued, top = 1, 0
    found = False
    while top < queued and not found:
        r, c = divmod(stack[top], w)
        top += 1
        for rr in range(max(r - 1, 0), min(r + 2, h)):
            for cc in range(max(c - 1, 0), min(c + 2, w)):
                if reachable[rr, cc] or seen[rr, cc] == 2:
                    found = True
                elif seen[rr, cc] == 0 and cells[rr, cc] < 0:
                    seen[rr, cc] = 3
                    if queued == stack.size:
                        stack = np.concatenate((stack, np.empty(stack.size, np.int64)))
                    stack[queued] = rr * w + cc
                    queued += 1
    mark = 2 if found else 1            # every cell queued is in the start's component
    for k in range(queued):
        r, c = divmod(stack[k], w)
        seen[r, c] = mark
    return found, stack[:queued].copy()
