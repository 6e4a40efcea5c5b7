"""A soak: the whole simulated stack kept busy for a long time (exploration, then patrols through the planner),
sampling the process's memory and the size of every buffer the runner and the nodes hold."""

from __future__ import annotations

import math
import os
import tempfile
import time
import tracemalloc
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from explore.explorer import TERMINAL
from explore.mission import aligned_mapping
from explore.patrol import PatrolNode, PatrolParams
from mbot.geometry import Pose
from mbot.stack.headless import HeadlessParams, HeadlessRobot
from mbot.runtime import SimRunner
from mbot.robot.sim.world import World
from mbot.stack.nodes import exploration_node, planner_node, slam_node
from mbot.stack.processes import ExploreOptions, PlannerOptions, SlamOptions
from slam.node import SlamNodeParams
from slam.particle_filter import ParticleFilterParams
from slam.slam import Method, SlamParams

# The planner plans the patrol's goals with the patrol's own clearance (wider than a click's).
PLANNER = PlannerOptions(robot_radius_m=PatrolParams.astar.robot_radius_m)

_PAGE_BYTES = os.sysconf("SC_PAGE_SIZE")


def rss_bytes() -> int:
    """This process's resident set size, from /proc/self/statm."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * _PAGE_BYTES


def buffer_sizes(root: object, name: str, depth: int = 4, seen: set[int] | None = None) -> dict[str, int]:
    """The length of every list, deque, dict and set reachable from `root`'s attributes (to `depth` levels of
    objects), by dotted path: what would grow if something kept what it no longer needs."""
    seen = set() if seen is None else seen
    if id(root) in seen or not hasattr(root, "__dict__"):
        return {}
    seen.add(id(root))
    sizes: dict[str, int] = {}
    for attr, value in vars(root).items():
        path = f"{name}.{attr}"
        if isinstance(value, (list, deque, dict, set)):
            sizes[path] = len(value)
        elif depth > 0 and hasattr(value, "__dict__") and not isinstance(value, (type, np.ndarray)) \
                and not callable(value):
            sizes.update(buffer_sizes(value, path, depth - 1, seen))
    return sizes


def _traced_bytes() -> int:
    """Python memory tracemalloc sees, less the soak's own records (its samples grow by design)."""
    ours = (tracemalloc.Filter(False, __file__), tracemalloc.Filter(False, tracemalloc.__file__))
    return sum(stat.size for stat in tracemalloc.take_snapshot().filter_traces(ours).statistics("filename"))


@dataclass
class SoakSample:
    sim_s: float
    wall_s: float
    rss_bytes: int
    traced_bytes: int            # Python allocations tracemalloc sees, less the soak's own (0 when it is off)
    pending_events: int          # the simulated runner's queue: timers and messages in flight
    buffers: dict[str, int] = field(repr=False, default_factory=dict)


@dataclass
class SoakResult:
    samples: list[SoakSample]
    collisions: int
    exploration: str             # the exploration's final state
    patrol_goals: int
    patrol_reached: int
    processes: tuple[str, ...] = ()   # the stack's processes it ran (`mbot.stack`)


def run_soak(world: World, start: Pose, sim_s: float, sample_every_s: float = 60.0, seed: int = 0,
             particles: int | None = ParticleFilterParams.num_particles, trace: bool = True,
             progress: Callable[[SoakSample], None] | None = None,
             method: Method = SlamParams.method) -> SoakResult:
    """Explore `world`, then patrol it, for `sim_s` simulated seconds; a sample every `sample_every_s`;
    `method`: how SLAM does full SLAM."""
    slam_base = SlamNodeParams(slam=SlamParams(mapping=aligned_mapping(world, 1.0)))
    exploration = exploration_node(ExploreOptions())
    patrol = PatrolNode(PatrolParams(seed=seed), active=False)
    samples: list[SoakSample] = []
    if trace:
        tracemalloc.start()
    wall = time.perf_counter()
    try:
        with tempfile.TemporaryDirectory(prefix="mbot-soak-") as tmp, \
                HeadlessRobot(world, start, HeadlessParams(seed=seed)) as robot:
            runner = robot.runner
            slam = SlamOptions(method=method, particles=particles, seed=seed, autosave=str(Path(tmp) / "slam"))
            robot.add_process("slam", slam_node(slam, slam_base))
            robot.add_process("explore", exploration)
            robot.add_process("planner", planner_node(PLANNER))
            robot.check_needs()
            runner.add(patrol)   # the soak's own driver once exploration is done: no process of the live stack
            t0 = runner.now_us()
            for k in range(math.floor(sim_s / sample_every_s) + 1):
                runner.run_until_us(t0 + round(k * sample_every_s * 1e6))
                if exploration.explorer.state in TERMINAL:
                    patrol.active = True     # exploration has stopped the robot: now the planner drives it
                sample = _sample(runner, (runner.now_us() - t0) / 1e6, time.perf_counter() - wall, trace)
                samples.append(sample)
                if progress is not None:
                    progress(sample)
            return SoakResult(samples, robot.robot.collisions, exploration.explorer.state.name,
                              patrol.stats.goals, patrol.stats.reached, tuple(robot.processes))
    finally:
        if trace:
            tracemalloc.stop()


def _sample(runner: SimRunner, sim_s: float, wall_s: float, trace: bool) -> SoakSample:
    buffers = buffer_sizes(runner, "runner", depth=1)
    for node in runner.nodes:
        buffers.update(buffer_sizes(node, node.name))
    traced = _traced_bytes() if trace else 0
    return SoakSample(sim_s, wall_s, rss_bytes(), traced, runner.pending, buffers)
