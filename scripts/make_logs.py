"""Regenerate logs/: the three bundled LCM logs of the simulated robot, each beside the world .map it was made in.

    .venv/bin/python scripts/make_logs.py [OUT_DIR]

Mirrors the course's three logs: a stationary robot in a convex room, a 1 m square driven in a convex room,
and a circuit among obstacles. Every world is centred on the robot's start, so TRUE_POSE and odometry begin
at (0, 0, 0), on a 10 m x 10 m grid of 5 cm cells. Deterministic: the same files every run.
"""

from __future__ import annotations

import sys
from pathlib import Path

import lcm

from mbot.geometry import Pose
from mbot.stack.headless import HeadlessParams, HeadlessRobot
from mbot.maps.mapfile import write_map
from mbot.robot.sim.worlds import make_world
from mbot.tools.scenario import centred_world, circuit_path, circuit_world, run_scenario, square_path

REQUIRED = ("LIDAR", "ODOMETRY", "MBOT_ENCODERS", "MBOT_IMU", "TRUE_POSE", "MBOT_MOTOR_COMMAND")


def convex_room(seed: int, offset_m: float):
    world, start = make_world("convex", seed)
    return centred_world(world, Pose(start.x - offset_m, start.y - offset_m, 0.0))


LOGS = {
    # name: (world and start, path or None, duration s, robot seed); robot 6's odometry drifts like a real
    # robot's (up to 0.15 m and 0.09 rad over the circuit), which is what SLAM has to fix
    "stationary_convex_10mx10m_5cm": (lambda: convex_room(1, 0.0), None, 20.0, 1),
    "drive_square_10mx10m_5cm": (lambda: convex_room(0, 0.5), square_path(1.0, loops=2), 90.0, 0),
    "obstacle_slam_10mx10m_5cm": (circuit_world, circuit_path(loops=1), 90.0, 6),
}


def channel_counts(path: Path) -> dict[str, int]:
    counts: dict[str, int] = {}
    for event in lcm.EventLog(str(path), "r"):
        counts[event.channel] = counts.get(event.channel, 0) + 1
    return counts


def main(out_dir: str = "logs") -> int:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name, (make, path, duration_s, seed) in LOGS.items():
        world, start = make()
        write_map(world.to_grid(), out / f"{name}.map")
        with HeadlessRobot(world, start, HeadlessParams(seed=seed), record=out / f"{name}.log") as robot:
            result = run_scenario(robot, path, duration_s)
        counts = channel_counts(out / f"{name}.log")
        missing = [c for c in REQUIRED if not counts.get(c)]
        size_mb = (out / f"{name}.log").stat().st_size / 1e6
        t = result.true_pose
        print(f"{name}: {result.sim_s:.1f} s, {size_mb:.1f} MB, {counts.get('LIDAR', 0)} scans, "
              f"reached={result.reached}, final true pose ({t.x:.3f}, {t.y:.3f}, {t.theta:.3f}), "
              f"collisions {result.collisions}")
        if missing or result.reached is False or result.collisions:
            print(f"{name}: FAILED (missing {missing})", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
