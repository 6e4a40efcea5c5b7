"""SLAM on the real laser datasets (../shared/datasets, converted with `mbot import carmen`) and the bundled logs:
RMS and maximum error against the reference, loop closures, ms per scan, map size, and worn-away walls.

    .venv/bin/python benchmarks/bench_slam_datasets.py [--mapping-only | --both] [--method M] [--only NAME]
        [--out DIR] [-- any further `mbot slam` options, e.g. --particles 500 --map-rule seed]

Each log runs `mbot slam --log` in-process (slam/replay.py) with the options given (`--method` is passed
through to `mbot slam`); the map PNG and the SLAM-vs-reference PNG of each run go to DIR/NAME-MODE/.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from mbot.cli import ArgumentParser
from mbot.tools.carmen_log import read_carmen
from mbot.tools.import_carmen import convert, write_log
from slam import cli as slam_cli
from slam.replay import replay, write_outputs

REPO = Path(__file__).resolve().parents[1]
LOGS = REPO / "logs"
DATASETS = next((p / "shared" / "datasets" for p in REPO.parents if (p / "shared" / "datasets").is_dir()),
                REPO.parent / "shared" / "datasets")
MIN_HITS = 20   # "often hit": cells that returns landed in this many times


def logs_to_run(out: Path, only: list[str]) -> list[tuple[str, Path]]:
    """(name, LCM log) for each dataset (converted into `out` once) and each bundled log."""
    runs = []
    for source in sorted(DATASETS.glob("*.log.gz")) if DATASETS.is_dir() else []:
        name = source.name.split("-")[0].split(".")[0]
        if only and name not in only:
            continue
        converted = out / f"{name}.log"
        if not converted.is_file():
            events, summary = convert(read_carmen(source))
            write_log(events, converted)
            print(f"converted {source.name}: {summary.line()}", flush=True)
        runs.append((name, converted))
    for log in sorted(LOGS.glob("*.log")):
        name = log.stem
        if not only or name in only:
            runs.append((name, log))
    return runs


def loop_closures(slam) -> str:
    """'found/accepted' from the SLAM's stats when it counts them, else 'n/a'."""
    stats = getattr(slam, "stats", None)
    if stats is None or not dataclasses.is_dataclass(stats):
        return "n/a"
    fields = {f.name: getattr(stats, f.name) for f in dataclasses.fields(stats)}
    found = next((v for k, v in fields.items() if "loop" in k and "found" in k), None)
    accepted = next((v for k, v in fields.items() if "loop" in k and "accept" in k), None)
    if found is None and accepted is None:
        return "n/a"
    return f"{found if found is not None else '?'}/{accepted if accepted is not None else '?'}"


def run_one(name: str, log: Path, slam_args: list[str], out: Path) -> str:
    """One replay; its table row."""
    parser = ArgumentParser(prog="mbot slam")
    slam_cli.add_arguments(parser)
    args = parser.parse_args(["--log", str(log), "--no-progress", *slam_args])
    node = slam_cli.node_from_args(args)
    times_ms: list[float] = []
    handle = node._handle   # timing the node's work on each scan, whatever SLAM runs inside it

    def timed(scan, pose):
        start = time.perf_counter()
        handle(scan, pose)
        times_ms.append(1e3 * (time.perf_counter() - start))

    node._handle = timed
    cpu_start = time.process_time()
    result = replay(log, node)
    cpu_s = time.process_time() - cpu_start
    mode = "mapping-only" if args.mapping_only else "full"
    write_outputs(out / f"{name}-{mode}", result, name=name)
    slam = node.slam
    grid = slam.grid if slam is not None else None
    errors = result.errors()
    if errors is not None and errors.errors.size:
        rx, ry, rt = errors.rms
        worst = float(np.max(np.hypot(errors.errors[:, 0], errors.errors[:, 1])))
        accuracy = f"{rx:.3f} | {ry:.3f} | {rt:.4f} | {worst:.3f}"
    else:
        accuracy = "n/a | n/a | n/a | n/a"
    share, often = slam.mapper.often_hit_free_share(MIN_HITS) if slam is not None else (math.nan, 0)
    size = f"{grid.width}x{grid.height} ({grid.width_m:.0f}x{grid.height_m:.0f} m)" if grid is not None else "-"
    median, p95 = (np.percentile(times_ms, [50, 95]) if times_ms else (math.nan, math.nan))
    return (f"| {name} | {mode} | {accuracy} | {loop_closures(slam)} | {median:.1f} | {p95:.1f} | "
            f"{len(times_ms)} | {result.wall_s:.1f} | {cpu_s:.1f} | {size} | {100 * share:.1f} % of {often} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--mapping-only", action="store_true", help="map from TRUE_POSE only")
    mode.add_argument("--both", action="store_true", help="full SLAM, then mapping-only, on each log")
    parser.add_argument("--method", help="passed to `mbot slam --method` (when it has one)")
    parser.add_argument("--only", action="append", default=[], metavar="NAME",
                        help="run only this log (intel, aces, obstacle_slam_10mx10m_5cm, ...); repeatable")
    parser.add_argument("--out", default="out/bench_slam_datasets", help="folder for converted logs and PNGs")
    args, slam_args = parser.parse_known_args()
    slam_args = [a for a in slam_args if a != "--"] + (["--method", args.method] if args.method else [])
    logging.getLogger().setLevel(logging.ERROR)  # the datasets' 3 s between scans trip the silence warnings
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    load = os.getloadavg()
    print(f"machine: {platform.machine()} {platform.processor() or platform.system()}, {os.cpu_count()} cores, "
          f"python {sys.version.split()[0]}; load {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}")
    print(f"mbot slam options: {' '.join(slam_args) or '(defaults)'}")
    print("| log | mode | RMS x (m) | RMS y (m) | RMS theta (rad) | max position error (m) | loop closures "
          "found/accepted | ms/scan median | ms/scan p95 | scans | wall s | CPU s | map cells | often-hit cells "
          f"(>= {MIN_HITS}) ending free |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    modes = [["--mapping-only"]] if args.mapping_only else [[], ["--mapping-only"]] if args.both else [[]]
    for name, log in logs_to_run(out, args.only):
        for extra in modes:
            print(run_one(name, log, slam_args + extra, out), flush=True)
    load = os.getloadavg()
    print(f"load at the end: {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}; PNGs in {out}/NAME-MODE/")


if __name__ == "__main__":
    main()
