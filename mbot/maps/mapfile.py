"""Read and write `.map` files, the original BotLab course's text format for occupancy grids."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mbot.errors import UserError
from mbot.geometry import MAX_POSITION_M
from mbot.grid import LOG_ODDS_MAX, LOG_ODDS_MIN, MAX_METERS_PER_CELL, MIN_METERS_PER_CELL, OccupancyGrid

# A sanity bound on the header so a corrupt file cannot ask for gigabytes: 20000 x 20000 cells.
MAX_SIDE_CELLS = 20000


class MapFileError(UserError):
    """A `.map` file that cannot be read; the message names the file and the line at fault."""


def read_map(path: str | Path) -> OccupancyGrid:
    """Read a `.map` file: header `origin_x origin_y width height meters_per_cell`, then one line per row."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise MapFileError(f"{path}: cannot read map file: {err}") from None
    lines = text.splitlines()

    def fail(line_no: int, reason: str) -> MapFileError:
        return MapFileError(f"{path}:{line_no}: {reason}")

    if not lines:
        raise fail(1, "empty file, expected header 'origin_x origin_y width height meters_per_cell'")
    header = lines[0].split()
    if len(header) != 5:
        raise fail(1, f"header has {len(header)} fields, expected 5 'origin_x origin_y width height meters_per_cell'")
    try:
        origin_x, origin_y = float(header[0]), float(header[1])
        width, height = int(header[2]), int(header[3])
        meters_per_cell = float(header[4])
    except ValueError:
        raise fail(1, f"header '{lines[0].strip()}' is not 'float float int int float'") from None
    if not (abs(origin_x) <= MAX_POSITION_M and abs(origin_y) <= MAX_POSITION_M):
        raise fail(1, f"origin ({header[0]}, {header[1]}) is not finite, or beyond {MAX_POSITION_M:g} m")
    if not (0 <= width <= MAX_SIDE_CELLS and 0 <= height <= MAX_SIDE_CELLS):
        raise fail(1, f"size {width} x {height} is out of range 0..{MAX_SIDE_CELLS}")
    if not MIN_METERS_PER_CELL <= meters_per_cell <= MAX_METERS_PER_CELL:
        raise fail(1, f"meters_per_cell {header[4]} is not a positive cell size "
                      f"of {MIN_METERS_PER_CELL:g} to {MAX_METERS_PER_CELL:g} m")

    if len(lines) < height + 1:  # before making room for what a corrupt header may claim
        raise fail(len(lines) + 1, f"file ends after {len(lines) - 1} of {height} rows")
    cells = np.zeros((height, width), np.int8)
    for row in range(height):
        line_no = row + 2
        if line_no > len(lines):
            raise fail(line_no, f"file ends after {row} of {height} rows")
        fields = lines[line_no - 1].split()
        if len(fields) != width:
            raise fail(line_no, f"row {row} has {len(fields)} values, expected {width}")
        try:
            values = [int(v) for v in fields]
        except ValueError:
            raise fail(line_no, f"row {row} holds a value that is not an integer") from None
        if values and (min(values) < LOG_ODDS_MIN or max(values) > LOG_ODDS_MAX):  # before numpy: any size
            raise fail(line_no, f"row {row} holds a log-odds outside {LOG_ODDS_MIN}..{LOG_ODDS_MAX}")
        cells[row] = values
    for extra, line in enumerate(lines[height + 1:], start=height + 2):
        if line.strip():
            raise fail(extra, f"unexpected content after the {height} rows")
    return OccupancyGrid(cells, origin_x, origin_y, meters_per_cell)


def _format_number(value: float) -> str:
    """Shortest text that reads back as the same float, without a trailing '.0' (like C++ streams)."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def write_map(grid: OccupancyGrid, path: str | Path) -> None:
    """Write `grid` in the `.map` format, as the original course tools do (a space after every value)."""
    path = Path(path)
    header = " ".join([_format_number(grid.origin_x_m), _format_number(grid.origin_y_m),
                       str(grid.width), str(grid.height), _format_number(grid.meters_per_cell)])
    rows = ["".join(f"{v} " for v in row) for row in grid.cells.tolist()]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(header + "\n" + "".join(r + "\n" for r in rows))
    tmp.replace(path)  # atomic, so a crash mid-write never destroys the previous map
