"""Compile the numba kernels that a mission runs into numba's on-disk cache, so that the first `make demo` does
not: a short mission on the demo's world calls every one of them the way the stack does (`make` runs this once,
in its install step).

    python -m mbot.tools.warm_cache [--max-time 25]
"""

from __future__ import annotations

import argparse
import time

from explore.mission import DEFAULT_SEED, DEFAULT_WORLD, WORLD_NAMES, MissionParams, run_mission
from mbot.robot.sim.worlds import make_world

# Simulated seconds: by then the demo's mission has mapped, localized, planned, checked paths and
# moved, which calls every kernel of the mission at least once.
WARM_UP_SIM_S = 25.0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-time", type=float, default=WARM_UP_SIM_S,
                        help=f"simulated seconds of the mission (default {WARM_UP_SIM_S:g})")
    args = parser.parse_args()
    start = time.perf_counter()
    world, pose = make_world(WORLD_NAMES[DEFAULT_WORLD], DEFAULT_SEED)
    run_mission(world, pose, MissionParams(seed=DEFAULT_SEED, max_sim_s=args.max_time))
    print(f"numba kernels compiled into their cache in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
