"""Full exploration missions on the large generated worlds (office floor, warehouse, building of loops,
cluttered home) over several seeds, each world with the baseline strategy (nearest frontier, explore_lite's)
and the default: per world the explored share, collisions, home error, distance driven, time to finish,
real-time factor and processor time per simulated second, and the default's distance and time against the
baseline's.

Run: nice .venv/bin/python benchmarks/bench_exploration_large.py [--worlds office warehouse building home]
         [--seeds 5] [--scale 1.0] [--strategies nearest cost] [--particles N] [--max-time 3600]
         [--method pf|graph] [--seed-first] [--stop-after S] [--json out/bench_exploration_large.json]
`--scale 0.5` halves every side of every world (a quarter of the area) for a shorter run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

from explore.cli import with_strategy
from explore.mission import MissionParams, run_mission
from explore.params import ExplorationParams
from explore.targets import Strategy
from slam.cli import add_method_argument
from mbot.robot.sim import worlds

# name -> (generator, full width and height in metres)
WORLDS = {"office": (worlds.office, 40.0, 30.0), "warehouse": (worlds.warehouse, 50.0, 30.0),
          "building": (worlds.loops, 30.0, 24.0), "home": (worlds.home, 12.0, 9.0)}
TARGETS = ("per world over 5 seeds: explored >= 99 %, 0 collisions, home within 0.1 m, completed; distance "
           "driven <= the nearest-frontier baseline's")


def mission_row(name: str, seed: int, scale: float, strategy: str, args: argparse.Namespace) -> dict:
    generator, width, height = WORLDS[name]
    world, start = generator(seed, width * scale, height * scale)
    params = MissionParams(seed=seed, particles=args.particles, max_sim_s=args.max_time, method=args.method,
                           exploration=with_strategy(ExplorationParams(), strategy))
    r = run_mission(world, start, params)
    return {"world": name, "seed": seed, "strategy": strategy, "area_m2": width * height * scale ** 2,
            "result": r.result, "reason": r.reason, "explored": r.map.explored_fraction, "seen": r.map.seen_fraction,
            "collisions": r.collisions,
            "home_error_m": r.home_error_m, "driven_m": r.driven_m, "sim_s": r.sim_s, "wall_s": r.wall_s,
            "cpu_s": r.cpu_s, "given_up": len(r.given_up), "targets": r.stats.targets_chosen,
            "retries": r.stats.retries}


def print_row(row: dict) -> None:
    print(f"{row['world']:9} {row['seed']:4d} {row['strategy']:8} {row['result']:10} "
          f"{100 * row['explored']:7.1f}% {100 * row['seen']:5.1f}% {row['collisions']:4d} {row['home_error_m']:7.3f} {row['driven_m']:8.1f} "
          f"{row['sim_s']:8.1f} {row['sim_s'] / row['wall_s']:6.1f} {row['cpu_s'] / row['sim_s']:7.3f} "
          f"{row['given_up']:5d}" + (f"  {row['reason']}" if row["reason"] else ""), flush=True)


def summarize(rows: list[dict], names: list[str], strategies: list[str]) -> None:
    print(f"\n{'world':9} {'strategy':8} {'n':>2} {'completed':>9} {'explored min/mean':>17} {'coll':>4} "
          f"{'home max m':>10} {'driven m':>9} {'finish s':>9} {'x rt':>5} {'cpu/sim':>7} {'vs base dist/time':>17}")
    for name in names:
        base = [r for r in rows if r["world"] == name and r["strategy"] == strategies[0]]
        for strategy in strategies:
            mine = [r for r in rows if r["world"] == name and r["strategy"] == strategy]
            if not mine:
                continue
            driven, finish = statistics.median(r["driven_m"] for r in mine), statistics.median(r["sim_s"] for r in mine)
            sim, wall, cpu = (sum(r[k] for r in mine) for k in ("sim_s", "wall_s", "cpu_s"))
            versus = ""
            if base and strategy != strategies[0]:
                pairs = [(r, b) for r in mine for b in base if b["seed"] == r["seed"]]
                versus = (f"{statistics.median(r['driven_m'] / b['driven_m'] for r, b in pairs):8.2f}/"
                          f"{statistics.median(r['sim_s'] / b['sim_s'] for r, b in pairs):.2f}") if pairs else ""
            print(f"{name:9} {strategy:8} {len(mine):2d} {sum(r['result'] == 'completed' for r in mine):9d} "
                  f"{100 * min(r['explored'] for r in mine):8.1f}/{100 * statistics.mean(r['explored'] for r in mine):5.1f}% "
                  f"{sum(r['collisions'] for r in mine):4d} {max(r['home_error_m'] for r in mine):10.3f} "
                  f"{driven:9.1f} {finish:9.1f} {sim / wall:5.1f} {cpu / sim:7.3f} {versus:>17}")
    print("(driven and finish: medians; x rt: simulated over wall time; cpu/sim: processor s per simulated s; "
          "vs base: medians of the per-seed ratios to the first strategy's)")


def write_json(path: str, rows: list[dict], args: argparse.Namespace) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps({"rows": rows, "args": vars(args), "time": time.strftime("%Y-%m-%d %H:%M")},
                                     indent=1) + "\n")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", nargs="+", choices=list(WORLDS), default=list(WORLDS))
    parser.add_argument("--seeds", type=int, default=5, help="seeds 0..N-1 of each world (default 5)")
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--scale", type=float, default=1.0, help="side length scale of every world (default 1)")
    parser.add_argument("--strategies", nargs="+", choices=[s.value for s in Strategy],
                        default=[Strategy.NEAREST.value, ExplorationParams().selection.scoring.strategy.value],
                        help="the first is the baseline (default: nearest and the default strategy)")
    parser.add_argument("--particles", type=int, default=MissionParams.particles)
    add_method_argument(parser)
    parser.add_argument("--max-time", type=float, default=3600.0, help="simulated s per mission (default 3600)")
    parser.add_argument("--seed-first", action="store_true",
                        help="run seed by seed over every world (default: world by world)")
    parser.add_argument("--stop-after", type=float, metavar="S",
                        help="start no further world and seed after S s of wall time (a time box)")
    parser.add_argument("--json", help="also write every mission's figures to this file")
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f} at the start; "
          f"{args.particles} particles; SLAM method {args.method}; scale {args.scale}")
    print(f"{'world':9} {'seed':>4} {'strategy':8} {'result':10} {'explored':>8} {'seen':>6} {'coll':>4} {'home m':>7} "
          f"{'driven m':>8} {'sim s':>8} {'x rt':>6} {'cpu/sim':>7} {'gave':>5}")
    rows = []
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    # seed by seed over every world (so a time-boxed run covers every world), or world by world
    order = ([(name, seed) for seed in seeds for name in args.worlds] if args.seed_first else
             [(name, seed) for name in args.worlds for seed in seeds])
    began = time.monotonic()
    for name, seed in order:
        if args.stop_after is not None and time.monotonic() - began > args.stop_after:
            print(f"stopped after {time.monotonic() - began:.0f} s of wall time (--stop-after): the missions "
                  f"from {name} seed {seed} on were not run", flush=True)
            break
        for strategy in args.strategies:
            rows.append(mission_row(name, seed, args.scale, strategy, args))
            print_row(rows[-1])
            if args.json:                   # after every mission: a run cut short keeps what it measured
                write_json(args.json, rows, args)
    summarize(rows, args.worlds, args.strategies)
    print(f"load {os.getloadavg()[0]:.1f} at the end; targets: {TARGETS}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
