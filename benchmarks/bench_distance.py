"""Obstacle distance grid: our exact EDT (numba) against scipy.ndimage.distance_transform_edt.

    .venv/bin/python benchmarks/bench_distance.py [--repeat N]

The same obstacle masks go to both (unknown cells count as obstacles, as the planner's default); scipy
gets the free-cell mask (it measures the distance to the nearest zero) and `sampling=meters_per_cell`.
Times are the median of N calls in microseconds; the largest difference between the two answers is
printed beside (both are exact, so it should be 0 up to rounding).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.ndimage import distance_transform_edt

from mbot.grid_distance import distance_transform
from mbot.maps.mapfile import read_map
from mbot.testkit.mazes import write_maps
from mbot.testkit.repo import shared_folder
from planner.distance import obstacle_mask


def median_us(fn, repeat: int) -> float:
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter_ns()
        fn()
        times.append((time.perf_counter_ns() - t0) / 1000)
    return float(np.median(times))


def grids(botlab: Path):
    with tempfile.TemporaryDirectory() as folder:
        maps = sorted(botlab.glob("*.map")) if botlab.is_dir() else []
        maps += write_maps(Path(folder))
        for path in maps:
            grid = read_map(path)
            yield path.stem, obstacle_mask(grid.cells), grid.meters_per_cell
    rng = np.random.default_rng(0)
    for side, density in ((300, 0.01), (300, 0.1), (300, 0.5), (1000, 0.01), (2000, 0.001)):
        yield f"random {side} {density:g}", rng.random((side, side)) < density, 0.05


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20)
    args = parser.parse_args()
    distance_transform(np.zeros((4, 4), bool))   # load the compiled kernel
    print(f"distance grid, median of {args.repeat} calls, microseconds")
    print(f"{'grid':<20}{'cells':>10}{'ours':>10}{'scipy':>10}{'scipy / ours':>14}{'max |diff| m':>14}")
    for name, obstacle, mpc in grids(shared_folder("botlab")):
        ours = distance_transform(obstacle, mpc)
        free = ~obstacle
        theirs = distance_transform_edt(free, sampling=mpc)
        finite = np.isfinite(ours)
        diff = float(np.abs(ours[finite] - theirs[finite]).max()) if finite.any() else float("nan")
        t_ours = median_us(lambda: distance_transform(obstacle, mpc), args.repeat)
        t_theirs = median_us(lambda: distance_transform_edt(free, sampling=mpc), args.repeat)
        print(f"{name:<20}{obstacle.size:>10}{t_ours:>10.0f}{t_theirs:>10.0f}{t_theirs / t_ours:>13.1f}x{diff:>14.2g}")


if __name__ == "__main__":
    main()
