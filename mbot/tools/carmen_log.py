"""CARMEN laser logs (ODOM, FLASER, RLASER, PARAM lines) read into plain scans and poses on one clock."""

from __future__ import annotations

import gzip
import math
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mbot.errors import UserError
from mbot.geometry import Pose, compose, interpolate, relative_pose, wrap_angle
from mbot.scan import LidarScan

FRONT, REAR = "FLASER", "RLASER"
# CARMEN's names for the lasers' offsets: metres ahead of the robot's centre (front laser, facing forward)
# and behind it (rear laser, facing backward), and for their maximum range
OFFSET_PARAMS = {"robot_frontlaser_offset": FRONT, "robot_rearlaser_offset": REAR}
MAX_RANGE_PARAMS = {"robot_front_laser_max": FRONT, "robot_rear_laser_max": REAR}
ODOMETRY_TIMES = ("auto", "stamps", "scans")
_POSE_FIELDS = 6        # x y theta odom_x odom_y odom_theta after the ranges of a laser line
_TAIL_FIELDS = 3        # timestamp host logger_timestamp


@dataclass(frozen=True)
class CarmenParams:
    """How CARMEN lines become scans.

    A laser line's n beams cover `fov_rad` starting at -fov/2 (beam 0 to the laser's right) in steps of
    fov/n, as CARMEN and GMapping read FLASER lines. Readings at or beyond `max_range_m` (the SICK LMS's 80 m
    unless a PARAM says otherwise) are no-returns.
    """

    max_range_m: float = 80.0
    fov_rad: float = math.pi
    # stamps this close to the one before count as equal: Intel's ODOM lines come in bursts ~1 ms apart
    # that moved 4 cm each (50 m/s taken at face value: the SLAM would see odometry jumps, not motion)
    same_stamp_s: float = 0.02
    # "stamps": every line at its own stamp; "scans": ODOM lines spread evenly between the laser lines around
    # them (for stamps that are arrival times in bursts); "auto": "scans" when the stamps would make more
    # than `max_fast_share` of the odometry's steps faster than `fast_mps`
    odometry_times: str = "auto"
    fast_mps: float = 3.0
    max_fast_share: float = 0.01

    def __post_init__(self) -> None:
        if self.odometry_times not in ODOMETRY_TIMES:
            raise ValueError(f"odometry_times must be one of {', '.join(ODOMETRY_TIMES)}, got {self.odometry_times}")


@dataclass
class CarmenLaser:
    """One laser line: its stamp (s), ranges (m, as logged), which laser, and the corrected pose it carries."""

    stamp_s: float
    ranges_m: np.ndarray
    laser: str
    laser_pose: Pose      # x y theta of the line: the laser's pose (corrected, in a corrected log)
    line: int


@dataclass
class CarmenLog:
    """The usable content of a CARMEN log, in file order, before stamps are made distinct."""

    odometry: list[tuple[float, Pose, int]] = field(default_factory=list)  # (stamp s, pose, line number)
    lasers: list[CarmenLaser] = field(default_factory=list)
    offsets_m: dict[str, float] = field(default_factory=lambda: {FRONT: 0.0, REAR: 0.0})
    max_ranges_m: dict[str, float] = field(default_factory=dict)
    ignored: Counter = field(default_factory=Counter)  # message names skipped (NEFF, SYNC, TRUEPOS, ...)
    # Corrected logs follow each laser line with an ODOM line repeating its corrected pose under a stamp of 0
    # or garbage (1e-42): the correcting SLAM's echo, not wheel odometry (it would jump by the drift)
    echoes: int = 0


def open_text(path: Path):
    """The file as text lines, gunzipped when it starts with gzip's magic bytes."""
    try:
        with open(path, "rb") as f:
            magic = f.read(2)
        return gzip.open(path, "rt", encoding="ascii", errors="replace") if magic == b"\x1f\x8b" else \
            open(path, encoding="ascii", errors="replace")
    except OSError as err:
        raise UserError(f"{path}: cannot read: {err.strerror or err}") from None


