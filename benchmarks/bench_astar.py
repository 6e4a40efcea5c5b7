"""A* planning time: the seed's Table XIV on the course maps and our own, and A* against pyastar2d.

    .venv/bin/python benchmarks/bench_astar.py [--repeat N] [--botlab DIR]

1. Table XIV: every pair of every map planned N times with `plan_path` on one distance grid per map
   (built before the timed calls, as the course's test sets the map first), with the seed's figures
   beside ours where the seed has the map. Also the one-time distance grid and search arrays per map.
2. Failed searches: `plan_path` (region check first) against A* left to exhaust the start's region,
   ours and pyastar2d's (4-connected, like with like), on every pair with no path whose start is safe.
3. A* against pyastar2d (C++, `pip install pyastar2d`) on the same grids and queries. 4-connected is
   like with like: pyastar2d gets the weights 1 + (eq-25 cost) / meters_per_cell per cell entered and
   inf for cells within the robot radius, which is exactly our cost in cells, so both find paths of
   equal cost (checked). 8-connected is not: pyastar2d charges a diagonal move like a straight one and
   lets it cut corners; ours costs sqrt(2) and needs both side cells safe. Ours is timed as the search
   alone (the kernel) and as the whole `plan_path` (region check, search, simplification, poses);
   pyastar2d as its `astar_path` call (which copies the weights once per call).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from mbot.maps.mapfile import read_map
from mbot.testkit.mazes import write_maps
from mbot.testkit.repo import shared_folder
from planner.astar import AStarParams, _search, _surface, _workspace, plan_path, prepare, warm_up
from planner.astar_test import find_map_pairs, read_poses, run_map, time_stats
from planner.distance import DistanceGrid

# Seed report Table XIV (microseconds): mean, max, median, std dev
SEED_TABLE_XIV = {"convex": (2891, 5554, 2663, 2663), "empty": (8524.3, 15843, 15843, 5179.7),
                  "maze": (54177.5, 68465, 37380, 11070.9), "narrow": (1.9e6, 5.9e6, 5.9e6, 2.8e6),
                  "wide": (163378, 481339, 481339, 224833)}
SEED_NAMES = {"narrow": "narrow constrict", "wide": "wide constrict"}


def load_maps(botlab: Path, ours: Path) -> list[tuple[str, object, list]]:
    jobs = (find_map_pairs(botlab) if botlab.is_dir() else []) + find_map_pairs(ours)
    return [(m.stem, read_map(m), read_poses(p)) for m, p in jobs]


def table_xiv(maps, repeat: int) -> None:
    print(f"\n1. Table XIV: plan_path time per map, microseconds, {repeat} runs of every pair "
          "(ours; the seed's in brackets where it has the map)")
    print(f"{'map':<12}{'cells':>9}{'pairs':>6}{'ok':>4}{'mean':>10}{'median':>10}{'max':>10}{'std':>10}"
          f"{'found med':>11}{'failed med':>11}{'prep':>9}   seed mean / median / max")
    for name, grid, pairs in maps:
        report = run_map(name, grid, pairs, AStarParams(), repeat)
        _n, mean, median, peak, std = time_stats(report.times_us())
        found_median = time_stats(report.times_us(True))[2]
        failed_median = time_stats(report.times_us(False))[2]
        seed = SEED_TABLE_XIV.get(name)
        seed_text = f"{SEED_NAMES.get(name, name)}: {seed[0]:.0f} / {seed[2]:.0f} / {seed[1]:.0f}" if seed else ""
        print(f"{name:<12}{grid.width * grid.height:>9}{len(pairs):>6}{report.correct:>4}{mean:>10.1f}{median:>10.1f}"
              f"{peak:>10.1f}{std:>10.1f}{found_median:>11.1f}{failed_median:>11.1f}{report.prepare_us:>9.0f}"
              f"   {seed_text}")


def _cells(grid, pose):
    i, j = grid.cell_of(pose.x, pose.y)
    return i, j


def _search_cells(distances, params, start_ij, goal_ij):
    """Our search kernel alone between two cells, on the grid's prepared arrays."""
    surface, wp = _surface(distances, params), distances.grid.width + 2
    return _search(surface, _workspace(distances), params, distances.grid, (start_ij[1] + 1) * wp + start_ij[0] + 1,
                   (goal_ij[1] + 1) * wp + goal_ij[0] + 1)


