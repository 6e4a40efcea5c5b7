"""Autonomous exploration over seeded worlds (rooms with boxes, mazes, corridor loops): success, collisions,
explored fraction, return-home error, simulated and wall time, against the seed report's ~50 % success.

Run: nice .venv/bin/python benchmarks/bench_exploration.py [--seeds 8] [--kinds boxes maze loop]
                                      [--particles 300] [--message-loss 0.1] [--json out/bench_exploration.json]
                                      [--methods pf graph]   (SLAM methods, each over every world; default SLAM's)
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

from explore.mission import MissionParams, run_mission
from mbot.robot.sim.worlds import make_world
from slam.slam import METHODS

SEED_SUCCESS = 0.5   # seed report III.C.2: "exploration failed after partial exploration for half of the tests"
TARGETS = "success 100 %, collisions 0, explored >= 95 %, home error <= 0.1 m, >= 10x real time"


def _row(method: str, kind: str, seed: int, r) -> dict:
    return {"method": method, "world": kind, "seed": seed, "result": r.result, "reason": r.reason, "sim_s": r.sim_s,
            "wall_s": r.wall_s, "cpu_s": r.cpu_s, "speedup": r.speedup, "collisions": r.collisions,
            "explored": r.map.explored_fraction, "home_error_m": r.home_error_m, "cell_accuracy": r.map.cell_accuracy,
            "walls_mapped": r.map.walls_mapped, "slam_rms_m": r.slam_rms_m, "slam_max_m": r.slam_max_m,
            "loop_closures": r.slam_counts.get("loop_closures_accepted", 0), "unsafe_paths": r.stats.unsafe_paths,
            "resends": r.stats.resends,
            "no_progress": r.stats.no_progress, "blacklisted": r.stats.frontier_failures}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=8, help="worlds of each kind (seeds 0..N-1; default 8)")
    parser.add_argument("--kinds", nargs="+", default=["boxes", "maze", "loop"], help="world generators")
    parser.add_argument("--particles", type=int, default=MissionParams.particles, help="SLAM particles")
    parser.add_argument("--max-time", type=float, default=MissionParams.max_sim_s, help="simulated s per mission")
    parser.add_argument("--message-loss", type=float, default=0.0,
                        help="drop paths, acknowledgements, controller statuses and maps with this probability")
    parser.add_argument("--methods", nargs="+", choices=METHODS, default=[MissionParams.method],
                        help=f"SLAM methods, each run over every world (default {MissionParams.method})")
    parser.add_argument("--json", help="also write every mission's figures to this file")
    args = parser.parse_args()

    print(f"# {platform.node()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f} at the start")
    all_rows = []
    for method in args.methods:
        rows = _missions(args, method)
        _summary(args, method, rows)
        all_rows += rows
    print(f"# load {os.getloadavg()[0]:.1f} at the end")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"rows": all_rows, "particles": args.particles,
                                               "time": time.strftime("%Y-%m-%d %H:%M")}, indent=1) + "\n")
    return 0 if all(r["result"] == "completed" for r in all_rows) else 1


def _missions(args: argparse.Namespace, method: str) -> list[dict]:
    rows = []
    print(f"SLAM method {method}")
    print(f"{'world':8} {'seed':>4} {'result':10} {'sim s':>7} {'wall s':>7} {'x rt':>6} {'coll':>4} "
          f"{'explored':>8} {'home m':>7} {'cells ok':>8} {'walls':>6} {'slam m':>7} {'max m':>6} {'unsafe':>6} {'stuck':>5}")
    for kind in args.kinds:
        for seed in range(args.seeds):
            world, start = make_world(kind, seed)
            params = MissionParams(seed=seed, method=method, particles=args.particles, max_sim_s=args.max_time,
                                   message_loss=args.message_loss)
            r = run_mission(world, start, params)
            row = _row(method, kind, seed, r)
            rows.append(row)
            print(f"{kind:8} {seed:4d} {r.result:10} {r.sim_s:7.1f} {r.wall_s:7.1f} {r.speedup:6.1f} "
                  f"{r.collisions:4d} {100 * r.map.explored_fraction:7.1f}% {r.home_error_m:7.3f} "
                  f"{100 * r.map.cell_accuracy:7.2f}% {100 * r.map.walls_mapped:5.1f}% {r.slam_rms_m:7.3f} {r.slam_max_m:6.3f} "
                  f"{r.stats.unsafe_paths:6d} {r.stats.no_progress:5d}" + (f"  {r.reason}" if r.reason else ""),
                  flush=True)
    return rows


def _summary(args: argparse.Namespace, method: str, rows: list[dict]) -> None:
    n = len(rows)
    ok = [r for r in rows if r["result"] == "completed"]
    sim, wall, cpu = (sum(r[k] for r in rows) for k in ("sim_s", "wall_s", "cpu_s"))
    print()
    count = args.particles or "adaptive (KLD)"
    print(f"{n} missions ({', '.join(args.kinds)}; {args.seeds} seeds each; SLAM {method}; {count} particles; "
          f"message loss {100 * args.message_loss:.0f}%)")
    print(f"{'':28} {'this stack':>14} {'seed report':>12}")
    print(f"{'success rate':28} {100 * len(ok) / n:13.0f}% {100 * SEED_SUCCESS:11.0f}%")
    print(f"{'missions with a collision':28} {sum(r['collisions'] > 0 for r in rows):14d} {'(crashed)':>12}")
    print(f"{'explored, min / mean':28} {100 * min(r['explored'] for r in rows):6.1f}/"
          f"{100 * statistics.mean(r['explored'] for r in rows):5.1f}% {'partial':>12}")
    if ok:
        homes = [r["home_error_m"] for r in ok]
        print(f"{'home error, max / mean (m)':28} {max(homes):6.3f}/{statistics.mean(homes):.3f}")
    print(f"{'cell accuracy, min / mean':28} {100 * min(r['cell_accuracy'] for r in rows):6.2f}/"
          f"{100 * statistics.mean(r['cell_accuracy'] for r in rows):5.2f}%")
    print(f"{'SLAM RMS, max / mean (m)':28} {max(r['slam_rms_m'] for r in rows):6.3f}/"
          f"{statistics.mean(r['slam_rms_m'] for r in rows):.3f} (worst pose {max(r['slam_max_m'] for r in rows):.3f})")
    print(f"{'sim s per mission, mean/max':28} {sim / n:6.1f}/{max(r['sim_s'] for r in rows):.1f}")
    print(f"{'wall s per mission, mean/max':28} {wall / n:6.1f}/{max(r['wall_s'] for r in rows):.1f}")
    print(f"{'speed, whole stack':28} {sim / wall:12.1f}x real time (median mission "
          f"{statistics.median(r['speedup'] for r in rows):.1f}x, slowest {min(r['speedup'] for r in rows):.1f}x)")
    print(f"{'  per second of processor':28} {sim / cpu:12.1f}x (slowest mission "
          f"{min(r['sim_s'] / r['cpu_s'] for r in rows):.1f}x; the rest of wall time is other jobs)")
    print(f"targets: {TARGETS}")
    print()


if __name__ == "__main__":
    sys.exit(main())
