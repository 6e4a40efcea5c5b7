"""Soak: the whole simulated stack (robot, firmware, lidar, SLAM, motion controller, exploration, then patrols
through the planner) for an hour of simulated time; memory (RSS and Python's traced allocations) and every
buffer's size each simulated minute, the curve as a PNG.

Run: nice .venv/bin/python benchmarks/bench_soak.py [--minutes 60] [--warmup 10] [--world boxes] [--seed 0] [--method pf]
                                 [--png docs/figures/soak_memory.png] [--json out/bench_soak.json]
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from dataclasses import asdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from explore.soak import SoakResult, SoakSample, run_soak  # noqa: E402
from slam.cli import add_method_argument  # noqa: E402
from mbot.robot.sim.worlds import make_world  # noqa: E402

MB = 1e6
MAX_GROWTH = 0.10    # the target: at most 10 % more memory at the end than after warm-up


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=60.0, help="simulated minutes (default 60)")
    parser.add_argument("--warmup", type=float, default=10.0, help="minutes before the reference sample (default 10)")
    parser.add_argument("--world", default="boxes", help="world generator (default boxes)")
    parser.add_argument("--seed", type=int, default=0, help="world and robot seed (default 0)")
    add_method_argument(parser)
    parser.add_argument("--png", default="docs/figures/soak_memory.png", help="where the memory curve goes")
    parser.add_argument("--no-trace", action="store_true",
                        help="without tracemalloc (it slows the stack and its own tables add to RSS)")
    parser.add_argument("--json", help="also write the result, every sample, here")
    parser.add_argument("--replot", metavar="JSON", help="only draw the PNG again from a --json file")
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    if args.replot:
        data = json.loads(Path(args.replot).read_text())
        data["samples"] = [SoakSample(**s) for s in data["samples"]]
        plot(SoakResult(**data), args.warmup, Path(args.png))
        print(f"wrote {args.png}")
        return 0

    world, start = make_world(args.world, args.seed)
    print(f"{args.world} world, seed {args.seed}: {world}; {args.minutes:g} simulated minutes")
    print(f"{'sim min':>7} {'wall s':>7} {'RSS MB':>7} {'traced MB':>9} {'events':>6}")

    def show(s: SoakSample) -> None:
        print(f"{s.sim_s / 60:7.0f} {s.wall_s:7.0f} {s.rss_bytes / MB:7.1f} {s.traced_bytes / MB:9.2f} "
              f"{s.pending_events:6d}", flush=True)

    result = run_soak(world, start, args.minutes * 60, 60.0, seed=args.seed, trace=not args.no_trace, progress=show,
                      method=args.method)
    report(result, args.warmup)
    plot(result, args.warmup, Path(args.png))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(asdict(result), indent=1) + "\n")
    print(f"wrote {args.png}")
    return 0


def _at(result: SoakResult, minutes: float) -> SoakSample:
    return min(result.samples, key=lambda s: abs(s.sim_s - minutes * 60))


def report(result: SoakResult, warmup_min: float) -> None:
    first, warm, last = result.samples[0], _at(result, warmup_min), result.samples[-1]
    print()
    print(f"exploration {result.exploration}; {result.patrol_goals} patrol goals, {result.patrol_reached} reached; "
          f"{result.collisions} collisions; {last.sim_s / max(last.wall_s, 1e-9):.1f}x real time")
    print(f"{'':22} {'start':>9} {'warm-up':>9} {'end':>9} {'growth':>8}")
    for label, get in (("RSS (MB)", lambda s: s.rss_bytes / MB), ("traced Python (MB)", lambda s: s.traced_bytes / MB),
                       ("runner events queued", lambda s: s.pending_events)):
        a, b, c = get(first), get(warm), get(last)
        print(f"{label:22} {a:9.2f} {b:9.2f} {c:9.2f} " + (f"{100 * (c - b) / b:7.1f}%" if b else "      -"))
    grown = {k: (warm.buffers.get(k, 0), v) for k, v in last.buffers.items() if v > warm.buffers.get(k, 0)}
    print(f"buffers watched: {len(last.buffers)}; larger at the end than after warm-up: "
          + (", ".join(f"{k} {a} -> {b}" for k, (a, b) in sorted(grown.items())) or "none"))
    largest = sorted(last.buffers.items(), key=lambda kv: -kv[1])[:5]
    print("largest at the end: " + ", ".join(f"{k} {v}" for k, v in largest))
    growth = (last.rss_bytes - warm.rss_bytes) / warm.rss_bytes
    print(f"RSS growth after warm-up {100 * growth:.1f}% (target <= {100 * MAX_GROWTH:.0f}%): "
          + ("flat" if growth <= MAX_GROWTH else "GROWING"))


def plot(result: SoakResult, warmup_min: float, path: Path) -> None:
    minutes = [s.sim_s / 60 for s in result.samples]
    fig, (rss, traced, queues) = plt.subplots(3, 1, figsize=(8, 8), sharex=True, height_ratios=(2, 2, 1.5))
    warm = _at(result, warmup_min)
    for ax, values, reference, label in (
            (rss, [s.rss_bytes / MB for s in result.samples], warm.rss_bytes / MB, "RSS of the whole process"),
            (traced, [s.traced_bytes / MB for s in result.samples], warm.traced_bytes / MB,
             "Python allocations (tracemalloc)")):
        ax.plot(minutes, values, "o-", ms=3, label=label)
        ax.axhline(reference * (1 + MAX_GROWTH), color="tab:red", ls="--", lw=1, label="10 % above it after warm-up")
        ax.axvline(warmup_min, color="grey", ls=":", lw=1)
        ax.set_ylim(0, max(max(values) * 1.25, 1.0))
        ax.set_ylabel("MB")
        ax.legend(loc="lower right", fontsize=8)
    rss.set_title(f"Soak: {minutes[-1]:.0f} simulated minutes of exploring and patrolling, "
                  f"{result.collisions} collisions")
    queues.plot(minutes, [s.pending_events for s in result.samples], "o-", ms=3, color="tab:green",
                label="events queued in the runner")
    longest = max(result.samples[-1].buffers, key=result.samples[-1].buffers.get)
    queues.plot(minutes, [s.buffers.get(longest, 0) for s in result.samples], "^-", ms=3, color="tab:purple",
                label=f"longest buffer ({longest})")
    queues.set_xlabel("simulated minutes")
    queues.set_ylabel("entries")
    queues.set_ylim(bottom=0)
    queues.legend(loc="center right", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
