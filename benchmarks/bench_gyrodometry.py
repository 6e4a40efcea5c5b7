"""Seed Tables VII-VIII on the simulated robot: odometry against gyrodometry (eq 10) over a change of floor
(carpet to tile) for thresholds 0.0005 to 0.005 rad, and in a rapid pi rad/s turn after 1 m at 0.55 m/s.
Every threshold is applied to the same encoder and IMU messages, as the firmware loop would.

    .venv/bin/python benchmarks/bench_gyrodometry.py [ROBOTS]
"""

from __future__ import annotations

import math
import sys

import numpy as np

from mbot.robot.sim.worlds import two_surfaces
from mbot.tools.scenario import open_hall
from robot_moves import SensorTape, drive_for, drive_until, robot_in, stand

THRESHOLDS = (0.0005, 0.001, 0.002, 0.003, 0.005)
SEED_VII = {0.0005: (0.013, 0.040), 0.001: (0.015, 0.016), 0.002: (0.013, 0.003), 0.003: (0.011, 0.001),
            0.005: (0.016, 0.03)}   # threshold: (odometer, gyrodometer) heading after the surface change, rad
SEED_VIII = {"actual": 1.452, "odometry": (1.561, 7.5), "gyrodometry": (1.426, 1.8)}


def surface_change(seed: int) -> tuple[float, float, dict[float, float]]:
    """Straight across the carpet-to-tile boundary: (true rotation, odometry, {threshold: gyrodometry})."""
    world, start = two_surfaces(seed)
    with robot_in(world, start, seed) as robot:
        tape = SensorTape.attach(robot)
        drive_until(robot, 0.3, 0.0, lambda: robot.true_pose.x >= 4.0)
        true_turn = math.remainder(robot.true_pose.theta - start.theta, 2 * math.pi)
        firmware_theta = robot.odometry_pose.theta
    replay_theta = tape.replay(0.003)[0].theta
    assert abs(replay_theta - firmware_theta) < 1e-6, "the replay must reproduce the firmware's odometry"
    return true_turn, tape.replay(None)[1], {t: tape.replay(t)[1] for t in THRESHOLDS}


def rapid_turn(seed: int) -> tuple[float, float, float]:
    """1 m at 0.55 m/s, then pi rad/s for half a second: (true rotation, odometry, gyrodometry 0.003)."""
    world, start = open_hall()
    with robot_in(world, start, seed) as robot:
        tape = SensorTape.attach(robot)
        drive_until(robot, 0.55, 0.0, lambda: robot.true_pose.x >= 1.0)
        drive_for(robot, 0.0, math.pi, 0.5)
        stand(robot, 0.5)
        true_turn = robot.robot.heading_change_rad
    return true_turn, tape.replay(None)[1], tape.replay(0.003)[1]


def main(robots: int = 10) -> None:
    seeds = range(robots)
    vii = [surface_change(s) for s in seeds]
    print(f"Table VII analogue: straight across carpet -> tile, {robots} robots; heading change in rad "
          f"(mean over robots of |value|, and of |error| against the true rotation)")
    true = np.array([r[0] for r in vii])
    odo = np.array([r[1] for r in vii])
    print(f"  true rotation: mean |.| {np.abs(true).mean():.4f}; odometry mean |.| {np.abs(odo).mean():.4f}, "
          f"mean |error| {np.abs(odo - true).mean():.4f}")
    print(f"  {'threshold':>9} {'gyrodometry |.|':>16} {'|error|':>9}   seed report: odometer, gyrodometer (actual 0)")
    for t in THRESHOLDS:
        g = np.array([r[2][t] for r in vii])
        so, sg = SEED_VII[t]
        print(f"  {t:>9.4f} {np.abs(g).mean():>16.4f} {np.abs(g - true).mean():>9.4f}   {so}, {sg}")
    viii = [rapid_turn(s) for s in seeds]
    a, o, g = (np.array([r[k] for r in viii]) for k in range(3))
    e_o, e_g = np.abs(o - a) / a * 100, np.abs(g - a) / a * 100
    print(f"Table VIII analogue: 1 m at 0.55 m/s then pi rad/s for 0.5 s, threshold 0.003, {robots} robots")
    print(f"  {'method':<12} {'actual':>7} {'computed':>9} {'err %':>6}   seed report")
    print(f"  {'odometry':<12} {a.mean():>7.3f} {o.mean():>9.3f} {e_o.mean():>6.2f}   {SEED_VIII['actual']} "
          f"{SEED_VIII['odometry'][0]} {SEED_VIII['odometry'][1]} %")
    print(f"  {'gyrodometry':<12} {a.mean():>7.3f} {g.mean():>9.3f} {e_g.mean():>6.2f}   {SEED_VIII['actual']} "
          f"{SEED_VIII['gyrodometry'][0]} {SEED_VIII['gyrodometry'][1]} %")
    print(f"  gyrodometry cuts the rapid-turn heading error {e_o.mean() / e_g.mean():.1f}x (target >= 3x; "
          f"seed {7.5 / 1.8:.1f}x)")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:]))
