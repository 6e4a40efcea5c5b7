"""The whole-stack mission on a large world (a 30 m x 50 m warehouse of racks, 1500 m2): real-time factor,
processor time per simulated second, and (with --profile) the top functions by cumulative time and each
package's share of the processor time.

Run: nice .venv/bin/python benchmarks/bench_scale.py [--max-time 300] [--profile 25] [--seed 0]
                                  [--world warehouse|maze] [--save-map out/warehouse.map]
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import time

import numpy as np

from explore.mission import MissionParams, run_mission
from mbot.geometry import Pose
from mbot.maps.mapfile import write_map
from mbot.robot.params import RobotParams
from mbot.robot.sim.world import World
from mbot.robot.sim.worlds import make_world

CELL_M = 0.05
PACKAGES = ("slam", "planner", "explore", "mbot", "numpy", "lcm")


def warehouse(width_m: float = 30.0, height_m: float = 50.0) -> tuple[World, Pose]:
    """Outer walls; two blocks of racks (1 m deep, 12 m long, 2 m aisles) with a hall between them and an
    open hall at each end; a few pillars in the halls. The start is in the bottom hall."""
    walls = np.zeros((round(height_m / CELL_M), round(width_m / CELL_M)), bool)

    def fill(x0: float, y0: float, x1: float, y1: float) -> None:
        walls[round(y0 / CELL_M):round(y1 / CELL_M), round(x0 / CELL_M):round(x1 / CELL_M)] = True

    fill(0, 0, width_m, 0.1), fill(0, height_m - 0.1, width_m, height_m)
    fill(0, 0, 0.1, height_m), fill(width_m - 0.1, 0, width_m, height_m)
    for y0 in (8.0, 30.0):                       # two blocks of racks, each 12 m long
        for x0 in np.arange(2.0, width_m - 3.0, 3.0):
            fill(x0, y0, x0 + 1.0, y0 + 12.0)
    for x, y in ((6.0, 4.0), (15.0, 4.5), (24.0, 4.0), (9.0, 25.0), (21.0, 25.0), (15.0, 46.0)):
        fill(x - 0.2, y - 0.2, x + 0.2, y + 0.2)  # pillars
    world = World(walls, 0.0, 0.0, CELL_M)
    start = Pose(width_m / 2, 2.0, np.pi / 2)
    radius = RobotParams().robot_radius_m
    world.check_start(start, radius)
    return world.fill_unreachable(start, radius), start


def package_shares(stats: pstats.Stats) -> dict[str, float]:
    """Processor seconds spent in each package's own code (tottime), by the file's path."""
    shares: dict[str, float] = {}
    for (path, _line, _name), (_cc, _nc, tottime, _ct, _callers) in stats.stats.items():  # type: ignore[attr-defined]
        parts = path.replace("\\", "/").split("/")
        package = next((p for p in PACKAGES if p in parts), "other")
        shares[package] = shares.get(package, 0.0) + tottime
    return shares


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", choices=("warehouse", "maze"), default="warehouse")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-time", type=float, default=300.0, help="simulated seconds (default 300)")
    parser.add_argument("--profile", type=int, default=0, metavar="N",
                        help="run under cProfile and print the top N functions by cumulative time")
    parser.add_argument("--save-map", help="also write the world as a .map file")
    args = parser.parse_args()

    world, start = warehouse() if args.world == "warehouse" else make_world("maze", args.seed)
    if args.save_map:
        write_map(world.to_grid(), args.save_map)
    area = world.walls.size * world.meters_per_cell ** 2
    print(f"{args.world}: {world.walls.shape[1]} x {world.walls.shape[0]} cells, {area:.0f} m2; "
          f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    params = MissionParams(seed=args.seed, max_sim_s=args.max_time)
    profiler = cProfile.Profile() if args.profile else None
    wall = time.perf_counter()
    if profiler:
        profiler.enable()
    result = run_mission(world, start, params)
    if profiler:
        profiler.disable()
    wall = time.perf_counter() - wall
    print(f"result {result.result} ({result.reason}); simulated {result.sim_s:.1f} s in {wall:.1f} s wall, "
          f"{result.speedup:.1f}x real time; {result.cpu_s:.1f} s cpu, "
          f"{result.cpu_s / result.sim_s:.3f} cpu s per simulated s; "
          f"explored {100 * result.map.explored_fraction:.1f}%, collisions {result.collisions}")
    if profiler:
        stats = pstats.Stats(profiler)
        total = sum(package_shares(stats).values())
        print("own time by package: " + ", ".join(
            f"{name} {100 * seconds / total:.0f}%" for name, seconds in
            sorted(package_shares(stats).items(), key=lambda kv: -kv[1])))
        stats.sort_stats("cumulative").print_stats(args.profile)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
