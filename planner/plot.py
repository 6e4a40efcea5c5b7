"""Pictures of planned paths: the map, the cells too close to obstacles for the robot, and the path."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.maps.image import grey_levels
from planner.astar import AStarParams
from planner.distance import DistanceGrid, obstacle_mask

if TYPE_CHECKING:
    from planner.astar_test import MapReport

_MARGIN_M = 0.5


def _view(grid: OccupancyGrid, paths: Sequence[Sequence[Pose]]) -> tuple[float, float, float, float]:
    """The known part of the map and every path, with a margin, clipped to the map: (x0, x1, y0, y1)."""
    rows, cols = np.nonzero(grid.known())
    xs = [p.x for path in paths for p in path]
    ys = [p.y for path in paths for p in path]
    if rows.size:
        mpc = grid.meters_per_cell
        xs += [grid.origin_x_m + cols.min() * mpc, grid.origin_x_m + (cols.max() + 1) * mpc]
        ys += [grid.origin_y_m + rows.min() * mpc, grid.origin_y_m + (rows.max() + 1) * mpc]
    x_lo, x_hi = grid.origin_x_m, grid.origin_x_m + grid.width_m
    y_lo, y_hi = grid.origin_y_m, grid.origin_y_m + grid.height_m
    if not xs:
        return x_lo, x_hi, y_lo, y_hi
    return (max(min(xs) - _MARGIN_M, x_lo), min(max(xs) + _MARGIN_M, x_hi),
            max(min(ys) - _MARGIN_M, y_lo), min(max(ys) + _MARGIN_M, y_hi))


def save_path_png(out: str | Path, grid: OccupancyGrid, paths: Sequence[Sequence[Pose]], distances: DistanceGrid,
                  robot_radius_m: float, title: str = "", labels: Sequence[str] | None = None) -> Path:
    """Draw the map (free white, occupied black, unknown grey), the cells closer than the robot radius to
    an obstacle (red tint), and each path (poses as dots, start as a square, goal as a star)."""
    from matplotlib.figure import Figure

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    extent = (grid.origin_x_m, grid.origin_x_m + grid.width_m, grid.origin_y_m, grid.origin_y_m + grid.height_m)
    fig = Figure(figsize=(7, 7), dpi=110)
    ax = fig.add_subplot()
    ax.imshow(grey_levels(grid.cells), cmap="gray", vmin=0, vmax=1, origin="lower", extent=extent,
              interpolation="nearest")
    inflated = ~distances.safe_mask(robot_radius_m) & ~obstacle_mask(grid.cells, distances.unknown_is_obstacle)
    tint = np.zeros(grid.cells.shape + (4,), np.float32)
    tint[inflated] = (0.9, 0.2, 0.2, 0.35)
    ax.imshow(tint, origin="lower", extent=extent, interpolation="nearest")
    for k, path in enumerate(paths):
        if not path:
            continue
        xs, ys = [p.x for p in path], [p.y for p in path]
        label = labels[k] if labels is not None else None
        line, = ax.plot(xs, ys, "-o", lw=2, ms=3, label=label)
        ax.plot(xs[0], ys[0], "s", ms=9, color=line.get_color(), mec="k")
        ax.plot(xs[-1], ys[-1], "*", ms=14, color=line.get_color(), mec="k")
    x0, x1, y0, y1 = _view(grid, paths)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or "A* path", fontsize=10)
    if labels is not None:
        ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out)
    return out


def save_report_pngs(report: MapReport, params: AStarParams, folder: Path) -> list[Path]:
    """One picture per pair of an astar-test report: folder/<map>_<pair>.png."""
    distances = DistanceGrid.from_grid(report.grid, params.unknown_is_obstacle)
    written = []
    stem = Path(report.name).stem
    for k, outcome in enumerate(report.outcomes, start=1):
        r = outcome.result
        what = f"{len(r.path)} poses, {r.length_m:.2f} m" if r.found else f"no path: {r.reason}"
        title = f"{report.name} pair {k}: {what}"
        written.append(save_path_png(folder / f"{stem}_{k}.png", report.grid, [r.path], distances,
                                     params.robot_radius_m, title))
    return written
