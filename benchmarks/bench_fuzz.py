"""Fuzz cases run, at more payloads than the tests: per channel of every node, per file type, per command.

    .venv/bin/python benchmarks/bench_fuzz.py [--per-channel N] [--seeds S1,S2] [--memory]

Prints one table per kind of input (Markdown, for docs/RELIABILITY.md). Every node must come out healthy
(it still does its job on valid input); a failing check is printed in the table, not hidden. With
--memory, each node is fuzzed a second and a third time under tracemalloc and the growth of the traced
memory between the two is printed (a bounded node stays flat).
"""

from __future__ import annotations

import argparse
import logging
import random
import sys
import time
import tracemalloc
from pathlib import Path

from mbot.runtime.logfeed import LogReader
from mbot.testkit import cli_cases, file_fuzz
from mbot.testkit.fuzzing import file_variants
from mbot.testkit.fuzzrig import RIGS, fuzz_rig
from mbot.testkit.lidar_bench import Bench, assert_sane, junk


def nodes(per_channel: int, seeds: list[int], memory: bool) -> None:
    print("| node | channel | type | payloads | undecodable | non-finite | counts disagree | well-formed | "
          "counted malformed | runtime s | warnings | healthy after |" + (" memory growth |" if memory else ""))
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|" + ("---:|" if memory else ""))
    total = 0
    for name, (make, _) in RIGS.items():
        for seed in seeds:
            rig = make()
            growth = ""
            try:
                run = fuzz_rig(rig, per_channel, seed=seed)
                if memory:  # after a pass that fills the node's windows, the traced memory of one more pass
                    fuzz_rig(rig, per_channel, seed=seed + 100, warm_up=False)
                    rig.forget()
                    tracemalloc.start()
                    before = tracemalloc.get_traced_memory()[0]
                    fuzz_rig(rig, per_channel, seed=seed + 200, warm_up=False)
                    rig.forget()
                    growth = f" {(tracemalloc.get_traced_memory()[0] - before) / 1e6:+.2f} MB |"
                    tracemalloc.stop()
                try:
                    rig.check_healthy()
                    healthy = "yes"
                except AssertionError as err:
                    healthy = f"NO: {err}"
                bounded = all(size <= run.bounds[b] for b, size in run.max_retained.items())
                healthy += "" if bounded and not run.too_frequent else " (buffers or warnings out of bounds)"
            finally:
                rig.close()
            for r in run.reports:
                total += r.payloads
                print(f"| {name} (seed {seed}) | {r.channel} | {r.msg_type} | {r.payloads} | {r.undecodable} | "
                      f"{r.nonfinite} | {r.inconsistent} | {r.well_formed} | {r.malformed} | {r.runtime_s:.0f} | "
                      f"{r.warnings} | "
                      f"{healthy} |" + (growth if r is run.reports[0] else (" |" if memory else "")))
    print(f"\n{total} message payloads\n")


FILE_READERS = {
    ".map (mbot/maps/mapfile.py)": file_fuzz.map_files,
    "calibration JSON (mbot/robot/firmware/calibration.py)": file_fuzz.calibration_files,
    "SLAM autosave .pose and .map (slam/autosave.py)": file_fuzz.slam_autosave_files,
    "astar-test poses (planner/astar_test.py)": file_fuzz.astar_test_poses_files,
}


def files(per_file: int, tmp: Path) -> None:
    print("| file type | variants read | refused (one-line error) | read as sound |")
    print("|---|---:|---:|---:|")
    for label, readers in FILE_READERS.items():
        folder = tmp / readers.__name__
        folder.mkdir(parents=True)
        counted = readers(folder, per_file)
        variants, refused = sum(c["variants"] for c in counted), sum(c["refused"] for c in counted)
        print(f"| {label} | {variants} | {refused} | {variants - refused} |")
    log_folder = tmp / "logs"
    log_folder.mkdir()
    good = log_folder / "good.log"
    events = file_fuzz.write_small_log(good)
    reader_cases = recovered = damaged = 0
    for data in file_variants(good.read_bytes(), 7, per_file):
        bad = log_folder / "bad.log"
        bad.write_bytes(data)
        reader = LogReader(bad)
        got = {(e.utime, e.channel, e.data) for e in reader}
        reader_cases += 1
        damaged += reader.damaged
        recovered += len(got & set(events))
    print(f"| LCM log (mbot/runtime/logfeed.py) | {reader_cases} | 0 (damage stepped over: {damaged} damaged, "
          f"{recovered / (reader_cases * len(events)):.0%} of the events read back) | {reader_cases} |")
    print()


def lidar_line(seconds: float, seed: int) -> None:
    rng = random.Random(seed)
    bench = Bench()
    faults = 0
    try:
        bench.run(2.0)
        for _ in range(round(seconds / 0.01)):
            roll = rng.random()
            if roll < 0.3:
                bench.device.inject_garbage(junk(rng))
            elif roll < 0.4:
                bench.device.drop_bytes(rng.randrange(1, 12))
            faults += roll < 0.4
            bench.run(0.01)
        for scan in bench.scans:
            assert_sane(scan)
        clean = bench.run(2.0)
    finally:
        bench.close()
    print("| input | faults injected | scans during | scans in 2 s after | resyncs |")
    print("|---|---:|---:|---:|---:|")
    print(f"| RPLidar serial line, {seconds:.0f} s | {faults} | {len(bench.scans) - len(clean)} | {len(clean)} | "
          f"{bench.driver.nodes.resyncs} |\n")


def commands(tmp: Path) -> None:
    cli_cases.write_bad_files(tmp)
    root = logging.getLogger()
    print("| command | wrong-argument cases | exit 2 with one line |")
    print("|---|---:|---:|")
    total = good = 0
    for command in sorted(cli_cases.BAD):
        passed = 0
        cases = cli_cases.cases(command)
        for args in cases:
            handlers, level = list(root.handlers), root.level
            capture = Captured()
            with capture:
                status = cli_cases.run_main([command, *(a.format(tmp=tmp) for a in args)])
            root.handlers[:], root.level = handlers, level
            lines = cli_cases.error_lines(capture.err)
            passed += status == 2 and len(lines) == 1 and "Traceback" not in capture.err
        total, good = total + len(cases), good + passed
        print(f"| mbot {command} | {len(cases)} | {passed} |")
    print(f"| all | {total} | {good} |\n")


class Captured:
    """stderr (and stdout) of an in-process command."""

    def __enter__(self):
        import io
        self._saved = sys.stdout, sys.stderr
        sys.stdout, sys.stderr = io.StringIO(), io.StringIO()
        return self

    def __exit__(self, *exc):
        self.err = sys.stderr.getvalue()
        sys.stdout, sys.stderr = self._saved


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--per-channel", type=int, default=1000, help="payloads per channel (default 1000)")
    parser.add_argument("--per-file", type=int, default=2000, help="random variants per file (default 2000)")
    parser.add_argument("--seeds", default="11", help="comma-separated seeds (default 11)")
    parser.add_argument("--memory", action="store_true", help="also measure memory growth (slower)")
    args = parser.parse_args()
    logging.getLogger().addHandler(logging.NullHandler())   # the nodes' warnings are counted, not shown
    import tempfile
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        nodes(args.per_channel, [int(s) for s in args.seeds.split(",")], args.memory)
        files(args.per_file, Path(tmp) / "files")
        lidar_line(10.0, 3)
        (Path(tmp) / "cli").mkdir()
        commands(Path(tmp) / "cli")
    print(f"({time.perf_counter() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