def read_carmen(path: str | Path) -> CarmenLog:
    """Parse a CARMEN log (plain or gzip); UserError naming the first damaged line."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: no such CARMEN log file")
    log = CarmenLog()
    number = 0
    try:
        with open_text(path) as lines:
            for number, text in enumerate(lines, 1):
                _parse_line(log, text.split(), number)
    except (EOFError, OSError, gzip.BadGzipFile) as err:
        raise UserError(f"{path}: line {number + 1}: unreadable ({err})") from None
    except _LineError as err:
        raise UserError(f"{path}: line {err.line}: {err}") from None
    if not log.lasers:
        raise UserError(f"{path}: no FLASER or RLASER line (is it a CARMEN log?)")
    return log


class _LineError(ValueError):
    def __init__(self, message: str, line: int) -> None:
        super().__init__(message)
        self.line = line


def _numbers(fields: list[str], line: int, what: str) -> list[float]:
    try:
        values = [float(f) for f in fields]
    except ValueError:
        raise _LineError(f"{what}: a field is not a number", line) from None
    if not all(math.isfinite(v) for v in values):
        raise _LineError(f"{what}: a field is not finite", line)
    return values


def _parse_line(log: CarmenLog, fields: list[str], line: int) -> None:
    if not fields or fields[0].startswith("#"):
        return
    name = fields[0]
    if name == "PARAM":
        if len(fields) < 3:
            raise _LineError("PARAM: expected a name and a value", line)
        if fields[1] in OFFSET_PARAMS or fields[1] in MAX_RANGE_PARAMS:
            (value,) = _numbers(fields[2:3], line, f"PARAM {fields[1]}")
            if fields[1] in OFFSET_PARAMS:
                log.offsets_m[OFFSET_PARAMS[fields[1]]] = value
            elif value > 0:
                log.max_ranges_m[MAX_RANGE_PARAMS[fields[1]]] = value
            else:
                raise _LineError(f"PARAM {fields[1]}: a maximum range must be positive, got {value:g}", line)
    elif name == "ODOM":
        # ODOM x y theta tv rv accel timestamp host logger_timestamp
        if len(fields) != 10:
            raise _LineError(f"ODOM: expected 10 fields, got {len(fields)}", line)
        x, y, theta, stamp = _numbers(fields[1:4] + fields[7:8], line, "ODOM")
        pose = Pose(x, y, wrap_angle(theta))
        if log.lasers and log.lasers[-1].laser_pose == pose:
            log.echoes += 1
        else:
            log.odometry.append((stamp, pose, line))
    elif name in (FRONT, REAR):
        log.lasers.append(_parse_laser(fields, line))
    else:
        log.ignored[name] += 1


def _parse_laser(fields: list[str], line: int) -> CarmenLaser:
    """FLASER/RLASER n r_0 .. r_(n-1) x y theta odom_x odom_y odom_theta timestamp host logger_timestamp."""
    name = fields[0]
    if len(fields) < 2:
        raise _LineError(f"{name}: no beam count", line)
    try:
        n = int(fields[1])
    except ValueError:
        raise _LineError(f"{name}: beam count '{fields[1]}' is not an integer", line) from None
    expected = 2 + n + _POSE_FIELDS + _TAIL_FIELDS
    if n < 1 or len(fields) != expected:
        raise _LineError(f"{name}: {n} beams need {expected} fields, got {len(fields)}", line)
    values = _numbers(fields[2:2 + n + 3] + fields[2 + n + _POSE_FIELDS:3 + n + _POSE_FIELDS], line, name)
    ranges = np.asarray(values[:n], np.float64)
    if (ranges < 0).any():
        raise _LineError(f"{name}: a negative range", line)
    x, y, theta, stamp = values[n:]
    return CarmenLaser(stamp, ranges, name, Pose(x, y, wrap_angle(theta)), line)


def distinct_stamps(stamps: Iterable[float], same_s: float = 0.0) -> np.ndarray:
    """Stamps (s, in the file's order) made increasing: a stamp older than the one before it takes that one,
    and each run of stamps each within `same_s` of the one before (equal ones when 0) is spread evenly over the
    interval to the next stamp beyond, so events logged with coarse stamps (6 significant digits: 10 s steps
    late in a long log) or in bursts keep their order and pace; a last run is spread over the median interval."""
    t = np.maximum.accumulate(np.asarray(list(stamps), np.float64))
    out = t.copy()
    if t.size < 2:
        return out
    steps = np.diff(t)
    positive = steps[steps > same_s]
    last_gap = float(np.median(positive)) if positive.size else 1.0
    i = 0
    while i < t.size:
        j = i
        while j + 1 < t.size and t[j + 1] - t[j] <= same_s:
            j += 1
        if j > i:
            gap = (t[j + 1] - t[i]) if j + 1 < t.size else last_gap
            out[i:j + 1] = t[i] + gap * np.arange(j - i + 1) / (j - i + 1)
        i = j + 1
    return out


def between_anchors(stamps: np.ndarray, anchors: np.ndarray) -> np.ndarray:
    """`stamps` (increasing) with the events between two anchors (a bool mask; the first and last events
    count as anchors too) spread evenly between the anchors' stamps, in their order."""
    keep = anchors.copy()
    keep[0] = keep[-1] = True
    known = np.flatnonzero(keep)
    return np.interp(np.arange(stamps.size), known, stamps[known])


def fast_share(stamps: np.ndarray, poses: list[Pose], fast_mps: float) -> float:
    """The share of steps between consecutive `poses` (at `stamps`, s) longer than 5 cm and faster than
    `fast_mps`: what the SLAM takes for odometry jumps."""
    if len(poses) < 2:
        return 0.0
    xy = np.array([(p.x, p.y) for p in poses])
    step = np.hypot(*np.diff(xy, axis=0).T)
    dt = np.diff(stamps)
    fast = (step > 0.05) & (step > fast_mps * dt)
    return float(np.count_nonzero(fast)) / step.size


def laser_scan(laser: CarmenLaser, utime: int, offset_m: float, params: CarmenParams,
               max_range_m: float | None = None) -> LidarScan:
    """The line as a scan from the robot's centre, thetas clockwise (SPEC section 3), no-returns as range 0.

    A laser off the centre (`offset_m` ahead for the front laser, behind for the rear one, which faces
    backward) has each return moved to where it lies from the centre, so the end points stay exact.
    Every beam is stamped `utime`: the corrected pose belongs to the scan as a whole.
    """
    n = laser.ranges_m.size
    step = params.fov_rad / n
    angles = -params.fov_rad / 2 + step * np.arange(n)           # counter-clockwise, in the laser's frame
    rear = laser.laser == REAR
    heading = angles + (math.pi if rear else 0.0)
    position = -offset_m if rear else offset_m
    limit = params.max_range_m if max_range_m is None else max_range_m
    r = laser.ranges_m
    ex, ey = position + r * np.cos(heading), r * np.sin(heading)
    ranges = np.hypot(ex, ey)
    directions = np.where(r > 0, np.arctan2(ey, ex), heading)
    ranges = np.where((r >= limit) | (r == 0), 0.0, ranges)
    thetas = -(np.remainder(directions + math.pi, 2 * math.pi) - math.pi)   # wrapped, then clockwise
    return LidarScan(int(utime), ranges.astype(np.float32), thetas.astype(np.float32),
                     np.full(n, int(utime), np.int64), np.zeros(n, np.float32))


def robot_pose(laser: CarmenLaser, offset_m: float) -> Pose:
    """The robot's pose from a front laser's pose, the laser sitting `offset_m` ahead of the centre."""
    return compose(laser.laser_pose, (-offset_m, 0.0, 0.0))


def in_odometry_frame(poses: list[Pose], odometry: list[Pose]) -> list[Pose]:
    """`poses` (reference, time-ordered, with utimes) moved rigidly so the first one coincides with the
    odometry (time-ordered) interpolated at its time; unchanged without odometry."""
    if not poses or not odometry:
        return poses
    anchor = odometry_at(odometry, poses[0].utime)
    first = poses[0]
    return [compose(anchor, relative_pose(first, p), p.utime) for p in poses]


def odometry_at(odometry: list[Pose], utime: int) -> Pose:
    """The odometry interpolated at `utime` (held at either end)."""
    times = np.fromiter((p.utime for p in odometry), np.int64, len(odometry))
    k = int(np.searchsorted(times, utime))
    if k == 0:
        return odometry[0]
    if k >= len(odometry):
        return odometry[-1]
    return interpolate(odometry[k - 1], odometry[k], utime)
