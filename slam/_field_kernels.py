"""Numba kernels of the likelihood field's refresh around the cells a scan changed: which cells, which tiles."""

from __future__ import annotations

from numba import njit

from slam._kernels import _floor_cell, nearest_point_table, surface_points


@njit(cache=True)
def end_cells(ends_xy, hits, origin_x_m, origin_y_m, meters_per_cell, height, width, rows_out, cols_out):
    """The cells (rows_out[k], cols_out[k]) where the beams with a return (hits) end, found as `trace_rays`
    finds them, those inside the (height, width) grid only; returns their number (a cell may come twice)."""
    inv = 1.0 / meters_per_cell
    count = 0
    for k in range(ends_xy.shape[0]):
        if not hits[k]:
            continue
        i = _floor_cell((ends_xy[k, 0] - origin_x_m) * inv)
        j = _floor_cell((ends_xy[k, 1] - origin_y_m) * inv)
        if 0 <= i < width and 0 <= j < height:
            rows_out[count] = j
            cols_out[count] = i
            count += 1
    return count


@njit(cache=True)
def mark_tiles(rows, cols, margin, tile, dirty):
    """dirty[t, u] = True for every tile (rows t * tile.., columns u * tile.., `tile` cells a side) that the
    square of cells within `margin` (in x and in y) of a cell (rows[k], cols[k]) overlaps."""
    tiles_h, tiles_w = dirty.shape
    for k in range(rows.shape[0]):
        t0 = max(0, (rows[k] - margin) // tile)
        t1 = min(tiles_h - 1, (rows[k] + margin) // tile)
        u0 = max(0, (cols[k] - margin) // tile)
        u1 = min(tiles_w - 1, (cols[k] + margin) // tile)
        for t in range(t0, t1 + 1):
            for u in range(u0, u1 + 1):
                dirty[t, u] = True


@njit(cache=True)
def refresh_tiles(surface_tiles, table_tiles, tile, obstacle, hit_offsets, hit_counts, merge_radius_cells,
                  squared, near_col, near_row, max_squared, surface, points):
    """`surface_points` over the tiles marked in surface_tiles, then `nearest_point_table` over those marked
    in table_tiles (both (ceil(h / tile), ceil(w / tile)) bool), in place in `surface` and `points`."""
    tiles_h, tiles_w = surface_tiles.shape
    for t in range(tiles_h):
        for u in range(tiles_w):
            if surface_tiles[t, u]:
                surface_points(obstacle, hit_offsets, hit_counts, merge_radius_cells, t * tile, (t + 1) * tile,
                               u * tile, (u + 1) * tile, surface)
    for t in range(tiles_h):
        for u in range(tiles_w):
            if table_tiles[t, u]:
                nearest_point_table(squared, near_col, near_row, surface, max_squared, t * tile, (t + 1) * tile,
                                    u * tile, (u + 1) * tile, points)


@njit(cache=True)
def flip_obstacles_near(cells, occupied_above, obstacle, tile_obstacles, tile, row0, row1, col0, col1, hit_rows,
                        hit_cols, rows_out, cols_out):
    """`flip_obstacles` over rows row0..row1-1 and columns col0..col1-1 for a mask that was up to date before
    the changes inside them, looking only where a flip can be: an obstacle cell can lose its log-odds
    anywhere, so the tiles holding obstacles (tile_obstacles[t, u]: how many, kept up to date here) are
    searched; a free cell can become one only where a return landed (hit_rows, hit_cols). The flipped cells
    go to rows_out and cols_out in no particular order; returns their number."""
    tiles_h, tiles_w = tile_obstacles.shape
    count = 0
    for t in range(row0 // tile, min(tiles_h, (row1 + tile - 1) // tile)):
        for u in range(col0 // tile, min(tiles_w, (col1 + tile - 1) // tile)):
            if tile_obstacles[t, u] == 0:
                continue
            for j in range(max(row0, t * tile), min(row1, (t + 1) * tile)):
                for i in range(max(col0, u * tile), min(col1, (u + 1) * tile)):
                    if obstacle[j, i] and cells[j, i] <= occupied_above:
                        obstacle[j, i] = False
                        tile_obstacles[t, u] -= 1
                        rows_out[count] = j
                        cols_out[count] = i
                        count += 1
    for k in range(hit_rows.shape[0]):
        j = hit_rows[k]
        i = hit_cols[k]
        if not obstacle[j, i] and cells[j, i] > occupied_above:
            obstacle[j, i] = True
            tile_obstacles[j // tile, i // tile] += 1
            rows_out[count] = j
            cols_out[count] = i
            count += 1
    return count
