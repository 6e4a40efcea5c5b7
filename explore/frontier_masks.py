"""What frontier detection keeps from one grid to the next (`FrontierMasks`), so that its work per grid
follows what changed rather than the grid's size; and the boxes of cells it keeps track of."""

from __future__ import annotations

import numpy as np

from explore import _kernels

Box = tuple[int, int, int, int]   # row0, row1, col0, col1 of a block of cells, ends excluded


def check_cells(cells: np.ndarray) -> np.ndarray:
    """`cells` as a C-contiguous 2-D int8 array (log-odds), or a ValueError saying what it is instead."""
    if not (isinstance(cells, np.ndarray) and cells.ndim == 2 and cells.dtype == np.int8):
        raise ValueError(f"cells must be a 2-D int8 array, got {getattr(cells, 'dtype', type(cells))} "
                         f"with shape {getattr(cells, 'shape', None)}")
    return np.ascontiguousarray(cells)


class FrontierMasks:
    """What frontier detection keeps from one grid to the next, so that the work per grid follows what
    changed, not the grid's size; the same results as computing everything on each grid afresh.

    - The frontier mask (`explore.frontiers.frontier_mask`) and the open mask (frontier cells with no occupied neighbour) of
      the latest grid given to `update`, recomputed only in the box around the cells that changed since the
      grid before (found by one vectorised comparison instead of the kernels' full passes).
    - The free components found walled off (`remember_walled_off`), each kept while no cell and no
      reachable cell changed within one cell of its box: only such a change can join it to a reachable cell
      (`walled_off_marks`).
    A grid of another shape starts afresh.
    """

    def __init__(self) -> None:
        self._cells: np.ndarray | None = None
        self._reachable: np.ndarray | None = None
        self.mask = np.zeros((0, 0), np.bool_)
        self.open = np.zeros((0, 0), np.bool_)
        self._changed: Box | None = None   # cells changed by `update` since `walled_off_marks`
        self._walled_off: list[tuple[Box, np.ndarray]] = []   # (box, flat cells)

    def update(self, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(frontier mask, open mask) of `cells` (int8), kept by this object: do not modify them."""
        cells = check_cells(cells)
        if self._cells is None or self._cells.shape != cells.shape:
            box = (0, cells.shape[0], 0, cells.shape[1])
            self.mask = np.zeros(cells.shape, np.bool_)
            self.open = np.zeros(cells.shape, np.bool_)
            self._reachable = None
            self._walled_off = []
        else:
            box = _changed_box(self._cells, cells)
        self._changed = box if self._changed is None else _union(self._changed, box)
        if box[1] <= box[0]:
            return self.mask, self.open
        # a cell's masks depend on the cells within one of it: those within one of a change are redone, each
        # computed on a block one cell wider still, so that only the grid's own edges count as edges
        r0, r1, c0, c1 = _grown(box, 1, cells.shape)
        b0, b1, d0, d1 = _grown(box, 2, cells.shape)
        block = np.ascontiguousarray(cells[b0:b1, d0:d1])
        inner = np.s_[r0 - b0:r1 - b0, c0 - d0:c1 - d0]
        mask = np.empty(block.shape, np.bool_)
        _kernels.frontier_mask(block, mask)
        self.mask[r0:r1, c0:c1] = mask[inner]
        opened = np.empty(block.shape, np.bool_)
        _kernels.open_frontier_mask(block, np.ascontiguousarray(self.mask[b0:b1, d0:d1]), opened)
        self.open[r0:r1, c0:c1] = opened[inner]
        self._cells = cells.copy()
        return self.mask, self.open

    def walled_off_marks(self, reachable: np.ndarray) -> np.ndarray:
        """The `seen` marks for `_kernels.sees_reachable` on the grid last given to `update` with
        `reachable`: 1 on the kept walled-off components that neither that grid's changes nor those of
        `reachable` since the last call come within one cell of, 0 elsewhere (the others are forgotten)."""
        assert self._cells is not None and reachable.shape == self._cells.shape
        boxes = [self._changed] if self._changed is not None else []
        if self._reachable is None:
            boxes.append((0, reachable.shape[0], 0, reachable.shape[1]))
        else:
            boxes.append(_changed_box(self._reachable, reachable))
        self._reachable = reachable.copy()
        self._changed = None
        self._walled_off = [(box, flat) for box, flat in self._walled_off
                            if not any(_meet(_grown(box, 1, reachable.shape), b) for b in boxes)]
        seen = np.zeros(reachable.shape, np.int8)
        for _box, flat in self._walled_off:
            seen.ravel()[flat] = 1
        return seen

    def remember_walled_off(self, flat: np.ndarray, width: int) -> None:
        """Keep the free component of the flat cell indices `flat` (found walled off on the latest grid)."""
        if flat.size:
            rows, cols = np.divmod(flat, width)
            self._walled_off.append(((int(rows.min()), int(rows.max()) + 1, int(cols.min()), int(cols.max()) + 1),
                                     flat))


def _changed_box(before: np.ndarray, after: np.ndarray) -> Box:
    """(row0, row1, col0, col1, ends excluded) of the cells where two arrays of one shape differ (empty:
    none)."""
    changed = np.not_equal(before, after)
    rows, cols = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(axis=0))
    if rows.size == 0:
        return (0, 0, 0, 0)
    return (int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1)


def _union(a: Box, b: Box) -> Box:
    """The least box holding two boxes (an empty one holds nothing)."""
    if a[1] <= a[0] or a[3] <= a[2]:
        return b
    if b[1] <= b[0] or b[3] <= b[2]:
        return a
    return (min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3]))


def _meet(a: Box, b: Box) -> bool:
    """Whether two boxes (row0, row1, col0, col1, ends excluded) share a cell."""
    return a[0] < b[1] and b[0] < a[1] and a[2] < b[3] and b[2] < a[3]


def _grown(box: Box, cells: int, shape: tuple[int, ...]) -> Box:
    """`box` (row0, row1, col0, col1, ends excluded) grown by `cells` on every side, within `shape`."""
    r0, r1, c0, c1 = box
    return max(0, r0 - cells), min(shape[0], r1 + cells), max(0, c0 - cells), min(shape[1], c1 + cells)
