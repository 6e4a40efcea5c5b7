"""Plot SLAM's adaptive (KLD) particle count over time through a global localization and a kidnapping.

    .venv/bin/python scripts/plot_particle_count.py [OUT.png] [--world maze] [--seed 5]

Top: a start anywhere in the world, the count from the uniform spread down to the tracking count. Bottom:
the same world, the robot kidnapped after 10 s of tracking, recovered by the detector's re-spread and by
augmented MCL's random particles. Shaded: SLAM says it is not localized.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from explore.localization_trial import TrialParams, TrialResult, run_trial  # noqa: E402
from slam.global_localization import AUGMENTED, GlobalLocalizationParams  # noqa: E402

KIDNAP_AT_S = 10.0


def draw(ax, result: TrialResult, label: str, colour: str) -> None:
    t = np.array([c[0] for c in result.counts])
    counts = np.array([c[1] for c in result.counts])
    lost = np.array([not c[2] for c in result.counts])
    ax.step(t, counts, where="post", color=colour, label=f"{label} ({'ok' if result.success else 'failed'})")
    ax.fill_between(t, 0, 1, where=lost, step="post", color=colour, alpha=0.12, transform=ax.get_xaxis_transform())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out", nargs="?", default="docs/figures/particle_count.png")
    parser.add_argument("--world", default="maze")
    parser.add_argument("--seed", type=int, default=5)
    args = parser.parse_args()
    base = TrialParams(world=args.world, world_seed=args.seed, seed=args.seed)
    start = run_trial(base)
    kidnaps = [(name, colour, run_trial(replace(base, kidnap_at_s=KIDNAP_AT_S, localization=g)))
               for name, colour, g in (("detector re-spread", "tab:blue", GlobalLocalizationParams()),
                                       ("augmented MCL", "tab:orange", GlobalLocalizationParams(recovery=AUGMENTED)))]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8.0, 6.5), sharex=False)
    draw(top, start, "unknown start", "tab:blue")
    top.set_title(f"Global localization from an unknown start ({args.world}, seed {args.seed})", fontsize=10)
    for name, colour, result in kidnaps:
        draw(bottom, result, name, colour)
    bottom.axvline(KIDNAP_AT_S, color="k", lw=0.8, ls="--")
    bottom.text(KIDNAP_AT_S, 0.95, " kidnapped", transform=bottom.get_xaxis_transform(), fontsize=8, va="top")
    bottom.set_title("Kidnapped after 10 s of tracking", fontsize=10)
    for ax in (top, bottom):
        ax.set_yscale("log")
        ax.set_ylabel("particles")
        ax.set_xlabel("simulated time since the start (s)")
        ax.legend(fontsize=8, loc="upper right")
        ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
