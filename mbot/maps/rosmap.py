"""ROS map_server maps: a YAML file of metadata naming a PGM image of the occupancy, read and written."""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from mbot.errors import UserError
from mbot.geometry import MAX_POSITION_M
from mbot.grid import LOG_ODDS_MAX, LOG_ODDS_MIN, MAX_METERS_PER_CELL, MIN_METERS_PER_CELL, OccupancyGrid
from mbot.maps.mapfile import MAX_SIDE_CELLS
from mbot.maps.pgm import PgmError, PgmImage, read_pgm, write_pgm

MODES = ("trinary", "scale", "raw")
WRITE_MODES = ("trinary", "raw")  # scale needs an alpha channel for unknown cells, which PGM has not
# What map_saver writes: these pixel values and thresholds, negate 0.
MAP_SAVER_OCCUPIED, MAP_SAVER_FREE, MAP_SAVER_UNKNOWN = 0, 254, 205
MAP_SAVER_OCCUPIED_THRESH, MAP_SAVER_FREE_THRESH = 0.65, 0.196
RAW_UNKNOWN = 255  # raw mode: any value above 100 is unknown; 255 is what -1 reads as in an unsigned byte
_REQUIRED = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")
_PLAIN_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*")  # needs no YAML quoting


class RosMapError(UserError):
    """A map_server YAML file that cannot be used; the message names the file and the key at fault."""


@dataclass(frozen=True)
class RosMapInfo:
    """The YAML's metadata; `image` resolved against the YAML's folder."""

    image: Path
    resolution_m: float
    origin_x_m: float
    origin_y_m: float
    negate: bool
    occupied_thresh: float
    free_thresh: float
    mode: str = "trinary"


