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
    Felzenszwalb-Huttenlocher: a 1-D pass down the columns (two sweeps over the rows, reading memory in
    order), then the lower envelope of parabolas along each row, in place. The envelope compares
    intersections by cross-multiplying, so there is no division and values stay exact integers.
    """
    h, w = obstacle.shape
    squared = np.empty((h, w), np.float64)
    near_col = np.empty((h, w), np.int32)
    near_row = np.empty((h, w), np.int32)
    for y in range(h):
        for x in range(w):
            if obstacle[y, x]:
                squared[y, x] = 0.0
                near_row[y, x] = y
            elif y == 0:
                squared[y, x] = np.inf
                near_row[y, x] = -1
            else:  # cells along the column, for now
                squared[y, x] = squared[y - 1, x] + 1.0
                near_row[y, x] = near_row[y - 1, x]
    for y in range(h - 2, -1, -1):
        for x in range(w):
            below = squared[y + 1, x] + 1.0
            if below < squared[y, x]:
                squared[y, x] = below
                near_row[y, x] = near_row[y + 1, x]
    sites = np.empty(w, np.float64)      # apex (column) of each parabola in the envelope
    heights = np.empty(w, np.float64)    # its squared column distance
    keys = np.empty(w, np.float64)       # height + apex^2
    site_rows = np.empty(w, np.int32)    # the row of the obstacle it stands for
    for y in range(h):
        row = squared[y]
        rows = near_row[y]
        cols = near_col[y]
        k = -1
        for q in range(w):
            d = row[q]
            if d == np.inf:
                continue  # no obstacle in this column: not a parabola
            qf = float(q)
            fq = d * d
            key = fq + qf * qf
            # Drop the top parabola while the new one overtakes it before it overtook the one below: its
            # stretch of the envelope is empty. A stretch of a single point stays: there the parabolas tie,
            # and the tie may go to it.
            while k >= 1 and ((key - keys[k]) * (sites[k] - sites[k - 1])
                              < (keys[k] - keys[k - 1]) * (qf - sites[k])):
                k -= 1
            k += 1
            sites[k] = qf
            heights[k] = fq
            keys[k] = key
            site_rows[k] = rows[q]
        if k < 0:
            cols[:] = -1  # the row is all inf already, its rows -1
            continue
        last = k
        k = 0
        for q in range(w):
            qf = float(q)
            dq = qf - sites[k]
            value = dq * dq + heights[k]
            while k < last:
                dn = qf - sites[k + 1]
                following = dn * dn + heights[k + 1]
                if following >= value:
                    break  # not better: a tie is decided below
                k += 1
                value = following
            best = k
            j = k + 1
            while j <= last:  # parabolas tied here: the lowest row, then column, wins
                dn = qf - sites[j]
                if dn * dn + heights[j] != value:
                    break
                if site_rows[j] < site_rows[best]:
                    best = j
                j += 1
            row[q] = value
            cols[q] = int(sites[best])
            rows[q] = site_rows[best]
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
