"""Render every built-in world for a few seeds as one PNG: walls, floor patches, the start pose, and one
simulated lidar rotation taken from the start.

    .venv/bin/python scripts/world_gallery.py out/worlds.png [--seeds 3] [--names maze boxes ...]
    .venv/bin/python scripts/world_gallery.py docs/figures/worlds_large.png --seeds 2 --names office warehouse building home
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mbot.robot.sim.lidar import LidarParams, LidarSimulator, RotationAssembler  # noqa: E402
from mbot.robot.sim.robot import SimRobot  # noqa: E402
from mbot.robot.sim.worlds import GENERATORS, make_world  # noqa: E402

PATCH_COLOURS = {"carpet": "tab:orange", "tile": "tab:blue"}


def first_scan(robot: SimRobot):
    lidar, assembler = LidarSimulator(robot.world, LidarParams(), seed=0), RotationAssembler()
    while True:
        robot.step(0.01)
        scans = assembler.add(lidar.samples_until(robot.time_us, robot.poses_at))
        if scans:
            return scans[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="PNG file to write")
    parser.add_argument("--seeds", type=int, default=3, help="seeds per world (default 3)")
    parser.add_argument("--names", nargs="+", choices=list(GENERATORS), default=list(GENERATORS),
                        help="worlds to draw, one column each (default: all)")
    parser.add_argument("--panel", type=float, default=4.0, help="inches per panel (default 4)")
    args = parser.parse_args()
    names = args.names
    fig, axes = plt.subplots(args.seeds, len(names), figsize=(args.panel * len(names), args.panel * args.seeds),
                             squeeze=False)
    for col, name in enumerate(names):
        for seed in range(args.seeds):
            world, start = make_world(name, seed)
            ax = axes[seed, col]
            w, h = world.size_m
            ax.imshow(world.walls, origin="lower", cmap="gray_r", vmin=0, vmax=1.4,
                      extent=(world.origin_x_m, world.origin_x_m + w, world.origin_y_m, world.origin_y_m + h))
            for patch in world.patches:
                ax.add_patch(plt.Rectangle((patch.x_min_m, patch.y_min_m), patch.x_max_m - patch.x_min_m,
                                           patch.y_max_m - patch.y_min_m, alpha=0.25,
                                           color=PATCH_COLOURS.get(patch.surface.name, "tab:green"),
                                           label=patch.surface.name))
            scan = first_scan(SimRobot(world, start_pose=start, seed=seed))
            hit = scan.ranges_m > 0
            directions = start.theta - scan.thetas_rad[hit]
            ax.plot(start.x + scan.ranges_m[hit] * np.cos(directions), start.y + scan.ranges_m[hit] * np.sin(directions),
                    ".", color="tab:red", markersize=2)
            ax.plot(start.x, start.y, "o", color="tab:red")
            ax.arrow(start.x, start.y, 0.3 * math.cos(start.theta), 0.3 * math.sin(start.theta), color="tab:red",
                     width=0.02)
            ax.set_title(f"{name}, seed {seed}: {w:.1f} x {h:.1f} m, {len(scan)} beams")
            ax.set_aspect("equal")
            if world.patches:
                ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=70)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
