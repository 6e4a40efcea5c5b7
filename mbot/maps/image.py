"""Render occupancy grids as grey-level images: free white, occupied black, unknown mid-grey."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mbot.grid import OccupancyGrid


def grey_levels(cells: np.ndarray) -> np.ndarray:
    """Brightness in [0, 1] per cell from its log-odds: -128 -> 1 (free), 0 -> 0.5, 127 -> 0 (occupied)."""
    return (127.5 - cells.astype(np.float32)) / 255.0


def save_png(grid: OccupancyGrid, path: str | Path, pixels_per_cell: int = 1) -> None:
    """Write the grid as a PNG with +y up (row 0 of the grid is the bottom row of the image)."""
    import matplotlib.image

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    image = np.flipud(grey_levels(grid.cells))
    if pixels_per_cell > 1:
        image = np.kron(image, np.ones((pixels_per_cell, pixels_per_cell), np.float32))
    matplotlib.image.imsave(str(path), image, cmap="gray", vmin=0.0, vmax=1.0)
