"""Global localization from unknown starts and kidnapped-robot recovery on the simulated robot (seed II.C.2.b),
this stack against the seed's procedure as the report describes it.

    nice .venv/bin/python benchmarks/bench_global_localization.py [--starts 10] [--kidnaps 5]

Each world kind (rooms with boxes, mazes, corridor loops, convex rooms; a new seeded world per start) gets
`--starts` random starts (uniform over the reachable floor, any heading) and `--kidnaps` kidnappings. A
start succeeds when SLAM reports localized within 30 s of simulated time and its pose is then within
0.05 m and 0.05 rad of the truth. A kidnapping trial tracks from the true start while turning in place,
moves the particles to a random wrong pose after 10 s, and succeeds when the same holds 30 s later; false
alarms are kidnappings detected in the 10 s before. The symmetric hall ("surfaces": a plain rectangle) is
run too but kept out of the totals: no method can tell its two halves apart, and the row shows what the
filter does there. "KLD" rows adapt the particle count (the default), "fixed" rows keep 1000 while
tracking and `global_particles` while global; "augmented MCL" recovers from a kidnapping by injecting random
particles (alpha_slow, alpha_fast) instead of the detector's re-spread. `--only "TEXT|TEXT"` runs the rows
whose name holds one of the TEXTs.
"""

from __future__ import annotations

import argparse
import math
import statistics
from collections.abc import Sequence
from dataclasses import replace

from explore.localization_trial import TrialParams, TrialResult, run_trial
from slam.global_localization import AUGMENTED, GlobalLocalizationParams
from slam.particle_filter import ParticleFilterParams

WORLDS = ("boxes", "maze", "loop", "convex")
SYMMETRIC = "surfaces"

# The seed's procedure: uniform particles, every scan weighted by the ordinary sensor model and resampled,
# the mean of the best 20 % as the estimate, localized once the variance falls below 0.1 (read here as
# 0.1 m^2 of position variance and 0.1 rad^2 of heading variance, i.e. spreads below 0.32).
SEED = GlobalLocalizationParams(
    candidates_per_particle=1, log_weight_scale=1.0, estimator="best_fraction", best_fraction=0.2,
    converged_position_m=math.sqrt(0.1), converged_heading_rad=math.sqrt(0.1), converged_updates=1,
    min_travel_m=0.0, min_motion_m=0.02, min_rotation_rad=0.02, resample_below_ess=1.0,
    roughen_xy_m=0.0, roughen_theta_rad=0.0, sigma_hit_m=0.05, max_distance_m=0.3, spread_outlier_share=0.0)

STACK = GlobalLocalizationParams()
KLD = ParticleFilterParams()
FIXED = ParticleFilterParams(num_particles=1000)
CONFIGS = {
    "this stack (KLD count)": (STACK, KLD),
    "this stack, fixed count": (STACK, FIXED),
    # the ablations keep the fixed count they were first measured with (docs/BENCHMARKS.md)
    "this stack, fixed count, seed's estimate (best 20 %)": (replace(STACK, estimator="best_fraction"), FIXED),
    "this stack, fixed count, no 0.5 m travel before localized": (replace(STACK, min_travel_m=0.0), FIXED),
    "this stack, fixed count, updates every 2 cm / 0.02 rad while global": (replace(STACK, min_motion_m=0.02,
                                                                                      min_rotation_rad=0.02), FIXED),
    "this stack, fixed count, no candidate scoring (plain uniform spread)": (replace(STACK, candidates_per_particle=1),
                                                                            FIXED),
    "seed procedure": (SEED, FIXED),
}
KIDNAP_CONFIGS = {
    "this stack (KLD count, detector)": (STACK, KLD),
    "this stack, fixed count, detector": (STACK, FIXED),
    "augmented MCL (KLD count)": (replace(STACK, recovery=AUGMENTED), KLD),
    "augmented MCL, fixed count": (replace(STACK, recovery=AUGMENTED), FIXED),
    "no recovery (the seed)": (replace(STACK, recover_kidnapping=False), KLD),
}
KIDNAP_AT_S = 10.0


