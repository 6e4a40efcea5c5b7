"""Occupancy grids to and from files by suffix: `.map` (the course's text format) or ROS `.yaml` + `.pgm`."""

from __future__ import annotations

from pathlib import Path

from mbot.errors import UserError
from mbot.grid import OccupancyGrid
from mbot.maps.mapfile import read_map, write_map
from mbot.maps.rosmap import read_ros_map, write_ros_map

ROS_SUFFIXES = (".yaml", ".yml")
SUFFIXES = (".map", *ROS_SUFFIXES)


def map_suffix(path: Path) -> str:
    """The suffix of a map file name, lower case; UserError when it is none of `SUFFIXES`."""
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise UserError(f"{path}: not a map file name: expected {', '.join(SUFFIXES)} (a ROS map's YAML, "
                        "not its image)")
    return suffix


def load_map(path: str | Path) -> OccupancyGrid:
    """The grid of a `.map` file or of a ROS map_server `.yaml`/`.yml` (with its image); UserError if bad."""
    path = Path(path)
    return read_ros_map(path) if map_suffix(path) in ROS_SUFFIXES else read_map(path)


def save_map(grid: OccupancyGrid, path: str | Path, ros_mode: str = "trinary") -> list[Path]:
    """Write `grid` as `path` says (`.map`, or `.yaml` + `.pgm` in `ros_mode`); returns the files written."""
    path = Path(path)
    if map_suffix(path) in ROS_SUFFIXES:
        return write_ros_map(grid, path, ros_mode)
    write_map(grid, path)
    return [path]


def save_map_and_ros(grid: OccupancyGrid, map_path: str | Path) -> list[Path]:
    """Write the `.map` and, beside it under the same name, the ROS `.yaml` + `.pgm` pair (map_saver's values)."""
    map_path = Path(map_path)
    ros = write_ros_map(grid, map_path.with_suffix(".yaml"))  # first: it refuses an empty map, before any file
    return save_map(grid, map_path) + ros
