"""The 1 m square (seed Figs 10-11, Table X speeds) at 0.25 and 0.8 m/s on several simulated robots: final
position error and RMS cross-track error, of the odometry the controller steers by and of the true pose,
with the nominal odometry (as the seed) and with each robot calibrated by `mbot calibrate` first.

    .venv/bin/python benchmarks/bench_square.py [ROBOTS] [PNG_DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from mbot.motion.follower import MotionParams
from mbot.tools.calibrate import calibrate_simulated
from mbot.tools.drive_square import drive_simulated, plot

TARGETS_M = {"slow": 0.05, "fast": 0.10}


def main(robots: int = 5, png_dir: str | None = None) -> None:
    print(f"1 m square, smooth mode, {robots} simulated robots (seeds 0..{robots - 1}); metres")
    print(f"{'speed':<10} {'odometry':<11} {'track':<10} {'final err mean/max':>19} "
          f"{'RMS cross-track mean/max':>25} {'time s':>7}  target (final err)")
    calibrations = [calibrate_simulated(seed).file for seed in range(robots)]
    for name, params in (("slow", MotionParams()), ("fast", MotionParams.fast())):
        for label, cals in (("nominal", [None] * robots), ("calibrated", calibrations)):
            results = [drive_simulated(1.0, 1, params, seed, calibration=cal) for seed, cal in enumerate(cals)]
            for track in ("odometry", "truth"):
                final = np.array([getattr(r, track).final_error_m for r in results])
                rms = np.array([getattr(r, track).rms_cross_track_m for r in results])
                duration = np.mean([r.odometry.duration_s for r in results])
                print(f"{params.max_speed_mps:<4.2f} m/s  {label:<11} {track:<10} {final.mean():>9.3f} / "
                      f"{final.max():.3f} {rms.mean():>15.4f} / {rms.max():.4f} {duration:>7.1f}  {TARGETS_M[name]}")
            if png_dir:
                path = Path(png_dir) / f"square_{name}_{label}.png"
                plot(results[0], path, f"1 m square, smooth mode, {params.max_speed_mps:.2f} m/s, {label} odometry "
                                       f"(robot 0)")
                print(f"wrote {path}")


if __name__ == "__main__":
    main(*(int(a) if k == 0 else a for k, a in enumerate(sys.argv[1:])))
