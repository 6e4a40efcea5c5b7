"""Full SLAM on each bundled log: RMS error against TRUE_POSE (seed Table XIII) and replay speed with 1000
particles, for both sensor models, beside the seed's figures and the raw odometry; optionally the obstacle
circuit again with other robot seeds (new slip and wheel errors each), to see how the error varies.

    .venv/bin/python benchmarks/bench_slam_logs.py [--runs 3] [--seeds 4] [--shifts] [--sigmas]
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
from pathlib import Path

import lcm

from lcmtypes import odometry_t, pose_xyt_t
from mbot import channels
from mbot.messages import pose_from_msg
from slam.evaluation import track_errors
from slam.mapping import MappingParams
from slam.node import SlamNode, SlamNodeParams
from slam.replay import replay
from slam.sensor_model import SensorModelParams
from slam.slam import PF, SlamParams

LOGS = Path(__file__).resolve().parents[1] / "logs"
BUNDLED = ("obstacle_slam_10mx10m_5cm", "drive_square_10mx10m_5cm", "stationary_convex_10mx10m_5cm")
SEED_TABLE_XIII = (0.073, 0.067, 0.309)  # obstacle_slam_10mx10m_5cm.log on the real course log


def odometry_errors(path: Path):
    """RMS of the raw odometry against TRUE_POSE (both start at the origin in the bundled worlds)."""
    odometry, truth = [], []
    for event in lcm.EventLog(str(path), "r"):
        if event.channel == channels.ODOMETRY:
            odometry.append(pose_from_msg(odometry_t.decode(event.data)))
        elif event.channel == channels.TRUE_POSE:
            truth.append(pose_from_msg(pose_xyt_t.decode(event.data)))
    return track_errors(odometry, truth).rms


def slam_on(path: Path, params: SlamParams, runs: int):
    """(rms x, y, theta, best speedup over `runs` replays)."""
    best = 0.0
    rms = None
    for _ in range(runs):
        result = replay(path, SlamNode(SlamNodeParams(slam=params, record_trajectory=True)))
        best = max(best, result.speedup)
        rms = result.errors().rms
    return (*rms, best)


def circuit_logs(seeds: int, out: Path) -> list[Path]:
    """The bundled obstacle circuit driven again with robot seeds 10, 11, ... (what scripts/make_logs.py does)."""
    from mbot.stack.headless import HeadlessParams, HeadlessRobot
    from mbot.tools.scenario import circuit_path, circuit_world, run_scenario

    paths = []
    for seed in range(10, 10 + seeds):
        world, start = circuit_world()
        path = out / f"circuit_seed{seed}.log"
        with HeadlessRobot(world, start, HeadlessParams(seed=seed), record=path) as robot:
            run_scenario(robot, circuit_path(loops=1), 90.0)
        paths.append(path)
    return paths


def row(name: str, figures) -> str:
    x, y, t, speed = figures
    return f"| {name} | {x:.4f} | {y:.4f} | {t:.4f} | {(x + y + t) / 3:.4f} | {f'{speed:.0f}x' if speed else '-'} |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="replays per log; the best speed is kept")
    parser.add_argument("--seeds", type=int, default=0, help="also drive the circuit with this many other seeds")
    parser.add_argument("--sigmas", action="store_true",
                        help="also compare the likelihood field's sigma (2, 3, 5 cm) on the obstacle and seed logs")
    parser.add_argument("--shifts", action="store_true",
                        help="also shift the map grid against the walls (0 to 37.5 mm) on the obstacle log")
    args = parser.parse_args()

    field = SlamParams(method=PF)   # the particle filter's table (seed Table XIII)
    simplified = dataclasses.replace(field, sensor=dataclasses.replace(SensorModelParams(), model="simplified"))
    print("| log, method | RMS x (m) | RMS y (m) | RMS theta (rad) | mean RMS | replay speed |")
    print("|---|---|---|---|---|---|")
    print(f"| obstacle_slam (the course's log), seed report Table XIII | {SEED_TABLE_XIII[0]} | {SEED_TABLE_XIII[1]} | "
          f"{SEED_TABLE_XIII[2]} | {sum(SEED_TABLE_XIII) / 3:.3f} | - |")
    for name in BUNDLED:
        path = LOGS / f"{name}.log"
        print(row(f"{name}, raw odometry", (*odometry_errors(path), 0.0)))
        print(row(f"{name}, SLAM, simplified likelihood field", slam_on(path, simplified, args.runs)))
        print(row(f"{name}, SLAM, likelihood field (default)", slam_on(path, field, args.runs)))
    if args.shifts:
        path = LOGS / "obstacle_slam_10mx10m_5cm.log"
        for shift_mm in (0.0, 5.0, 12.5, 25.0, 37.5):
            mapping = MappingParams(origin_x_m=-5.0 - shift_mm / 1000, origin_y_m=-5.0 - shift_mm / 1000)
            print(row(f"obstacle_slam, map grid shifted {shift_mm} mm", slam_on(path, dataclasses.replace(
                field, mapping=mapping), 1)))
    if args.seeds or args.sigmas:
        with tempfile.TemporaryDirectory() as tmp:
            extra = circuit_logs(args.seeds, Path(tmp))
            for path in extra:
                print(row(f"{path.stem}, raw odometry", (*odometry_errors(path), 0.0)))
                print(row(f"{path.stem}, SLAM, likelihood field (default)", slam_on(path, field, 1)))
            if args.sigmas:
                for sigma in (0.02, 0.03, 0.05):
                    params = dataclasses.replace(field, sensor=dataclasses.replace(field.sensor, sigma_hit_m=sigma))
                    worst = max(max(slam_on(path, params, 1)[:2])
                                for path in [LOGS / "obstacle_slam_10mx10m_5cm.log", *extra])
                    print(f"sigma_hit {sigma * 100:.0f} cm: worst RMS in x or y over the obstacle log and "
                          f"{len(extra)} seeds {worst * 100:.2f} cm")


if __name__ == "__main__":
    main()
