"""SLAM on a recorded log, as fast as the CPU allows, and the files a replay leaves behind."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from mbot import channels
from mbot.maps.load import save_map_and_ros
from mbot.maps.image import save_png
from mbot.runtime import feed_log
from mbot.runtime.logfeed import FeedResult
from slam import evaluation
from slam.node import PoseSource, SlamNode


@dataclass
class Replay:
    """A finished replay: the node (with its trajectory, map and counters), the feed, and timings."""

    node: SlamNode
    feed: FeedResult
    wall_s: float

    @property
    def log_s(self) -> float:
        if self.feed.first_utime is None or self.feed.last_utime is None:
            return 0.0
        return (self.feed.last_utime - self.feed.first_utime) / 1e6

    @property
    def speedup(self) -> float:
        """Log time replayed per second of computing."""
        return self.log_s / self.wall_s if self.wall_s > 0 else float("inf")

    def errors(self) -> evaluation.TrackErrors | None:
        """Errors against TRUE_POSE, when the log has it."""
        if len(self.node.record.truth) < 2:
            return None
        return evaluation.track_errors(self.node.record.trajectory, self.node.record.truth)


def replay(path: str | Path, node: SlamNode, progress: Callable[[float], None] | None = None,
           record: str | Path | None = None) -> Replay:
    """Feed the log's LIDAR, ODOMETRY, TRUE_POSE (and, mapping-only, SLAM_POSE) through `node`."""
    wanted = [channels.LIDAR, channels.ODOMETRY, channels.TRUE_POSE]
    if node.params.pose_source is PoseSource.SLAM_POSE:
        wanted.append(channels.SLAM_POSE)
    start = time.perf_counter()
    feed = feed_log(path, [node], channels=wanted, progress=progress, record=record, strict=False)
    return Replay(node, feed, time.perf_counter() - start)


def write_outputs(out_dir: str | Path, run: Replay, name: str = "slam") -> list[Path]:
    """Map (.map, ROS .yaml + .pgm, PNG), trajectory (TUM), and with TRUE_POSE the RMS table, true trajectory
    and Figs. 14-15."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    node = run.node
    grid = node.slam.grid if node.slam is not None else None
    if grid is not None:
        written += save_map_and_ros(grid, out / f"{name}.map")  # and the ROS map_saver pair, .yaml + .pgm
        save_png(grid, out / f"{name}_map.png", pixels_per_cell=2)
        written.append(out / f"{name}_map.png")
    evaluation.write_tum(out / f"{name}_trajectory.tum", node.record.trajectory)
    written.append(out / f"{name}_trajectory.tum")
    errors = run.errors()
    if errors is not None:
        evaluation.write_tum(out / "true_trajectory.tum", node.record.truth)
        (out / f"{name}_rms.txt").write_text(errors.table() + "\n")
        evaluation.plot_against_truth(out / f"{name}_vs_true.png", node.record.trajectory, node.record.truth, grid,
                                      node.record.dead_reckoning)
        written += [out / "true_trajectory.tum", out / f"{name}_rms.txt", out / f"{name}_vs_true.png"]
    return written
