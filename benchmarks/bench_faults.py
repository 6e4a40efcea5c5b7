"""Faults injected into whole missions (`mbot mission --fault`): for each fault and world, the result
(completed, or failed with its reason), collisions, home error and the simulated time lost against the same
mission without the fault.

Run: nice .venv/bin/python benchmarks/bench_faults.py [--seeds 3] [--kinds boxes maze loop]
                                  [--faults slam-kill lidar-silent ...] [--starts 20 40] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import logging
import statistics
import sys
import time
from pathlib import Path

from explore.mission import MissionParams, run_mission
from mbot.stack.faults import KINDS, FaultSpec
from mbot.robot.sim.worlds import make_world


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="worlds of each kind (seeds 0..N-1; default 3)")
    parser.add_argument("--kinds", nargs="+", default=["boxes", "maze", "loop"], help="world generators")
    parser.add_argument("--faults", nargs="+", default=list(KINDS), choices=list(KINDS), help="faults to inject")
    parser.add_argument("--starts", nargs="+", type=float, default=[20.0, 40.0],
                        help="simulated seconds after the start at which each fault begins (default 20 40)")
    parser.add_argument("--particles", type=int, default=MissionParams.particles, help="SLAM particles")
    parser.add_argument("--json", help="also write every mission's figures to this file")
    args = parser.parse_args()
    logging.basicConfig(level=logging.CRITICAL)

    rows = []
    wall = time.perf_counter()
    print(f"{'world':6} {'seed':>4} {'fault':26} {'result':10} {'sim s':>6} {'lost s':>6} {'coll':>4} "
          f"{'home m':>6} {'explored':>8}  reason")
    for kind in args.kinds:
        for seed in range(args.seeds):
            world, start = make_world(kind, seed)
            base = run_mission(world, start, MissionParams(seed=seed, particles=args.particles))
            print(f"{kind:6} {seed:4d} {'(none)':26} {base.result:10} {base.sim_s:6.1f} {'':>6} {base.collisions:4d} "
                  f"{base.home_error_m:6.3f} {100 * base.map.explored_fraction:7.1f}%  {base.reason}", flush=True)
            for name in args.faults:
                kind_of = KINDS[name]
                for t in ([0.0] if kind_of.start_s == 0 else args.starts):
                    spec = FaultSpec(name, t, kind_of.duration_s)
                    r = run_mission(world, start, MissionParams(seed=seed, particles=args.particles, faults=(spec,)))
                    lost = r.sim_s - base.sim_s
                    rows.append({"world": kind, "seed": seed, "fault": str(spec), "kind": name, "result": r.result,
                                 "reason": r.reason, "sim_s": r.sim_s, "lost_s": lost, "collisions": r.collisions,
                                 "home_error_m": r.home_error_m, "explored": r.map.explored_fraction,
                                 "baseline_result": base.result})
                    print(f"{kind:6} {seed:4d} {str(spec):26} {r.result:10} {r.sim_s:6.1f} {lost:6.1f} "
                          f"{r.collisions:4d} {r.home_error_m:6.3f} {100 * r.map.explored_fraction:7.1f}%  {r.reason}",
                          flush=True)

    print()
    print(f"{len(rows)} faulted missions in {time.perf_counter() - wall:.0f} s of wall time "
          f"({', '.join(args.kinds)}; seeds 0-{args.seeds - 1}; faults from {', '.join(f'{s:g}' for s in args.starts)} s)")
    print(f"{'fault':16} {'missions':>8} {'completed':>9} {'failed':>6} {'timeout':>7} {'collisions':>10} "
          f"{'lost s mean/max':>15} {'home m max':>10}")
    for name in args.faults:
        mine = [r for r in rows if r["kind"] == name]
        done = [r for r in mine if r["result"] == "completed"]
        lost = [r["lost_s"] for r in done]
        print(f"{name:16} {len(mine):8d} {len(done):9d} {sum(r['result'] == 'failed' for r in mine):6d} "
              f"{sum(r['result'] == 'timeout' for r in mine):7d} {sum(r['collisions'] for r in mine):10d} "
              f"{(f'{statistics.mean(lost):.1f}/{max(lost):.1f}' if lost else '-'):>15} "
              f"{max((r['home_error_m'] for r in done), default=float('nan')):10.3f}")
    reasons = sorted({r["reason"] for r in rows if r["result"] == "failed"})
    for reason in reasons:
        print(f"failed: {reason} ({sum(r['reason'] == reason for r in rows)}x)")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
