"""Graph SLAM (`--method graph`) on the real laser datasets and the bundled logs: the online poses (what
SLAM_POSE said at each scan) and the final corrected trajectory (every node after the last optimization)
against the reference, loop closures, CPU per scan and memory.

    .venv/bin/python benchmarks/bench_graph_slam.py [--only NAME] [--out DIR]
    .venv/bin/python benchmarks/bench_graph_slam.py --building 50    # memory: a generated 50 m x 50 m building

The datasets are converted with `mbot import carmen` into DIR once (see benchmarks/bench_slam_datasets.py,
whose conversion this reuses). The map is published only when a loop closure moved it (map period 1e5 s;
the node sends the corrected map with the corrected pose), so the CPU figure is SLAM's own and those maps';
`bench_slam_datasets.py --method graph` times the whole `mbot slam --log`.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import resource
import sys
import time
from pathlib import Path

import numpy as np

from bench_slam_datasets import logs_to_run
from mbot import channels
from mbot.geometry import Pose, compose, relative_pose
from mbot.scan import RPLIDAR_MAX_RANGE_M, LidarScan
from mbot.robot.sim import worlds
from mbot.runtime import feed_log
from slam.evaluation import track_errors
from slam.node import SlamNode, SlamNodeParams
from slam.slam import GRAPH, SlamParams, make_slam

SCAN_SPACING_M = 0.25      # the generated building's scans: one every this much of path ...
SCAN_TURN_RAD = 0.3        # ... or of turn on the spot at a corner
BEAMS = 360


def run(name: str, path: Path) -> str:
    node = SlamNode(SlamNodeParams(slam=SlamParams(method=GRAPH), record_trajectory=True, map_period_s=1e5))
    per_scan: list[float] = []
    handle = node._handle   # the node's work on each scan, timed in processor time (the load moves wall time)

    def timed(scan, pose):
        start = time.process_time()
        handle(scan, pose)
        per_scan.append(time.process_time() - start)

    node._handle = timed
    cpu = time.process_time()
    feed_log(path, [node], channels=[channels.LIDAR, channels.ODOMETRY, channels.TRUE_POSE], strict=False)
    cpu = time.process_time() - cpu
    return _row(name, node.slam, node.record.trajectory, node.record.truth, per_scan, cpu)


def _row(name: str, slam, online: list[Pose], truth: list[Pose], per_scan_s: list[float], cpu_s: float) -> str:
    """The table row of a run: the online poses and the graph's final ones against `truth`, closures, cost."""
    errors = [track_errors(poses, truth) for poses in (online, slam.graph.poses)]
    worst = [float(np.max(np.hypot(e.errors[:, 0], e.errors[:, 1]))) for e in errors]
    s, grid = slam.stats, slam.grid
    return (f"| {name} | {' / '.join(f'{v:.3f}' for v in errors[0].rms)} | {worst[0]:.2f} | "
            f"{' / '.join(f'{v:.3f}' for v in errors[1].rms)} | {worst[1]:.2f} | {s.loop_closures_found}/"
            f"{s.loop_closures_accepted} | {s.scans} | {_cost(per_scan_s, cpu_s, s.scans)} | "
            f"{grid.width}x{grid.height} | {slam.nbytes / 1e6:.0f} |")


def _cost(per_scan_s: list[float], cpu_s: float, scans: int) -> str:
    """'median / p95 / mean' processor ms per scan (the mean over the whole run, log reading included)."""
    median, p95 = np.percentile(per_scan_s, [50, 95]) * 1e3 if per_scan_s else (math.nan, math.nan)
    return f"{median:.1f} / {p95:.1f} / {1000 * cpu_s / max(scans, 1):.1f}"


