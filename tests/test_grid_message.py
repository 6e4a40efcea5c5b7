"""GridMessage (numpy-backed occupancy_grid_t) against the generated class: the same bytes both ways, and
garbage refused as the generated decoder refuses it."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from lcmtypes import occupancy_grid_t
from mbot.grid import OccupancyGrid
from mbot.messages import GridMessage, grid_from_msg, grid_to_msg


def random_grid(seed: int, h: int = 23, w: int = 31) -> OccupancyGrid:
    rng = np.random.default_rng(seed)
    return OccupancyGrid(rng.integers(-128, 128, (h, w)).astype(np.int8), -1.25, 2.5, 0.05)


def generated_msg(grid: OccupancyGrid, utime: int) -> occupancy_grid_t:
    msg = occupancy_grid_t()
    msg.utime, msg.origin_x, msg.origin_y, msg.meters_per_cell = utime, grid.origin_x_m, grid.origin_y_m, 0.05
    msg.width, msg.height, msg.num_cells = grid.width, grid.height, grid.cells.size
    msg.cells = grid.cells.ravel().tolist()
    return msg


@pytest.mark.parametrize("seed, shape", [(0, (23, 31)), (1, (1, 1)), (2, (0, 0)), (3, (200, 3))])
def test_the_same_bytes_as_the_generated_class_both_ways(seed, shape):
    grid = random_grid(seed, *shape)
    data = grid_to_msg(grid, 1234).encode()
    assert data == generated_msg(grid, 1234).encode()
    for decoded in (GridMessage.decode(data), occupancy_grid_t.decode(data)):
        back = grid_from_msg(decoded)
        assert np.array_equal(back.cells, grid.cells) and back.same_geometry(grid)
    assert isinstance(GridMessage.decode(data).cells, np.ndarray)


def test_the_received_grid_owns_its_cells():
    data = grid_to_msg(random_grid(4), 1).encode()
    grid = grid_from_msg(GridMessage.decode(data))
    grid.cells[0, 0] = 7   # writable: not a view of the message's bytes
    assert grid_from_msg(GridMessage.decode(data)).cells[0, 0] != 7 or random_grid(4).cells[0, 0] == 7


@pytest.mark.parametrize("cut", [0, 5, 8, 20, 39, 41])
def test_truncated_or_foreign_bytes_are_refused(cut):
    data = grid_to_msg(random_grid(5), 1).encode()
    for decoder in (occupancy_grid_t.decode, GridMessage.decode):
        with pytest.raises((ValueError, struct.error)):
            decoder(data[:cut])
    with pytest.raises(ValueError):
        GridMessage.decode(b"\0" * 8 + data[8:])


def test_a_negative_cell_count_is_refused():
    data = bytearray(grid_to_msg(random_grid(6), 1).encode())
    data[36:40] = struct.pack(">i", -5)
    with pytest.raises(struct.error):
        GridMessage.decode(bytes(data))