def _load_yaml(path: Path) -> dict:
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise RosMapError(f"{path}: cannot read map file: {getattr(err, 'strerror', None) or err}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise RosMapError(f"{path}: not valid YAML{where}: {problem}") from None
    if not isinstance(data, dict):
        raise RosMapError(f"{path}: not a map_server YAML file: expected the keys {', '.join(_REQUIRED)}")
    missing = [key for key in _REQUIRED if key not in data]
    if missing:
        raise RosMapError(f"{path}: missing key{'s' if len(missing) > 1 else ''} {', '.join(missing)}")
    return data


def _number(path: Path, key: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise RosMapError(f"{path}: {key} {value!r} is not a finite number")
    return float(value)


def read_info(path: str | Path) -> RosMapInfo:
    """The metadata of a map_server YAML file, every key checked; RosMapError (one line) when wrong."""
    path = Path(path)
    data = _load_yaml(path)
    image = data["image"]
    if not isinstance(image, str) or not image.strip():
        raise RosMapError(f"{path}: image {image!r} is not a file name")
    resolution = _number(path, "resolution", data["resolution"])
    if not MIN_METERS_PER_CELL <= resolution <= MAX_METERS_PER_CELL:
        raise RosMapError(f"{path}: resolution {resolution:g} is not a cell size of "
                          f"{MIN_METERS_PER_CELL:g} to {MAX_METERS_PER_CELL:g} m")
    origin = data["origin"]
    if not isinstance(origin, list) or len(origin) != 3:
        raise RosMapError(f"{path}: origin {origin!r} is not [x, y, yaw]")
    x, y, yaw = (_number(path, "origin", v) for v in origin)
    if not (abs(x) <= MAX_POSITION_M and abs(y) <= MAX_POSITION_M):
        raise RosMapError(f"{path}: origin ({x:g}, {y:g}) is beyond {MAX_POSITION_M:g} m")
    if yaw != 0:
        raise RosMapError(f"{path}: origin yaw {yaw:g} is not 0: rotated maps are not supported "
                          "(rotate the image and set yaw 0)")
    negate = data["negate"]
    if isinstance(negate, float) or negate not in (0, 1):
        raise RosMapError(f"{path}: negate {negate!r} is not 0 or 1")
    occupied, free = (_number(path, key, data[key]) for key in ("occupied_thresh", "free_thresh"))
    if not (0 <= free <= occupied <= 1):
        raise RosMapError(f"{path}: thresholds free_thresh {free:g} and occupied_thresh {occupied:g} are not "
                          "0 <= free_thresh <= occupied_thresh <= 1")
    mode = data.get("mode", "trinary")
    if mode not in MODES:
        raise RosMapError(f"{path}: mode {mode!r} is not one of {', '.join(MODES)}")
    image_path = Path(image) if Path(image).is_absolute() else path.parent / image
    return RosMapInfo(image_path, resolution, x, y, bool(negate), occupied, free, mode)


def occupancy(image: PgmImage, info: RosMapInfo) -> np.ndarray:
    """map_server's occupancy of each pixel, 0..100 (float), NaN for unknown; row 0 the image's top.

    As map_server documents it, for a pixel value x (maxval M; 255 in 8-bit images): p = (M - x) / M, or
    x / M with `negate`; p > occupied_thresh is occupied (100), p < free_thresh free (0), and in between
    unknown in mode `trinary`, 99 (p - free_thresh) / (occupied_thresh - free_thresh) in mode `scale`. Mode
    `raw` takes x itself (negate does not apply) as the occupancy, and any x above 100 as unknown.
    """
    x = image.samples.astype(np.float64)
    if info.mode == "raw":
        return np.where(x <= 100, x, np.nan)
    p = x / image.maxval if info.negate else (image.maxval - x) / image.maxval
    between = np.nan
    if info.mode == "scale" and info.occupied_thresh > info.free_thresh:
        between = 99.0 * (p - info.free_thresh) / (info.occupied_thresh - info.free_thresh)
    return np.where(p > info.occupied_thresh, 100.0, np.where(p < info.free_thresh, 0.0, between))


def log_odds_from_occupancy(occupancy: np.ndarray) -> np.ndarray:
    """int8 log-odds of ROS occupancies (0..100, NaN unknown): 0 -> -128, 50 -> 0, 100 -> 127, NaN -> 0.

    Linear on each side of 50, so map_saver's three values give exactly the grids `World.to_grid` makes.
    """
    v = np.nan_to_num(np.asarray(occupancy, np.float64) - 50.0, nan=0.0)
    scaled = np.where(v > 0, v * (LOG_ODDS_MAX / 50.0), v * (-LOG_ODDS_MIN / 50.0))
    return np.clip(np.rint(scaled), LOG_ODDS_MIN, LOG_ODDS_MAX).astype(np.int8)


def occupancy_from_log_odds(cells: np.ndarray) -> np.ndarray:
    """Raw-mode pixels of int8 log-odds: 0..100 keeping the sign (> 50 occupied, < 50 free), unknown 255."""
    l = cells.astype(np.float64)
    v = np.where(l > 0, 50 + np.ceil(l * (50.0 / LOG_ODDS_MAX)), 50 + np.floor(l * (50.0 / -LOG_ODDS_MIN)))
    return np.where(l == 0, RAW_UNKNOWN, v).astype(np.uint8)


def read_ros_map(path: str | Path) -> OccupancyGrid:
    """The occupancy grid of a map_server YAML file and its PGM image (image row 0 is the map's top)."""
    info = read_info(path)
    try:
        image = read_pgm(info.image, MAX_SIDE_CELLS)
    except PgmError as err:
        raise RosMapError(f"{path}: {err}") from None  # both files named: the YAML may name the wrong image
    cells = np.flipud(log_odds_from_occupancy(occupancy(image, info)))
    return OccupancyGrid(np.ascontiguousarray(cells), info.origin_x_m, info.origin_y_m, info.resolution_m)


def _pixels(cells: np.ndarray, mode: str) -> np.ndarray:
    if mode == "raw":
        return occupancy_from_log_odds(cells)
    return np.where(cells > 0, MAP_SAVER_OCCUPIED,
                    np.where(cells < 0, MAP_SAVER_FREE, MAP_SAVER_UNKNOWN)).astype(np.uint8)


def write_ros_map(grid: OccupancyGrid, path: str | Path, mode: str = "trinary") -> list[Path]:
    """Write `path` (.yaml) and its image beside it (same name, .pgm) as map_saver does; returns both paths.

    `trinary`: occupied 0, free 254, unknown 205 (the sign of each log-odds); `raw`: 0..100 keeping the
    sign (see `occupancy_from_log_odds`), unknown 255.
    """
    if mode not in WRITE_MODES:
        raise ValueError(f"mode must be one of {WRITE_MODES}, got {mode!r}")
    if grid.width == 0 or grid.height == 0:
        raise UserError(f"{path}: an empty map ({grid.width} x {grid.height} cells) cannot be a PGM image")
    path = Path(path)
    image = path.with_suffix(".pgm")
    name = image.name if _PLAIN_NAME.fullmatch(image.name) else json.dumps(image.name)
    text = (f"image: {name}\nresolution: {float(grid.meters_per_cell)!r}\n"
            f"origin: [{float(grid.origin_x_m)!r}, {float(grid.origin_y_m)!r}, 0.0]\nnegate: 0\n"
            f"occupied_thresh: {MAP_SAVER_OCCUPIED_THRESH}\nfree_thresh: {MAP_SAVER_FREE_THRESH}\nmode: {mode}\n")
    path.parent.mkdir(parents=True, exist_ok=True)
    write_pgm(image, np.flipud(_pixels(grid.cells, mode)))
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)  # the YAML last: it names an image that is already complete
    return [path, image]
