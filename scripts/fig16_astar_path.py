"""Seed Fig. 16 analogue: an A* path across a lab-sized maze, 4-connected as in the seed, and 8-connected.

    .venv/bin/python scripts/fig16_astar_path.py [OUT.png] [--map X.map --start X Y --goal X Y]

Without a map it plans across the maze of mbot/testkit/mazes.py (6 x 6 cells of 0.6 m), corner to corner.
The red tint marks cells closer than the robot radius to an obstacle, where A* never goes.
"""

from __future__ import annotations

import argparse
import sys

from mbot.geometry import Pose
from mbot.maps.load import load_map
from mbot.testkit.mazes import maze_map
from planner.astar import AStarParams, plan_path
from planner.distance import DistanceGrid
from planner.plot import save_path_png


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", default="out/fig16_astar_path.png")
    parser.add_argument("--map", help="a .map or ROS .yaml file (default: the generated lab maze)")
    parser.add_argument("--start", type=float, nargs=2, metavar=("X", "Y"))
    parser.add_argument("--goal", type=float, nargs=2, metavar=("X", "Y"))
    args = parser.parse_args()
    if args.map:
        grid = load_map(args.map)
        if not (args.start and args.goal):
            parser.error("--map needs --start and --goal")
        start, goal = Pose(*args.start, 0.0), Pose(*args.goal, 0.0)
    else:
        grid = maze_map("maze", 6, 0.6, 0.05, 300, 0.05, seed=16).grid
        start, goal = Pose(-1.475, -1.475, 0.0), Pose(1.525, 1.525, 0.0)   # centres of the corner cells
    distances = DistanceGrid.from_grid(grid)
    paths, labels = [], []
    for connectivity in (4, 8):
        result = plan_path(grid, start, goal, AStarParams(connectivity=connectivity), distances)
        if not result.found:
            print(f"{connectivity}-connected: no path: {result.reason}")
            continue
        paths.append(result.path)
        labels.append(f"{connectivity}-connected: {len(result.path)} poses, {result.length_m:.2f} m")
        print(labels[-1])
    out = save_path_png(args.out, grid, paths, distances, AStarParams().robot_radius_m,
                        "A* path across the maze (cf. seed Fig. 16)", labels)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
