"""Seed Table II / Fig. 5 on the simulated robot: the calibration sweep's fit against each robot's true
motor lines, for three robots, with the figure.

    .venv/bin/python benchmarks/bench_calibration.py [PNG]
"""

from __future__ import annotations

import sys

from mbot.tools.calibrate import calibrate_simulated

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
    if png:
        plot_robots(results, png)
        print(f"wrote {png}")


def plot_robots(results, path: str) -> None:
    """Fig. 5 analogue: measured speed against duty and the fitted lines, both wheels of three robots."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(8, 5.5))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    k = 0
    for seed, cal in results.items():
        duty = np.asarray(cal.result.duty)
        for side, marker in (("left", "o"), ("right", "s")):
            line, true = getattr(cal.fit, side), getattr(cal.truth, side)
            c = colors[k % len(colors)]
            k += 1
            ax.plot(duty, getattr(cal.result, f"{side}_mps"), marker, ms=4, color=c)
            d = np.linspace(line.intercept_duty, 1.0, 20)
            ax.plot(d, (d - line.intercept_duty) / line.slope_duty_per_mps, "-", color=c, lw=1,
                    label=f"robot {seed} {side}: duty = {line.slope_duty_per_mps:.4f} v + {line.intercept_duty:.4f} "
                          f"(true {true.slope_duty_per_mps:.4f}, {true.intercept_duty:.4f})")
    ax.set_xlabel("duty cycle")
    ax.set_ylabel("steady wheel speed (m/s)")
    ax.set_title("Motor speed vs duty, both wheels of three simulated robots (cf. seed Fig. 5)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main(*sys.argv[1:])
