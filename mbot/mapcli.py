"""`mbot map`: describe a .map file and optionally render it as a PNG."""

from __future__ import annotations

import argparse

from mbot.cli import output_file, positive_int
from mbot.mapfile import read_map
from mbot.mapimage import save_png


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("map_file", help="a .map file")
    parser.add_argument("--png", type=output_file(".png"), help="write the map as a PNG here")
    parser.add_argument("--pixels-per-cell", type=positive_int, default=2, help="PNG scale (default 2)")


def run(args: argparse.Namespace) -> int:
    grid = read_map(args.map_file)
    occupied, free = int(grid.occupied().sum()), int(grid.free().sum())
    print(f"{args.map_file}: {grid.width} x {grid.height} cells of {grid.meters_per_cell} m, origin "
          f"({grid.origin_x_m}, {grid.origin_y_m}); {occupied} occupied, {free} free, "
          f"{grid.width * grid.height - occupied - free} unknown")
    if args.png:
        save_png(grid, args.png, args.pixels_per_cell)
        print(f"wrote {args.png}")
    return 0
