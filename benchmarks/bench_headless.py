"""How much faster than real time the headless robot runs: physics (500 Hz), lidar, firmware loop (50 Hz)
and motion controller on the simulated bus, driving the obstacle circuit (recording, as the logs do).

    .venv/bin/python benchmarks/bench_headless.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from mbot.stack.headless import HeadlessParams, HeadlessRobot
from mbot.tools.scenario import circuit_path, circuit_world, run_scenario


def main() -> None:
    print("Headless robot, one obstacle circuit (target >= 20x real time)")
    print(f"{'configuration':<34} {'simulated s':>12} {'wall s':>8} {'x real time':>12}")
    world, start = circuit_world()
    with tempfile.TemporaryDirectory() as tmp:
        for label, params, record in (
                ("full, recording a log", HeadlessParams(), Path(tmp) / "run.log"),
                ("full, no log", HeadlessParams(), None),
                ("no lidar, no log", HeadlessParams(lidar=None), None)):
            best = None
            for _ in range(3):
                with HeadlessRobot(world, start, params, record=record) as robot:
                    result = run_scenario(robot, circuit_path(), 90.0)
                best = result if best is None or result.wall_s < best.wall_s else best
            print(f"{label:<34} {best.sim_s:>12.1f} {best.wall_s:>8.2f} {best.speedup:>12.0f}")


if __name__ == "__main__":
    time.sleep(0)  # (no warm-up needed: numba kernels are cached on disk)
    main()
