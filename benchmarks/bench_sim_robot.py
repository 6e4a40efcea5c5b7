"""How much faster than real time the headless simulated robot runs: physics alone, and physics + lidar, on
the simulated runner, in each built-in world, against the baseline of real time (1x; the target is 20x).

    .venv/bin/python benchmarks/bench_sim_robot.py [--seconds 60]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from mbot.runtime import Node, SimRunner, Timer
from mbot.robot.sim.lidar import LidarParams
from mbot.robot.sim.nodes import SimLidarNode, SimRobotNode
from mbot.robot.sim.robot import SimRobot
from mbot.robot.sim.worlds import GENERATORS, make_world


class Wander(Node):
    """Drives forward and turns in turn, so the robot explores, brushes walls and sometimes hits them."""

    name = "wander"

    def __init__(self, robot: SimRobot, seed: int) -> None:
        super().__init__()
        self.robot = robot
        self.rng = np.random.default_rng(seed)

    def timers(self):
        return (Timer(0.5, self.change),)

    def change(self) -> None:
        if self.robot.in_contact:
            self.robot.set_duty(-0.4, -0.4)                 # back off
        elif self.rng.random() < 0.3:
            turn = float(self.rng.choice([-1.0, 1.0]))
            self.robot.set_duty(-0.4 * turn, 0.4 * turn)
        else:
            self.robot.set_duty(0.55, 0.55)


def run(world_name: str, seconds: float, with_lidar: bool) -> tuple[float, int, int]:
    world, start = make_world(world_name, 0)
    robot = SimRobot(world, start_pose=start, seed=0)
    nodes = [SimRobotNode(robot), Wander(robot, 0)]
    lidar = SimLidarNode(robot) if with_lidar else None
    if lidar:
        nodes.append(lidar)
    with SimRunner(nodes) as runner:
        runner.run_for(0.5)                       # warm-up: numba caches loaded, first rotation planned
        t0 = time.perf_counter()
        runner.run_for(seconds)
        wall = time.perf_counter() - t0
    return seconds / wall, robot.collisions, lidar.scans_published if lidar else 0


def raycast_rate(seconds: float = 1.0) -> float:
    """Beams cast per wall second by the numba kernel in the maze world, in batches of one rotation."""
    world, start = make_world("maze", 0)
    n = round(LidarParams().sample_rate_hz / LidarParams().rotation_hz)
    rng = np.random.default_rng(0)
    xs, ys = np.full(n, start.x), np.full(n, start.y)
    angles = rng.uniform(-math.pi, math.pi, n)
    world.raycast(xs, ys, angles, 12.0)
    count, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        world.raycast(xs, ys, angles, 12.0)
        count += n
    return count / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per case (default 60)")
    args = parser.parse_args()
    print(f"simulated seconds per wall second, {args.seconds:g} s per case (baseline: real time = 1x; target 20x)")
    print(f"{'world':10s} {'physics':>9s} {'+ lidar':>9s} {'collisions':>11s} {'scans':>6s}")
    factors = []
    for name in GENERATORS:
        physics, _, _ = run(name, args.seconds, with_lidar=False)
        both, collisions, scans = run(name, args.seconds, with_lidar=True)
        factors.append(both)
        print(f"{name:10s} {physics:8.1f}x {both:8.1f}x {collisions:11d} {scans:6d}")
    print(f"slowest physics + lidar: {min(factors):.1f}x real time")
    print(f"raycast kernel: {raycast_rate() / 1e6:.2f} M beams/s")


if __name__ == "__main__":
    main()
