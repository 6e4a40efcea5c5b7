"""`mbot astar-test`: the original course's A* test on `.map` and `*_poses.txt` files (SPEC section 3).

    mbot astar-test MAPFILE POSESFILE      # one map
    mbot astar-test FOLDER                 # every X.map in FOLDER that has an X_poses.txt

A poses file holds N, then N lines `start_x start_y goal_x goal_y should_exist`. Each pair is planned
(by default as the original test: robot radius 0.1 m) and counts as correct when "a valid path was
found" equals should_exist, where valid is the original check: at least two poses, and no cell within
the robot radius of any pose has log-odds > 0. Per map the planning times of successful and failed
attempts are reported (mean, median, max, std dev in microseconds, the seed's Table XIV); the distance
grid is built once per map, before the timed attempts, as the original test sets the map first.
Exit status: 0 when every pair is correct, 1 when any is not, 2 for a file that cannot be read.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mbot.cli import make_output_folder, positive_int
from mbot.errors import UserError
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.maps.mapfile import read_map
from planner.astar import AStarParams, PlanResult, plan_path, prepare, warm_up
from planner.cli import add_astar_arguments, astar_params_from_args
from planner.distance import DistanceGrid

ORIGINAL_ROBOT_RADIUS_M = 0.1
POSES_SUFFIX = "_poses.txt"


@dataclass(frozen=True)
class PosePair:
    start: Pose
    goal: Pose
    should_exist: bool


def read_poses(path: str | Path) -> list[PosePair]:
    """Read a poses file: N, then N lines 'start_x start_y goal_x goal_y should_exist' (0 or 1)."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as err:
        raise UserError(f"{path}: cannot read poses file: {err}") from None
    numbered = [(k, line.split()) for k, line in enumerate(lines, start=1) if line.strip()]
    if not numbered:
        raise UserError(f"{path}:1: empty file, expected the number of pairs N on the first line")
    first_line, first = numbered[0]
    if len(first) != 1 or not first[0].isdecimal():
        raise UserError(f"{path}:{first_line}: expected the number of pairs N, got '{' '.join(first)}'")
    count = int(first[0])
    rows = numbered[1:]
    if len(rows) != count:
        raise UserError(f"{path}: the first line says {count} pairs but {len(rows)} follow")
    pairs = []
    for line_no, fields in rows:
        try:
            values = [float(v) for v in fields]
        except ValueError:
            values = []
        if len(values) != 5 or not all(math.isfinite(v) for v in values) or values[4] not in (0.0, 1.0):
            raise UserError(f"{path}:{line_no}: expected 'start_x start_y goal_x goal_y should_exist' "
                            f"(four numbers, then 0 or 1), got '{' '.join(fields)}'")
        sx, sy, gx, gy, exists = values
        pairs.append(PosePair(Pose(sx, sy, 0.0), Pose(gx, gy, 0.0), exists == 1.0))
    return pairs


def original_path_check(grid: OccupancyGrid, path: list[Pose], robot_radius_m: float) -> bool:
    """The course's validity check: two poses or more, and no cell within the radius of any pose has
    log-odds > 0 (cells outside the grid count as unknown, log-odds 0)."""
    if len(path) < 2:
        return False
    mpc = grid.meters_per_cell
    reach = int(math.ceil(robot_radius_m / mpc))
    for pose in path:
        ci, cj = grid.cell_of(pose.x, pose.y)
        for dj in range(-reach, reach + 1):
            for di in range(-reach, reach + 1):
                if math.sqrt(di * di + dj * dj) * mpc > robot_radius_m:
                    continue
                i, j = ci + di, cj + dj
                if grid.contains_cell(i, j) and grid.cells[j, i] > 0:
                    return False
    return True


@dataclass
class PairOutcome:
    pair: PosePair
    result: PlanResult
    valid: bool                 # the original check on the path
    times_us: list[float]

    @property
    def correct(self) -> bool:
        return self.valid == self.pair.should_exist


@dataclass
class MapReport:
    name: str
    grid: OccupancyGrid
    prepare_us: float           # distance grid and search arrays, once per map
    outcomes: list[PairOutcome] = field(default_factory=list)

    @property
    def correct(self) -> int:
        return sum(o.correct for o in self.outcomes)

    def times_us(self, found: bool | None = None) -> list[float]:
        """Every timed attempt, or only those that found (True) or did not find (False) a path."""
        return [t for o in self.outcomes if found is None or o.result.found == found for t in o.times_us]


def time_stats(times_us: list[float]) -> tuple[int, float, float, float, float]:
    """(count, mean, median, max, population std dev), NaN when there are none."""
    if not times_us:
        return 0, math.nan, math.nan, math.nan, math.nan
    a = np.asarray(times_us)
    return a.size, float(a.mean()), float(np.median(a)), float(a.max()), float(a.std())


