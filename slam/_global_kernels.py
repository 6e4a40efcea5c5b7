"""Numba kernels of global localization (kept apart from slam/_kernels.py, which the mapping side owns)."""

from __future__ import annotations

from numba import njit

from slam._kernels import _beam_end, _grid_frame


@njit(cache=True, fastmath=True)
def score_fine_table(poses, ends_cells, table, origin_x_m, origin_y_m, cell_m, outside_value, out):
    """out[p] = sum over beams of table[cell holding the beam's end] for particle p.

    poses: (n, 3) x, y, theta; ends_cells: (m, 2) beam end points in the robot frame, in units of the table's
    cells (metres / cell_m); table: (h, w) per-cell log-likelihood, cell (i, j) covering
    [origin + i * cell_m, origin + (i + 1) * cell_m); an end outside the table scores `outside_value`.
    """
    height, width = table.shape
    inv = 1.0 / cell_m
    for p in range(poses.shape[0]):
        px, py, c, s = _grid_frame(poses[p, 0], poses[p, 1], poses[p, 2], origin_x_m, origin_y_m, inv)
        total = 0.0
        for k in range(ends_cells.shape[0]):
            u, v = _beam_end(px, py, c, s, ends_cells[k, 0], ends_cells[k, 1])
            if 0.0 <= u < width and 0.0 <= v < height:
                total += table[int(v), int(u)]
            else:
                total += outside_value
        out[p] = total
