"""Seed Table II / Fig. 5 on the simulated robot: the calibration sweep's fit against each robot's true
motor lines, for three robots, with the figure; and the odometry calibration against each robot's wheels.

    .venv/bin/python benchmarks/bench_calibration.py [PNG]
"""

from __future__ import annotations

import sys

from mbot.tools.calibrate import calibrate_simulated, plot

SEED_TABLE_II = {"24": ((0.9557, 0.0515), (0.9681, 0.0545)), "08": ((0.9428, 0.0476), (0.9229, 0.0556)),
                 "95": ((1.0327, 0.0662), (1.0179, 0.0664))}
ROBOTS = (0, 1, 2)


def main(png: str | None = None) -> None:
    print("Motor calibration (seed Table II): duty = slope * speed + intercept per wheel")
    print(f"{'robot':<6} {'wheel':<6} {'fit':>18} {'truth':>18} {'slope err %':>12} {'intercept err':>14}")
    results = {}
    for seed in ROBOTS:
        cal = calibrate_simulated(seed)
        results[seed] = cal
        for side in ("left", "right"):
            f, t = getattr(cal.fit, side), getattr(cal.truth, side)
            print(f"sim {seed:<2} {side:<6} {f.slope_duty_per_mps:>8.4f}v+{f.intercept_duty:.4f} "
                  f"{t.slope_duty_per_mps:>8.4f}v+{t.intercept_duty:.4f} "
                  f"{abs(f.slope_duty_per_mps / t.slope_duty_per_mps - 1) * 100:>12.3f} "
                  f"{abs(f.intercept_duty - t.intercept_duty):>14.5f}")
    for name, ((ml, bl), (mr, br)) in SEED_TABLE_II.items():
        print(f"seed report MBot {name}: left {ml}v+{bl}, right {mr}v+{br}")
    print("Odometry calibration (gyro-referenced; scales normalised to mean 1; the effective wheel base "
          "includes the slip of 1 rad/s turns)")
    print(f"{'robot':<6} {'right/left found':>17} {'true':>8} {'wheel base found':>17} {'slip-free true':>15}")
    for seed, cal in results.items():
        o, t = cal.odometry, cal.odometry_truth
        print(f"sim {seed:<2} {o.right_scale / o.left_scale:>17.5f} {t.right_scale / t.left_scale:>8.5f} "
              f"{o.wheel_base_m:>15.4f} m {t.wheel_base_m:>13.4f} m")
    if png:
        plot({f"robot {seed}": cal for seed, cal in results.items()}, png)
        print(f"wrote {png}")


if __name__ == "__main__":
    main(*sys.argv[1:])