def _best_us(fn, repeat: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter_ns()
        out = fn()
        best = min(best, (time.perf_counter_ns() - t0) / 1000)
    return best, out


def failed_searches(maps, repeat: int) -> None:
    import pyastar2d

    print(f"\n2. Failed searches, 4-connected (pairs with no path whose start is safe and goal on the map): "
          f"microseconds, best of {repeat}; plan_path answers from the region labels, the others exhaust the "
          "start's region")
    print(f"{'map':<12}{'pair':>5}{'plan_path':>11}{'our A* alone':>14}{'pyastar2d':>11}{'cells expanded':>16}")
    for name, grid, pairs in maps:
        params = AStarParams(connectivity=4)
        distances = DistanceGrid.from_grid(grid)
        prepare(distances, params)
        surface = _surface(distances, params)
        inner = surface.enter_cost.reshape(grid.height + 2, grid.width + 2)[1:-1, 1:-1]
        weights = np.ascontiguousarray(1.0 + inner / grid.meters_per_cell, dtype=np.float32)
        for k, pair in enumerate(pairs, start=1):
            s, g = _cells(grid, pair.start), _cells(grid, pair.goal)
            on_map = grid.contains_cell(*s) and grid.contains_cell(*g)
            if pair.should_exist or not on_map or not np.isfinite(inner[s[1], s[0]]):
                continue
            plan_us, result = _best_us(lambda: plan_path(grid, pair.start, pair.goal, params, distances), repeat)
            search_us, (found, _cost, expanded) = _best_us(lambda: _search_cells(distances, params, s, g), repeat)
            theirs_us, path = _best_us(lambda: pyastar2d.astar_path(weights, (s[1], s[0]), (g[1], g[0]), False), repeat)
            assert not result.found and not found and path is None
            print(f"{name:<12}{k:>5}{plan_us:>11.1f}{search_us:>14.1f}{theirs_us:>11.1f}{expanded:>16}")


def versus_pyastar2d(maps, repeat: int) -> None:
    import pyastar2d

    print(f"\n3. A* against pyastar2d on the same grids and queries (pairs with a path): microseconds, median "
          f"over the map's pairs of the best of {repeat} runs")
    print(f"{'map':<12}{'moves':>6}{'pairs':>6}{'our search':>12}{'our plan_path':>15}{'pyastar2d':>11}"
          f"{'pyastar2d / ours':>18}   costs")
    for name, grid, pairs in maps:
        for connectivity in (4, 8):
            params = AStarParams(connectivity=connectivity)
            distances = DistanceGrid.from_grid(grid)
            prepare(distances, params)
            surface = _surface(distances, params)
            inner = surface.enter_cost.reshape(grid.height + 2, grid.width + 2)[1:-1, 1:-1]
            weights = np.ascontiguousarray(1.0 + inner / grid.meters_per_cell, dtype=np.float32)
            ours, whole, theirs, same_cost, queries = [], [], [], 0, 0
            for pair in pairs:
                s, g = _cells(grid, pair.start), _cells(grid, pair.goal)
                if not pair.should_exist or not (np.isfinite(inner[s[1], s[0]]) and np.isfinite(inner[g[1], g[0]])):
                    continue  # failures are part 2; pyastar2d cannot start or end in a wall
                queries += 1
                t_ours, (found, cost, _n) = _best_us(lambda: _search_cells(distances, params, s, g), repeat)
                t_whole, _r = _best_us(lambda: plan_path(grid, pair.start, pair.goal, params, distances), repeat)
                t_theirs, path = _best_us(lambda: pyastar2d.astar_path(weights, (s[1], s[0]), (g[1], g[0]),
                                                                       allow_diagonal=connectivity == 8), repeat)
                ours.append(t_ours)
                whole.append(t_whole)
                theirs.append(t_theirs)
                their_cost = (np.inf if path is None
                              else float(weights[path[1:, 0], path[1:, 1]].sum()) * grid.meters_per_cell)
                same_cost += bool(found == (path is not None)
                                  and (not found or abs(their_cost - cost) < 1e-3 * max(cost, 1)))
            if not queries:
                continue
            o, w, t = np.median(ours), np.median(whole), np.median(theirs)
            costs = f"{same_cost}/{queries} equal" if connectivity == 4 else "differ by design"
            print(f"{name:<12}{connectivity:>6}{queries:>6}{o:>12.1f}{w:>15.1f}{t:>11.1f}{t / o:>17.2f}x   {costs}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--botlab", type=Path, default=shared_folder("botlab"))
    args = parser.parse_args()
    warm_up()
    with tempfile.TemporaryDirectory() as folder:
        write_maps(Path(folder))
        maps = load_maps(args.botlab, Path(folder))
    names = ", ".join(name for name, _g, _p in maps)
    print(f"maps: {names} (botlab from {args.botlab}; ours from mbot/testkit/mazes.py)")
    table_xiv(maps, args.repeat)
    failed_searches(maps, args.repeat)
    versus_pyastar2d(maps, args.repeat)


if __name__ == "__main__":
    main()
