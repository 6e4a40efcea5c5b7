"""Seed Tables IV-VI on the simulated robot: odometry error after moving 0.5 m forward, turning 90 degrees,
and turning 90 degrees then moving 0.4 m (gentle pushes, as by hand), on ten robots (seeds).

    .venv/bin/python benchmarks/bench_odometry.py [ROBOTS]
"""

from __future__ import annotations

import math
import sys

import numpy as np

from mbot.tools.scenario import open_hall
from robot_moves import SensorTape, drive_until, robot_in

# seed report: actual, computed, % error
SEED_REPORT = {"IV": (0.5, 0.493, 1.4), "V": (1.5708, 1.556, 0.94), "VI": (0.4, 0.394, 1.5)}
TABLES = (("IV", "x (m)"), ("V", "theta (rad)"), ("VI", "y (m)"))


def one_robot(seed: int) -> dict[str, tuple[float, float, float]]:
    """Per table: (actual, plain odometry, gyrodometry at 0.003 rad)."""
    world, start = open_hall()
    turned = lambda robot: robot.true_pose.theta >= math.pi / 2 - 0.02  # noqa: E731
    out = {}
    with robot_in(world, start, seed) as robot:
        tape = SensorTape.attach(robot)
        drive_until(robot, 0.15, 0.0, lambda: robot.true_pose.x >= 0.49)
        out["IV"] = (robot.true_pose.x, tape.replay(None)[0].x, tape.replay(0.003)[0].x)
    with robot_in(world, start, seed) as robot:
        tape = SensorTape.attach(robot)
        drive_until(robot, 0.0, 0.6, lambda: turned(robot))
        out["V"] = (robot.true_pose.theta, tape.replay(None)[1], tape.replay(0.003)[1])
    with robot_in(world, start, seed) as robot:
        tape = SensorTape.attach(robot)
        drive_until(robot, 0.0, 0.6, lambda: turned(robot))
        drive_until(robot, 0.15, 0.0, lambda: robot.true_pose.y >= 0.39)
        out["VI"] = (robot.true_pose.y, tape.replay(None)[0].y, tape.replay(0.003)[0].y)
    return out


def main(robots: int = 10) -> None:
    results = [one_robot(seed) for seed in range(robots)]
    print(f"Odometry accuracy (seed Tables IV-VI), {robots} simulated robots (seeds 0..{robots - 1})")
    print(f"{'table':<6} {'quantity':<12} {'actual':>7} {'odometry':>9} {'err % mean/max':>15} "
          f"{'gyrodometry':>12} {'err % mean/max':>15}   seed report: actual, computed, err")
    for table, name in TABLES:
        a, plain, gyro = (np.array([r[table][k] for r in results]) for k in range(3))
        e_plain, e_gyro = np.abs(plain - a) / np.abs(a) * 100, np.abs(gyro - a) / np.abs(a) * 100
        seed = SEED_REPORT[table]
        print(f"{table:<6} {name:<12} {a.mean():>7.4f} {plain.mean():>9.4f} {e_plain.mean():>7.2f} /{e_plain.max():>5.2f}"
              f" {gyro.mean():>12.4f} {e_gyro.mean():>7.2f} /{e_gyro.max():>5.2f}   {seed[0]}, {seed[1]}, {seed[2]} %")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:]))
