"""`mbot map`: describe a map file (`show`, optionally as a PNG) or convert between `.map` and ROS YAML + PGM."""

from __future__ import annotations

import argparse
from pathlib import Path

from mbot.cli import output_file, positive_int
from mbot.errors import UserError
from mbot.maps.load import ROS_SUFFIXES, SUFFIXES, load_map, map_suffix, save_map
from mbot.maps.image import save_png
from mbot.maps.rosmap import WRITE_MODES

USAGE = "mbot map show FILE [--png PNG] | mbot map convert SRC DST [--mode MODE] | mbot map FILE"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.usage = USAGE
    parser.add_argument("action", metavar="show|convert|FILE",
                        help="'show FILE' describes a map (a bare FILE does too); 'convert SRC DST' rewrites SRC "
                             f"as DST, each a {'/'.join(SUFFIXES)} file (a ROS map: YAML with a PGM image beside it)")
    parser.add_argument("paths", nargs="*", metavar="FILE", help="the file(s) the action works on")
    parser.add_argument("--png", type=output_file(".png"), help="show: also write the map as a PNG here")
    parser.add_argument("--pixels-per-cell", type=positive_int, default=2, help="PNG scale (default 2)")
    parser.add_argument("--mode", choices=WRITE_MODES, default=WRITE_MODES[0],
                        help="convert to a ROS map: 'trinary' writes map_saver's occupied 0, free 254, unknown 205; "
                             "'raw' writes occupancies 0..100 that keep more of the log-odds, unknown 255 "
                             f"(default {WRITE_MODES[0]})")


def show(map_file: str, png: str | None, pixels_per_cell: int) -> None:
    grid = load_map(map_file)
    occupied, free = int(grid.occupied().sum()), int(grid.free().sum())
    print(f"{map_file}: {grid.width} x {grid.height} cells of {grid.meters_per_cell} m, origin "
          f"({grid.origin_x_m}, {grid.origin_y_m}); {occupied} occupied, {free} free, "
          f"{grid.width * grid.height - occupied - free} unknown")
    if png:
        save_png(grid, png, pixels_per_cell)
        print(f"wrote {png}")


def convert(source: str, target: str, mode: str) -> None:
    if map_suffix(Path(target)) not in ROS_SUFFIXES and mode != WRITE_MODES[0]:
        raise UserError(f"--mode {mode} is for a ROS map (DST .yaml), not {target}")
    grid = load_map(source)  # read in full before anything is written
    try:
        output_file()(target)  # a folder or an unwritable place is refused before writing
    except argparse.ArgumentTypeError as err:
        raise UserError(f"DST: {err}") from None
    for path in save_map(grid, target, mode):
        print(f"wrote {path}")


def run(args: argparse.Namespace) -> int:
    if args.action == "convert":
        if len(args.paths) != 2:
            raise UserError(f"convert needs SRC and DST, got {len(args.paths)} file(s) (usage: {USAGE})")
        if args.png:
            raise UserError("--png is for show; convert writes the file DST names")
        convert(*args.paths, args.mode)
        return 0
    files = args.paths if args.action == "show" else [args.action, *args.paths]
    if len(files) != 1:
        raise UserError(f"show needs one FILE, got {len(files)} (usage: {USAGE})")
    show(files[0], args.png, args.pixels_per_cell)
    return 0
