"""Seed Fig. 13: the particle cloud on the drive-square log at the middle of each 1 m side and after each turn.

    .venv/bin/python scripts/slam_particles_figure.py [LOG] [OUT.png]   (default: the bundled drive-square log,
                                                                         out/slam_particles.png)
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mbot.maps.image import grey_levels  # noqa: E402
from mbot.runtime import feed_log  # noqa: E402
from slam.node import SlamNode, SlamNodeParams  # noqa: E402
from slam.particle_filter import ParticleFilterParams  # noqa: E402
from slam.slam import PF, SlamParams  # noqa: E402


class Snapshots(SlamNode):
    """SLAM (300 particles, as in the seed) that keeps the particles whenever the odometry has driven another
    half side (0.5 m, 1.5 m, ...) or turned another quarter turn."""

    def __init__(self) -> None:
        params = SlamParams(method=PF, filter=dataclasses.replace(ParticleFilterParams(), num_particles=300))
        super().__init__(SlamNodeParams(slam=params, record_trajectory=True))
        self.snapshots: list[tuple[np.ndarray, tuple[float, float, float]]] = []
        self._previous = None
        self._driven_m = self._turned_rad = 0.0
        self._next_drive_m, self._next_turn_rad = 0.5, math.pi / 2 - 0.05

    def _handle(self, scan, source_pose):
        super()._handle(scan, source_pose)
        if self._previous is not None:
            self._driven_m += math.hypot(source_pose.x - self._previous.x, source_pose.y - self._previous.y)
            self._turned_rad += abs(math.remainder(source_pose.theta - self._previous.theta, 2 * math.pi))
        self._previous = source_pose
        if self._driven_m >= self._next_drive_m or self._turned_rad >= self._next_turn_rad:
            self._next_drive_m += 1.0 if self._driven_m >= self._next_drive_m else 0.0
            self._next_turn_rad += math.pi / 2 if self._turned_rad >= self._next_turn_rad else 0.0
            pose = self.trajectory[-1]
            self.snapshots.append((self.slam.filter.poses.copy(), (pose.x, pose.y, pose.theta)))


def main(log: str = "logs/drive_square_10mx10m_5cm.log", out: str = "out/slam_particles.png") -> int:
    node = Snapshots()
    feed_log(log, [node])
    grid = node.slam.grid
    shots = node.snapshots[:8]  # the first loop: four side midpoints and four turns
    fig, axes = plt.subplots(2, 4, figsize=(16, 8.4))
    extent = (grid.origin_x_m, grid.origin_x_m + grid.width_m, grid.origin_y_m, grid.origin_y_m + grid.height_m)
    for ax, (particles, (x, y, theta)) in zip(axes.flat, shots):
        ax.imshow(grey_levels(grid.cells), cmap="gray", vmin=0, vmax=1, origin="lower", extent=extent)
        ax.plot(particles[:, 0], particles[:, 1], ".", ms=2, color="tab:red", alpha=0.5)
        ax.arrow(x, y, 0.08 * math.cos(theta), 0.08 * math.sin(theta), width=0.004, color="tab:blue")
        spread = np.hypot(*(particles[:, :2] - particles[:, :2].mean(axis=0)).std(axis=0))
        ax.set_title(f"({x:.2f}, {y:.2f}); spread {spread * 100:.1f} cm", fontsize=10)
        ax.set_xlim(x - 0.15, x + 0.15)
        ax.set_ylim(y - 0.15, y + 0.15)
        ax.set_aspect("equal")
    fig.suptitle(f"Particles (300) on {Path(log).name}: middle of each side and after each turn (seed Fig. 13)")
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    print(f"wrote {out} ({len(shots)} snapshots)")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
