"""The mission figure: the final map, the world's walls over it, and where the robot went."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from explore.evaluation import map_on_world
from slam.evaluation import as_array


def save_mission_png(path: str | Path, result, world) -> None:
    """`result` (an `explore.mission.MissionResult`) over `world`: the map cropped to what it knows, the world's
    wall outlines, the true and SLAM trajectories, start and end."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mbot.maps.image import grey_levels

    cells = map_on_world(result.grid, world)
    mpc = world.meters_per_cell
    extent = (world.origin_x_m, world.origin_x_m + world.width * mpc, world.origin_y_m,
              world.origin_y_m + world.height * mpc)
    fig, ax = plt.subplots(figsize=(7.5, 7.5))
    ax.imshow(grey_levels(cells), cmap="gray", vmin=0, vmax=1, origin="lower", extent=extent, interpolation="nearest")
    xs = world.origin_x_m + (np.arange(world.width) + 0.5) * mpc
    ys = world.origin_y_m + (np.arange(world.height) + 0.5) * mpc
    ax.contour(xs, ys, world.walls.astype(float), levels=[0.5], colors="tab:red", linewidths=0.6)
    truth, estimate = as_array(result.truth), as_array(result.trajectory)
    ax.plot(truth[:, 1], truth[:, 2], "-", color="tab:green", lw=2.0, alpha=0.8, label="true path")
    ax.plot(estimate[:, 1], estimate[:, 2], "-", color="tab:blue", lw=0.8, label="SLAM path")
    if truth.shape[0]:
        ax.plot(truth[0, 1], truth[0, 2], "o", color="tab:orange", ms=8, label="start (home)")
        ax.plot(truth[-1, 1], truth[-1, 2], "x", color="k", ms=8, mew=2, label="end")
    known = np.argwhere(cells != 0)
    if known.size:
        (j0, i0), (j1, i1) = known.min(axis=0), known.max(axis=0)
        pad = 0.3
        ax.set_xlim(xs[i0] - pad, xs[i1] + pad)
        ax.set_ylim(ys[j0] - pad, ys[j1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    m = result.map
    ax.set_title(f"{result.result}: {100 * m.explored_fraction:.1f}% explored, {result.collisions} collisions, "
                 f"home {100 * result.home_error_m:.1f} cm off\n{result.sim_s:.0f} s simulated; map cells "
                 f"{100 * m.cell_accuracy:.1f}% right (world walls in red)", fontsize=10)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(str(path), dpi=110)
    plt.close(fig)
