"""Viewer frame time (Agg): a 200x200 map, 1000 particles, a 360-beam scan, drawn in place vs rebuilt per frame.

Run: .venv/bin/python benchmarks/bench_botgui.py [--frames N]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from botgui.node import ViewerNode
from botgui.render import RenderParams
from botgui.state import ViewerState
from botgui.viewer import Viewer
from lcmtypes import lidar_t, occupancy_grid_t, particles_t
from mbot import channels
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.messages import (grid_from_msg, grid_to_msg, particles_from_msg, particles_to_msg, path_to_msg,
                           pose_to_msg, scan_from_msg, scan_to_msg)
from mbot.runtime import SimRunner
from mbot.scan import LidarScan

MAP_CELLS = 200
PARTICLES = 1000
BEAMS = 360
FRAME_PERIOD_S = 0.1  # simulated time between frames: the viewer's default 10 frames/s
WARMUP_FRAMES = 5


def make_grid(rng: np.random.Generator) -> OccupancyGrid:
    grid = OccupancyGrid.unknown(MAP_CELLS, MAP_CELLS, 0.05)
    grid.cells[20:180, 20:180] = -100
    grid.cells[rng.integers(0, MAP_CELLS, 3000), rng.integers(0, MAP_CELLS, 3000)] = 100
    return grid


def make_scan(rng: np.random.Generator) -> LidarScan:
    thetas = np.linspace(0, 2 * np.pi, BEAMS, endpoint=False).astype(np.float32)
    ranges = rng.uniform(0.3, 4.0, BEAMS).astype(np.float32)
    return LidarScan(0, ranges, thetas, np.zeros(BEAMS, np.int64), np.zeros(BEAMS, np.float32))


def pose_at(k: int) -> Pose:
    return Pose(0.5 * np.cos(0.05 * k), 0.5 * np.sin(0.05 * k), 0.05 * k + np.pi / 2)


def time_frames(frames: int, map_every: int | None, mode: str) -> list[float]:
    """Seconds per frame: the frame's messages through the node, Viewer.update, and drawing.

    A new map comes every `map_every` frames (None: only the first). `mode` is "blit" (Viewer.draw: repaint
    what changed over cached backgrounds), "full" (a full figure draw of the same artists) or "rebuild" (the
    baseline: a fresh figure and viewer, every artist made again, each frame).
    """
    rng = np.random.default_rng(0)
    state = ViewerState()
    node = ViewerNode(state)
    params = RenderParams()
    viewer = None
    map_msg = grid_to_msg(make_grid(rng), 0)
    times = []
    with SimRunner([node]) as sim:
        sim.publish(channels.SLAM_MAP, map_msg)
        sim.publish(channels.CONTROLLER_PATH, path_to_msg([pose_at(k) for k in range(0, 60, 5)], 0))
        for k in range(frames + WARMUP_FRAMES):
            pose = pose_at(k)
            if map_every is not None and k % map_every == 0:
                map_msg.cells[k % len(map_msg.cells)] = 50
                sim.publish(channels.SLAM_MAP, map_msg)
            sim.publish(channels.SLAM_POSE, pose_to_msg(pose))
            sim.publish(channels.LIDAR, scan_to_msg(make_scan(rng)))
            particles = rng.normal((pose.x, pose.y, pose.theta), 0.05, (PARTICLES, 3))
            sim.publish(channels.SLAM_PARTICLES, particles_to_msg(particles, np.ones(PARTICLES), 0))
            start = time.perf_counter()
            sim.run_for(FRAME_PERIOD_S)
            if viewer is None or mode == "rebuild":
                figure = Figure(figsize=params.figure_size_in, dpi=params.dpi)
                canvas = FigureCanvasAgg(figure)
                viewer = Viewer(figure, node, ".", params)
            viewer.update(sim.now_us())
            if mode == "blit":
                viewer.draw()
            else:
                canvas.draw()
            if k >= WARMUP_FRAMES:  # the first frames warm caches and fonts
                times.append(time.perf_counter() - start)
    return times


def decode_costs(repeats: int = 20) -> dict[str, float]:
    """Seconds to decode and convert one message of each large kind, as the node does."""
    rng = np.random.default_rng(0)
    encoded = {
        "SLAM_MAP 200x200": (grid_to_msg(make_grid(rng), 0).encode(), occupancy_grid_t, grid_from_msg),
        "SLAM_PARTICLES 1000": (particles_to_msg(rng.normal(size=(PARTICLES, 3)), np.ones(PARTICLES), 0).encode(),
                                particles_t, particles_from_msg),
        "LIDAR 360": (scan_to_msg(make_scan(rng)).encode(), lidar_t, scan_from_msg),
    }
    costs = {}
    for name, (data, msg_type, convert) in encoded.items():
        start = time.perf_counter()
        for _ in range(repeats):
            convert(msg_type.decode(data))
        costs[name] = (time.perf_counter() - start) / repeats
    return costs


def report(name: str, times: list[float]) -> None:
    median, mean = statistics.median(times), statistics.fmean(times)
    p90 = sorted(times)[int(0.9 * len(times))]
    print(f"{name:<46} median {1e3 * median:6.1f} ms  mean {1e3 * mean:6.1f} ms  p90 {1e3 * p90:6.1f} ms"
          f"  -> {1 / mean:5.1f} frames/s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    args = parser.parse_args()
    print(f"viewer frame, Agg, {MAP_CELLS}x{MAP_CELLS} map, {PARTICLES} particles, {BEAMS}-beam scan, "
          f"{args.frames} frames, frames/s from the mean (target >= 20)")
    report("blit, map once (pose/scan/particles change)", time_frames(args.frames, None, "blit"))
    report("blit, new map every 10th frame (1 Hz)", time_frames(args.frames, 10, "blit"))
    report("blit, new map every frame (worst case)", time_frames(args.frames, 1, "blit"))
    report("full figure draw, new map every 10th frame", time_frames(args.frames, 10, "full"))
    report("baseline: rebuilt every frame, map every 10th", time_frames(args.frames, 10, "rebuild"))
    for name, seconds in decode_costs().items():
        print(f"decode + convert {name:<29} {1e3 * seconds:6.2f} ms")


if __name__ == "__main__":
    main()
