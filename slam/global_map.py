"""Graph SLAM's global occupancy grid: every node's scan mapped at the pose the map has it at, and moved there
when the pose graph moves it, at a cost that follows the cells the move touches, not the size of the map."""

from __future__ import annotations

import numpy as np

from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from slam import _kernels
from slam.beams import Beams
from slam.mapping import Mapper, MappingParams


class GlobalMap:
    """The nodes' scans in one `Mapper` grid, each at its map pose (`poses`), kept within `tolerance_m` of the
    graph's.

    The grid always equals the one mapping every node's scan at its map pose, in node order, on a grid of the
    same geometry, gives (a full rebuild: the mapping rule is not additive, a cell's value depends on the order
    of its updates, so nodes are never taken out or put in alone). `follow` moves the nodes the graph moved by
    more than the tolerance: it clears the window of cells their old and new rays cover and maps again, into
    that window only, every node whose rays reach it, in node order. Each cell there then sees the same updates
    in the same order as in a full rebuild, and no cell outside it changes in one.
    """

    def __init__(self, params: MappingParams, tolerance_m: float) -> None:
        self.params = params
        self.tolerance_m = tolerance_m
        self.mapper = Mapper(params)
        self.beams: list[Beams] = []
        self.rebuilds = 0             # full rebuilds (a moved scan left the grid, which then grows)
        self.windows = 0              # windows mapped again
        self.nodes_remapped = 0       # node scans mapped again, over all of them
        self._reach: list[float] = []        # each node's longest beam (m): how far a turn of it moves the map
        self._xyt = np.zeros((64, 3))        # each node's map pose
        self._boxes = np.zeros((64, 4))      # the box (x0, y0, x1, y1, m) of its rays there

    def __len__(self) -> int:
        return len(self.beams)

    @property
    def grid(self) -> OccupancyGrid | None:
        return self.mapper.grid

    @property
    def poses(self) -> np.ndarray:
        """(n, 3): the pose each node's scan has in the map (a view)."""
        return self._xyt[:len(self)]

    def add(self, beams: Beams, pose: Pose) -> None:
        """Map a new node's scan at `pose`."""
        n = len(self)
        if n == self._xyt.shape[0]:
            self._xyt = np.concatenate((self._xyt, np.zeros_like(self._xyt)))
            self._boxes = np.concatenate((self._boxes, np.zeros_like(self._boxes)))
        self.mapper.update(beams, pose)
        self.beams.append(beams)
        self._reach.append(float(beams.ranges.max()) if len(beams) else 0.0)
        self._xyt[n] = (pose.x, pose.y, pose.theta)
        self._boxes[n] = _box(beams, pose)

    def moved(self, xyt: np.ndarray) -> np.ndarray:
        """Indices of the nodes whose scans the graph's poses `xyt` ((n, 3), n >= len(self)) move by more than
        the tolerance from their map poses (a turn counts by the distance it moves the end of the longest beam)."""
        n = len(self)
        old, new = self._xyt[:n], xyt[:n]
        turn = np.abs(np.remainder(new[:, 2] - old[:, 2] + np.pi, 2 * np.pi) - np.pi)
        shift = np.hypot(new[:, 0] - old[:, 0], new[:, 1] - old[:, 1]) + turn * np.array(self._reach)
        return np.flatnonzero(shift > self.tolerance_m)

    def follow(self, xyt: np.ndarray) -> None:
        """Move every node's scan that the graph's poses `xyt` move by more than the tolerance to its pose there."""
        moved = self.moved(xyt)
        if moved.size == 0:
            return
        grid = self.mapper.grid
        assert grid is not None
        new_boxes = np.array([_box(self.beams[k], Pose(*xyt[k])) for k in moved])
        self._xyt[moved] = xyt[moved]
        inside = (new_boxes[:, 0].min() >= grid.origin_x_m and new_boxes[:, 1].min() >= grid.origin_y_m
                  and new_boxes[:, 2].max() < grid.origin_x_m + grid.width_m
                  and new_boxes[:, 3].max() < grid.origin_y_m + grid.height_m)
        boxes = np.vstack((self._boxes[moved], new_boxes))
        self._boxes[moved] = new_boxes
        if not inside:
            self._rebuild()
            return
        self._remap(boxes.min(axis=0)[:2], boxes.max(axis=0)[2:])

    def _remap(self, low_m: np.ndarray, high_m: np.ndarray) -> None:
        """Clear the cells of the box from `low_m` to `high_m` (x, y) and map there again every node whose rays
        reach it (one cell of margin all round: the box of a ray's points holds every cell it passes)."""
        grid, mapper = self.mapper.grid, self.mapper
        assert grid is not None
        cell = grid.meters_per_cell
        col0, row0 = (int(v) for v in np.clip(np.floor((low_m - (grid.origin_x_m, grid.origin_y_m)) / cell) - 1,
                                               0, (grid.width, grid.height)))
        col1, row1 = (int(v) for v in np.clip(np.floor((high_m - (grid.origin_x_m, grid.origin_y_m)) / cell) + 2,
                                               0, (grid.width, grid.height)))
        x0, y0 = grid.origin_x_m + col0 * cell, grid.origin_y_m + row0 * cell
        x1, y1 = grid.origin_x_m + col1 * cell, grid.origin_y_m + row1 * cell
        n = len(self)
        b = self._boxes[:n]
        reach = np.flatnonzero((b[:, 0] - cell <= x1) & (b[:, 2] + cell >= x0) & (b[:, 1] - cell <= y1)
                               & (b[:, 3] + cell >= y0))
        # the window is traced into fresh arrays with the grid's origin (a window grid of its own, with an
        # origin of its own, would round some ray ends into the next cell), then copied in
        shape = (row1 - row0, col1 - col0)
        cells, counts = np.zeros(shape, np.int8), np.zeros(shape, np.uint8)
        offsets = np.full(shape + (2,), 0.5, np.float32)
        p = self.params
        hit, miss, guard_m, lowest, highest = p.ray_update()
        for k in reach:
            beams = self.beams[k]
            starts, ends = beams.transformed(Pose(*self._xyt[k]))
            _kernels.trace_rays(cells, offsets, counts, grid.origin_x_m, grid.origin_y_m, cell, starts, ends,
                                beams.hits, hit, miss, p.hit_mean_window, guard_m / cell, lowest, highest, row0, col0)
        grid.cells[row0:row1, col0:col1] = cells
        mapper.hit_offsets[row0:row1, col0:col1] = offsets
        mapper.hit_counts[row0:row1, col0:col1] = counts
        mapper.version += 1       # with no change window recorded: what derives from the grid refreshes all of it
        self.windows += 1
        self.nodes_remapped += reach.size

    def _rebuild(self) -> None:
        """Map every node's scan again at its map pose, on a grid of the current one's geometry (grown as needed)."""
        old = self.mapper.grid
        assert old is not None
        start = OccupancyGrid.unknown(old.width, old.height, old.meters_per_cell, old.origin_x_m, old.origin_y_m)
        mapper = Mapper(self.params, start)
        mapper.times_grown = self.mapper.times_grown
        for k, beams in enumerate(self.beams):
            mapper.update(beams, Pose(*self._xyt[k]))
        self.mapper = mapper
        self.rebuilds += 1
        self.nodes_remapped += len(self)

    @property
    def nbytes(self) -> int:
        """Memory held by the grid and the nodes' scans (bytes)."""
        grid = self.mapper.grid
        total = 0 if grid is None else grid.cells.size * 10   # log-odds, hit means, counts
        return total + sum(b.starts.nbytes + b.ends.nbytes + b.ranges.nbytes + b.hits.nbytes for b in self.beams)


def _box(beams: Beams, pose: Pose) -> tuple[float, float, float, float]:
    """(x0, y0, x1, y1): the box (m) around the scan's rays seen from `pose`."""
    if len(beams) == 0:
        return (pose.x, pose.y, pose.x, pose.y)
    starts, ends = beams.transformed(pose)
    points = np.vstack((starts, ends))
    low, high = points.min(axis=0), points.max(axis=0)
    return (float(low[0]), float(low[1]), float(high[0]), float(high[1]))
