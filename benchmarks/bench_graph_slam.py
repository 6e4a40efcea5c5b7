"""Graph SLAM (`--method graph`) on the real laser datasets and the bundled logs: the online poses (what
SLAM_POSE said at each scan) and the final corrected trajectory (every node after the last optimization)
against the reference, loop closures, CPU per scan and memory.

    .venv/bin/python benchmarks/bench_graph_slam.py [--only NAME] [--out DIR]

The datasets are converted with `mbot import carmen` into DIR once (see benchmarks/bench_slam_datasets.py,
whose conversion this reuses). The map is published only when a loop closure moved it (map period 1e5 s;
the node sends the corrected map with the corrected pose), so the CPU figure is SLAM's own and those maps';
`bench_slam_datasets.py --method graph` times the whole `mbot slam --log`.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_slam_datasets import logs_to_run  # noqa: E402

from mbot import channels  # noqa: E402
from mbot.runtime import feed_log  # noqa: E402
from slam.evaluation import track_errors  # noqa: E402
from slam.node import SlamNode, SlamNodeParams  # noqa: E402
from slam.slam import GRAPH, SlamParams  # noqa: E402


def run(name: str, path: Path) -> str:
    node = SlamNode(SlamNodeParams(slam=SlamParams(method=GRAPH), record_trajectory=True, map_period_s=1e5))
    cpu = time.process_time()
    feed_log(path, [node], channels=[channels.LIDAR, channels.ODOMETRY, channels.TRUE_POSE], strict=False)
    cpu = time.process_time() - cpu
    slam = node.slam
    online = track_errors(node.trajectory, node.truth)
    final = track_errors(slam.graph.poses, node.truth)
    worst = [float(np.max(np.hypot(e.errors[:, 0], e.errors[:, 1]))) for e in (online, final)]
    s = slam.stats
    grid = slam.grid
    return (f"| {name} | {' / '.join(f'{v:.3f}' for v in online.rms)} | {worst[0]:.2f} | "
            f"{' / '.join(f'{v:.3f}' for v in final.rms)} | {worst[1]:.2f} | {s.loop_closures_found}/"
            f"{s.loop_closures_accepted} | {s.scans} | {1000 * cpu / max(s.scans, 1):.1f} | "
            f"{grid.width}x{grid.height} | {slam.nbytes / 1e6:.0f} |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", action="append", default=[], metavar="NAME", help="only this log (repeatable)")
    parser.add_argument("--out", default="out/bench_graph_slam", help="folder for the converted logs")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"# {platform.node()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}, python {platform.python_version()}")
    print("| log | online RMS x / y / theta (m, m, rad) | online max (m) | final RMS x / y / theta | final max (m) "
          "| loop closures found/accepted | scans | CPU ms/scan | map cells | graph SLAM MB |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, path in logs_to_run(out, args.only):
        print(run(name, path), flush=True)
    print(f"peak RSS of this process: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3:.0f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