def _corridor_centres(free: np.ndarray) -> list[int]:
    """Centres of the runs of indices where `free` is True (whole corridors across the building)."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], free.astype(np.int8), [0]))))
    return [int((a + b - 1) // 2) for a, b in zip(edges[::2], edges[1::2])]


def building_route(world) -> list[Pose]:
    """A serpentine through a `worlds.loops` building: up and down every corridor that crosses it from south
    to north (those are never walled off), along the southern and northern corridors between them, then home
    along the southern one; a pose every SCAN_SPACING_M along the way, and every SCAN_TURN_RAD when turning
    on the spot."""
    mpc = world.meters_per_cell
    border = int(math.ceil(worlds.WALL_M / mpc))
    inner = world.walls[border:-border, border:-border] != 0
    xs = [world.origin_x_m + (i + border + 0.5) * mpc for i in _corridor_centres(~inner.any(axis=0))]
    ys = [world.origin_y_m + (j + border + 0.5) * mpc for j in _corridor_centres(~inner.any(axis=1))]
    south, north = ys[0], ys[-1]
    corners = [(xs[0], south)]
    for k, x in enumerate(xs):
        ends = (south, north) if k % 2 == 0 else (north, south)
        corners += [(x, ends[0]), (x, ends[1])] + ([(xs[k + 1], ends[1])] if k + 1 < len(xs) else [])
    corners += [(xs[-1], south), (xs[0], south)]     # home along the southern corridor: loops to close
    poses = [Pose(corners[0][0], corners[0][1], math.pi / 2)]
    for (x0, y0), (x1, y1) in zip(corners, corners[1:]):
        length = math.hypot(x1 - x0, y1 - y0)
        if length < 1e-9:
            continue
        heading = math.atan2(y1 - y0, x1 - x0)
        turn = math.remainder(heading - poses[-1].theta, 2 * math.pi)
        for f in np.linspace(0, 1, int(math.ceil(abs(turn) / SCAN_TURN_RAD)) + 1)[1:]:
            poses.append(Pose(x0, y0, poses[-1].theta + f * turn if f < 1 else heading))
        for f in np.linspace(0, 1, int(math.ceil(length / SCAN_SPACING_M)) + 1)[1:]:
            poses.append(Pose(float(x0 + f * (x1 - x0)), float(y0 + f * (y1 - y0)), heading))
    return [Pose(p.x, p.y, p.theta, 1_000_000 + 200_000 * k) for k, p in enumerate(poses)]


def run_building(side_m: float, seed: int = 0) -> str:
    """Graph SLAM on scans cast in a generated side_m x side_m building (`worlds.loops`) along
    `building_route`, with odometry 2 % long and turning 1 % too far: errors, cost, memory."""
    world, _ = worlds.loops(seed, side_m, side_m)
    truth = building_route(world)
    rng = np.random.default_rng(seed)
    angles = np.linspace(0, 2 * np.pi, BEAMS, endpoint=False)
    slam = make_slam(SlamParams(method=GRAPH), truth[0])
    odometry, online, per_scan = truth[0], [], []
    for k, pose in enumerate(truth):
        if k:
            dx, dy, dtheta = relative_pose(truth[k - 1], pose)
            odometry = compose(odometry, (1.02 * dx, 1.02 * dy, 1.01 * dtheta), pose.utime)
        ranges = world.raycast(np.full(BEAMS, pose.x), np.full(BEAMS, pose.y), pose.theta - angles, RPLIDAR_MAX_RANGE_M)
        ranges = np.where(ranges < RPLIDAR_MAX_RANGE_M, ranges + 0.005 * rng.standard_normal(BEAMS), 0.0)
        scan = LidarScan(pose.utime, ranges.astype(np.float32), angles.astype(np.float32),
                         np.full(BEAMS, pose.utime, np.int64), np.full(BEAMS, 47.0, np.float32))
        start = time.process_time()
        online.append(slam.update(scan, odometry))
        per_scan.append(time.process_time() - start)
    path_m = sum(a.distance_to(b) for a, b in zip(truth, truth[1:]))
    return _row(f"building {side_m:g} m x {side_m:g} m (loops seed {seed}, {path_m:.0f} m)", slam, online, truth,
                per_scan, sum(per_scan))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", action="append", default=[], metavar="NAME", help="only this log (repeatable)")
    parser.add_argument("--out", default="out/bench_graph_slam", help="folder for the converted logs")
    parser.add_argument("--building", type=float, metavar="SIDE_M",
                        help="instead of the logs: a generated square building of this side (memory)")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"# {platform.node()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}, python {platform.python_version()}")
    print("| log | online RMS x / y / theta (m, m, rad) | online max (m) | final RMS x / y / theta | final max (m) "
          "| loop closures found/accepted | scans | CPU ms/scan median / p95 / mean | map cells | graph SLAM MB |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    if args.building:
        print(run_building(args.building), flush=True)
    for name, path in [] if args.building else logs_to_run(out, args.only):
        print(run(name, path), flush=True)
    print(f"peak RSS of this process: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3:.0f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
