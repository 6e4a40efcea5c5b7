"""Numba kernels on grids shared by the planner and SLAM: the exact nearest-obstacle (feature) transform.

Private: `mbot.grid_distance` checks shapes and dtypes and calls these on plain arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Squared distance standing for "no obstacle": a cell of a grid without any obstacle, or (after an
# incremental update) a cell whose nearest obstacle lies beyond the update's radius.
NO_OBSTACLE_SQ = np.inf


@njit(cache=True)
def feature_transform(obstacle):
    """Exact Euclidean feature transform of a (h, w) bool grid: for each cell, its nearest obstacle cell.

    Returns (squared distance in cells^2 as float64, column, row of that obstacle as int32), all (h, w);
    where the grid holds no obstacle at all the squared distance is inf and column and row are -1. Among
    equally near obstacles the one of the lowest row, then the lowest column, is named.
    Felzenszwalb-Huttenlocher: a 1-D pass along each row (two sweeps), then the lower envelope of
    parabolas along each column, on a transposed copy so that the envelope reads memory in order. The
    envelope compares intersections by cross-multiplying, so there is no division and values stay exact
    integers.
    """
    h, w = obstacle.shape
    across = np.empty((w, h), np.float64)      # across[i, j]: cells along row j to the nearest obstacle
    across_col = np.empty((w, h), np.int32)    # the column of that obstacle (the left one of two)
    for j in range(h):
        last = -1
        for i in range(w):
            if obstacle[j, i]:
                last = i
            across[i, j] = np.inf if last < 0 else float(i - last)
            across_col[i, j] = last
        last = -1
        for i in range(w - 1, -1, -1):
            if obstacle[j, i]:
                last = i
            if last >= 0 and float(last - i) < across[i, j]:
                across[i, j] = float(last - i)
                across_col[i, j] = last
    squared = np.empty((h, w), np.float64)
    near_col = np.empty((h, w), np.int32)
    near_row = np.empty((h, w), np.int32)
    sites = np.empty(h, np.float64)      # apex (row) of each parabola in the envelope
    heights = np.empty(h, np.float64)    # its squared row distance
    keys = np.empty(h, np.float64)       # height + apex^2
    site_cols = np.empty(h, np.int32)    # the column of the obstacle it stands for
    for i in range(w):
        line = across[i]
        k = -1
        for q in range(h):
            d = line[q]
            if d == np.inf:
                continue  # no obstacle in this row: not a parabola
            qf = float(q)
            fq = d * d
            key = fq + qf * qf
            # Drop the top parabola while the new one overtakes it no later than it overtook the one below.
            while k >= 1 and ((key - keys[k]) * (sites[k] - sites[k - 1])
                              <= (keys[k] - keys[k - 1]) * (qf - sites[k])):
                k -= 1
            k += 1
            sites[k] = qf
            heights[k] = fq
            keys[k] = key
            site_cols[k] = across_col[i, q]
        if k < 0:  # the grid has no obstacle at all
            for j in range(h):
                squared[j, i] = np.inf
                near_col[j, i] = -1
                near_row[j, i] = -1
            continue
        last = k
        k = 0
        for q in range(h):
            qf = float(q)
            dq = qf - sites[k]
            value = dq * dq + heights[k]
            while k < last:
                dn = qf - sites[k + 1]
                following = dn * dn + heights[k + 1]
                if following >= value:
                    break  # a tie keeps the lower row
                k += 1
                value = following
            squared[q, i] = value
            near_row[q, i] = int(sites[k])
            near_col[q, i] = site_cols[k]
    return squared, near_col, near_row


@njit(cache=True)
def scaled_roots(squared, meters_per_cell):
    """sqrt(squared) * meters_per_cell, elementwise into a new float64 array (inf stays inf)."""
    out = np.empty(squared.shape, np.float64)
    flat_in = squared.ravel()
    flat = out.ravel()
    for i in range(flat.size):  # a plain loop, so that it vectorises
        flat[i] = np.sqrt(flat_in[i]) * meters_per_cell
    return out


@njit(cache=True)
def update_feature_transform(new, changed_rows, changed_cols, squared, near_col, near_row, radius_cells):
    """Bring a feature transform (squared, near_col, near_row of `feature_transform`, updated in place) up
    to date for the grid `new`, whose cells (changed_rows[k], changed_cols[k]) flipped since: exact for
    every cell whose nearest obstacle lies within `radius_cells`.

    Work is done only in windows around the changed cells: cells whose nearest obstacle disappeared search
    their window again, cells near a new obstacle compare with it. Farther cells keep a value above
    radius_cells^2 (or NO_OBSTACLE_SQ), which callers treat as "far".
    """
    height, width = new.shape
    r = int(math.ceil(radius_cells))
    r_sq = radius_cells * radius_cells
    dirty_j = []
    dirty_i = []
    for k in range(changed_rows.shape[0]):
        j = changed_rows[k]
        i = changed_cols[k]
        if new[j, i]:
            continue
        for jj in range(max(0, j - r), min(height, j + r + 1)):
            for ii in range(max(0, i - r), min(width, i + r + 1)):
                if near_col[jj, ii] == i and near_row[jj, ii] == j and squared[jj, ii] < NO_OBSTACLE_SQ:
                    squared[jj, ii] = NO_OBSTACLE_SQ
                    dirty_j.append(jj)
                    dirty_i.append(ii)
    for k in range(len(dirty_j)):
        j = dirty_j[k]
        i = dirty_i[k]
        best = NO_OBSTACLE_SQ
        for jj in range(max(0, j - r), min(height, j + r + 1)):
            for ii in range(max(0, i - r), min(width, i + r + 1)):
                if new[jj, ii]:
                    d = float((jj - j) * (jj - j) + (ii - i) * (ii - i))
                    if d < best and d <= r_sq:
                        best = d
                        near_col[j, i] = ii
                        near_row[j, i] = jj
        squared[j, i] = best
    for k in range(changed_rows.shape[0]):
        j = changed_rows[k]
        i = changed_cols[k]
        if not new[j, i]:
            continue
        for jj in range(max(0, j - r), min(height, j + r + 1)):
            for ii in range(max(0, i - r), min(width, i + r + 1)):
                d = float((jj - j) * (jj - j) + (ii - i) * (ii - i))
                if d < squared[jj, ii]:
                    squared[jj, ii] = d
                    near_col[jj, ii] = i
                    near_row[jj, ii] = j