def run_map(name: str, grid: OccupancyGrid, pairs: list[PosePair], params: AStarParams, repeat: int = 1) -> MapReport:
    """Plan every pair `repeat` times on one distance grid, timing each `plan_path` call."""
    t0 = time.perf_counter_ns()
    distances = DistanceGrid.from_grid(grid, params.unknown_is_obstacle)
    prepare(distances, params)
    report = MapReport(name, grid, (time.perf_counter_ns() - t0) / 1000)
    for pair in pairs:
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter_ns()
            result = plan_path(grid, pair.start, pair.goal, params, distances)
            times.append((time.perf_counter_ns() - t0) / 1000)
        valid = original_path_check(grid, result.path, params.robot_radius_m)
        report.outcomes.append(PairOutcome(pair, result, valid, times))
    return report


def _stats_row(label: str, times_us: list[float]) -> str:
    n, mean, median, peak, std = time_stats(times_us)
    if n == 0:
        return f"  {label:<12}{n:>6}"
    return f"  {label:<12}{n:>6}{mean:>10.1f}{median:>10.1f}{peak:>10.1f}{std:>10.1f}"


def format_report(report: MapReport) -> str:
    g = report.grid
    lines = [f"{report.name}: {g.width} x {g.height} cells of {g.meters_per_cell} m, {len(report.outcomes)} pairs"]
    for k, o in enumerate(report.outcomes, start=1):
        p = o.pair
        got = (f"path of {len(o.result.path)} poses, {o.result.length_m:.2f} m" if o.valid
               else f"no path ({o.result.reason})" if not o.result.found else "path fails the original check")
        lines.append(f"  {k:>2} ({p.start.x:.2f}, {p.start.y:.2f}) -> ({p.goal.x:.2f}, {p.goal.y:.2f})  expected "
                     f"{'path' if p.should_exist else 'none'}, got {got}: {'correct' if o.correct else 'INCORRECT'}")
    lines.append(f"  {'time (us)':<12}{'count':>6}{'mean':>10}{'median':>10}{'max':>10}{'std dev':>10}")
    lines.append(_stats_row("successful", report.times_us(True)))
    lines.append(_stats_row("failed", report.times_us(False)))
    lines.append(f"  distance grid and search arrays: {report.prepare_us:.1f} us, once per map before the attempts")
    lines.append(f"  {report.correct} of {len(report.outcomes)} correct")
    return "\n".join(lines)


def format_table(reports: list[MapReport]) -> str:
    """Table XIV: per map, every attempt's time (successful and failed together)."""
    lines = ["Table XIV: path planning time per map, microseconds (successful and failed attempts)",
             f"{'map':<20}{'pairs':>6}{'correct':>8}{'mean':>10}{'median':>10}{'max':>10}{'std dev':>10}"]
    for r in reports:
        _n, mean, median, peak, std = time_stats(r.times_us())
        lines.append(f"{r.name:<20}{len(r.outcomes):>6}{r.correct:>8}"
                     f"{mean:>10.1f}{median:>10.1f}{peak:>10.1f}{std:>10.1f}")
    return "\n".join(lines)


def find_map_pairs(folder: Path) -> list[tuple[Path, Path]]:
    """(X.map, X_poses.txt) for every X.map in `folder` that has a poses file, sorted by name."""
    return [(m, m.with_name(m.stem + POSES_SUFFIX)) for m in sorted(folder.glob("*.map"))
            if m.with_name(m.stem + POSES_SUFFIX).is_file()]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("map", metavar="MAPFILE|FOLDER", help="a .map file, or a folder of X.map with X_poses.txt")
    parser.add_argument("poses", metavar="POSESFILE", nargs="?", help="the poses file (with a MAPFILE)")
    add_astar_arguments(parser, robot_radius_m=ORIGINAL_ROBOT_RADIUS_M)
    parser.add_argument("--repeat", type=positive_int, default=1, help="plan each pair this many times (default 1)")
    parser.add_argument("--png", metavar="DIR", help="also draw each planned path on its map: DIR/X_N.png")


def _jobs(args: argparse.Namespace) -> list[tuple[Path, Path]]:
    target = Path(args.map)
    if target.is_dir():
        if args.poses:
            raise UserError(f"{target} is a folder: give either a folder, or a map file and a poses file")
        jobs = find_map_pairs(target)
        if not jobs:
            raise UserError(f"{target}: no X.map with an X{POSES_SUFFIX} beside it")
        return jobs
    if args.poses is None:
        raise UserError(f"{target}: give the poses file after the map file (or a folder)")
    return [(target, Path(args.poses))]


def run(args: argparse.Namespace) -> int:
    params = astar_params_from_args(args)
    loaded = [(m.name, read_map(m), read_poses(p)) for m, p in _jobs(args)]  # every file read before timing
    png_folder = make_output_folder(args.png, "--png") if args.png else None
    warm_up()
    reports = []
    for name, grid, pairs in loaded:
        report = run_map(name, grid, pairs, params, args.repeat)
        print(format_report(report), flush=True)
        if args.png:
            from planner.plot import save_report_pngs
            for written in save_report_pngs(report, params, png_folder):
                print(f"  wrote {written}")
        reports.append(report)
    if len(reports) > 1:
        print(format_table(reports))
    total, correct = sum(len(r.outcomes) for r in reports), sum(r.correct for r in reports)
    print(f"{correct} of {total} pairs correct" + ("" if correct == total else f": {total - correct} INCORRECT"))
    return 0 if correct == total else 1