def _fmt(values: Sequence[float], digits: int = 1) -> str:
    if not values:
        return "-"
    ordered = sorted(values)
    p90 = ordered[min(len(ordered) - 1, math.ceil(0.9 * len(ordered)) - 1)]
    return f"{statistics.median(ordered):.{digits}f} / {p90:.{digits}f} / {ordered[-1]:.{digits}f}"


def summarize(name: str, results: list[TrialResult]) -> str:
    n = len(results)
    ok = [r for r in results if r.success]
    wrong = sum(r.wrongly_localized for r in results)
    lost = sum(not r.localized for r in results)
    times = [r.localized_after_s for r in ok if r.localized_after_s is not None]
    right = [r.estimate_right_after_s for r in ok if r.estimate_right_after_s is not None]
    err_cm = [100 * r.error_m for r in ok]
    err_mrad = [1000 * r.error_rad for r in ok]
    detect = [r.detected_after_s for r in results if r.detected_after_s is not None]
    wall = sum(r.wall_s for r in results) / max(1, n)
    tracking = [count for r in results for _, count, localized in r.counts if localized]
    return (f"| {name} | {n} | {len(ok)} ({100 * len(ok) / max(1, n):.0f} %) | {wrong} | {lost} | {_fmt(times)} | "
            f"{_fmt(right)} | {_fmt(detect, 2)} | {_fmt(err_cm, 1)} | {_fmt(err_mrad, 0)} | "
            f"{sum(r.collisions for r in results)} | {sum(r.false_alarms for r in results)} | "
            f"{statistics.mean(tracking) if tracking else 0:.0f} | {wall:.1f} |")


HEADER = ("| trials | n | success | localized wrongly | not localized | localized after s (median / p90 / max) | "
          "estimate right after s | lost noticed after s | final error cm | final error mrad | collisions | "
          "false alarms | mean particles while localized | wall s per trial |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")


def run_set(kinds: Sequence[str], count: int, config: tuple[GlobalLocalizationParams, ParticleFilterParams],
            kidnap_at_s: float | None, first_seed: int) -> list[TrialResult]:
    localization, particle_filter = config
    results = []
    for kind in kinds:
        for k in range(count):
            seed = first_seed + k
            result = run_trial(TrialParams(world=kind, world_seed=seed, seed=seed, kidnap_at_s=kidnap_at_s,
                                           localization=localization, filter=particle_filter))
            results.append(result)
            verdict = "ok" if result.success else ("WRONG" if result.wrongly_localized else "not localized")
            print(f"  {kind:8s} seed {seed:3d}: {verdict:13s} error {result.error_m:.3f} m {result.error_rad:.3f} rad"
                  f", localized after {result.localized_after_s}, {result.legs} legs, {result.wall_s:.1f} s wall",
                  flush=True)
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--starts", type=int, default=10, help="unknown starts per world kind (default 10)")
    parser.add_argument("--kidnaps", type=int, default=5, help="kidnappings per world kind (default 5)")
    parser.add_argument("--first-seed", type=int, default=100, help="seed of the first world (default 100)")
    parser.add_argument("--only", default="", metavar="TEXT|TEXT",
                        help="run only the rows whose name holds one of these texts")
    args = parser.parse_args()
    wanted = args.only.split("|")

    rows = []
    for name, config in CONFIGS.items():
        if not any(text in f"unknown start, {name}" for text in wanted):
            continue
        print(f"global localization, {name}", flush=True)
        results = run_set(WORLDS, args.starts, config, None, args.first_seed)
        rows.append(summarize(f"unknown start, {name}", results))
        if name == "this stack (KLD count)":
            print(f"symmetric hall, {name}", flush=True)
            hall = run_set((SYMMETRIC,), max(1, args.starts // 2), config, None, args.first_seed)
            rows.append(summarize(f"unknown start in the symmetric hall (not counted), {name}", hall))
    for name, config in KIDNAP_CONFIGS.items():
        if not any(text in f"kidnapped, {name}" for text in wanted):
            continue
        print(f"kidnapping, {name}", flush=True)
        results = run_set(WORLDS, args.kidnaps, config, KIDNAP_AT_S, args.first_seed + 1000)
        rows.append(summarize(f"kidnapped after {KIDNAP_AT_S:.0f} s of tracking, {name}", results))
    print()
    print(HEADER)
    print("\n".join(rows))


if __name__ == "__main__":
    main()
