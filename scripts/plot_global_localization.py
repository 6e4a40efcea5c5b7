"""Draw global localization from an unknown start, and a kidnapping, as particles on the map over time.

    .venv/bin/python scripts/plot_global_localization.py [OUT.png] [--world maze] [--seed 5]

Top row: a start anywhere in a maze; bottom row: the same maze, the robot kidnapped after 10 s of tracking.
Each panel is one moment: the particles (darker = heavier), the true pose (green) and SLAM's estimate (red).
"""

from __future__ import annotations

import argparse
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from explore.localization_trial import Snapshot, TrialParams, TrialResult, run_trial  # noqa: E402

GLOBAL_TIMES = (0.05, 1.0, 3.0, 8.0, 15.0)
KIDNAP_TIMES = (0.05, 0.5, 1.5, 4.0, 12.0)


def draw(ax, result: TrialResult, snap: Snapshot, title: str) -> None:
    world = result.world
    assert world is not None
    w, h = world.size_m
    ax.imshow(world.walls, origin="lower", cmap="gray_r", extent=(world.origin_x_m, world.origin_x_m + w,
                                                                  world.origin_y_m, world.origin_y_m + h))
    order = np.argsort(snap.weights)
    shade = snap.weights[order] / max(float(snap.weights.max()), 1e-300)
    ax.scatter(snap.poses[order, 0], snap.poses[order, 1], s=2, c=shade, cmap="Blues", vmin=-0.3, vmax=1.0)
    for pose, colour in ((snap.truth, "tab:green"), (snap.estimate, "tab:red")):
        ax.plot(pose.x, pose.y, "o", color=colour, ms=5)
        ax.arrow(pose.x, pose.y, 0.25 * math.cos(pose.theta), 0.25 * math.sin(pose.theta), color=colour,
                 width=0.01, head_width=0.06)
    ax.set_title(f"{title} t = {snap.t_s:g} s, {snap.mode}\n{snap.poses.shape[0]} particles, error "
                 f"{snap.estimate.distance_to(snap.truth):.2f} m", fontsize=8)
    ax.set_xlim(world.origin_x_m, world.origin_x_m + w)
    ax.set_ylim(world.origin_y_m, world.origin_y_m + h)
    ax.set_xticks([])
    ax.set_yticks([])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out", nargs="?", default="docs/figures/global_localization.png")
    parser.add_argument("--world", default="maze")
    parser.add_argument("--seed", type=int, default=5)
    args = parser.parse_args()
    rows = (("unknown start:", run_trial(TrialParams(world=args.world, world_seed=args.seed, seed=args.seed,
                                                     snapshot_times_s=GLOBAL_TIMES))),
            ("kidnapped:", run_trial(TrialParams(world=args.world, world_seed=args.seed, seed=args.seed,
                                                 kidnap_at_s=10.0, snapshot_times_s=KIDNAP_TIMES))))
    fig, axes = plt.subplots(2, len(GLOBAL_TIMES), figsize=(3.2 * len(GLOBAL_TIMES), 7.0))
    for row, (title, result) in zip(axes, rows):
        for ax, snap in zip(row, result.snapshots):
            draw(ax, result, snap, title)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
