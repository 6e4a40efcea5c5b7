"""`mbot mission`: the whole stack on the simulated runner (simulated robot, firmware loop, lidar, SLAM, motion
controller, exploration with the planner core in-process), headless, deterministic for a seed, faster than
real time, recorded to an LCM log; prints a summary and writes the map, the log and the summary."""

from __future__ import annotations

import argparse
import json
import logging
import math
import tempfile
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from explore.cli import add_strategy_argument
from explore.evaluation import MapAgreement, agreement, unexplored_floor_m2
from explore.explorer import TERMINAL, ExplorationParams, ExplorerStats, State
from explore.selection import GivenUp
from explore.node import ExplorationNode
from explore.plot import save_mission_png
from mbot import channels
from mbot.stack import faults
from mbot.cli import non_negative_float, positive_float, positive_int
from mbot.errors import UserError
from mbot.stack.faults import FaultSpec, parse_fault
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.stack.headless import HeadlessParams, HeadlessRobot
from mbot.maps.mapfile import write_map
from mbot.maps.image import save_png
from mbot.motion.node import MotionNodeParams
from mbot.robot.params import RobotParams
from mbot.runtime import Node
from mbot.robot.sim.cli import load_world, parse_pose
from mbot.robot.sim.world import World
from mbot.robot.sim.worlds import GENERATORS
from mbot.stack.nodes import exploration_params, slam_node
from mbot.stack.processes import ExploreOptions, SlamOptions
from slam.evaluation import plot_against_truth, track_errors
from slam.mapping import MappingParams
from slam.node import SlamNode, SlamNodeParams
from slam.particle_filter import ParticleFilterParams
from slam.cli import add_method_argument
from slam.slam import Method, SlamParams
from slam.truth_map import TruthMapParams

DEFAULT_WORLD = "maze"
DEFAULT_SEED = 3
WORLD_NAMES = {**{name: name for name in GENERATORS}, "corridor": "loop"}
LOSSY_CHANNELS = (channels.CONTROLLER_PATH, channels.MSG_CONFIRM, channels.CONTROLLER_STATUS, channels.SLAM_MAP)

log = logging.getLogger("mbot.mission")


@dataclass(frozen=True)
class MissionParams:
    """`particles`: SLAM's particle count; `max_sim_s`: simulated time allowed before the mission times out;
    `map_margin_m`: room the SLAM map leaves around the world (the map's cells are aligned with the world's,
    so that the two compare cell for cell); `message_loss`: probability that the bus drops each message on
    the `LOSSY_CHANNELS` (paths, their acknowledgements, the controller's status, maps); `faults`: faults
    injected (`mbot.stack.faults`), timed from the mission's start; `method`: how SLAM does full SLAM (`SlamParams`)."""

    seed: int = 0
    method: Method = SlamParams.method
    particles: int | None = ParticleFilterParams.num_particles   # None: SLAM's adaptive (KLD) count
    max_sim_s: float = 900.0
    map_margin_m: float = 1.0
    message_loss: float = 0.0
    faults: tuple[FaultSpec, ...] = ()
    exploration: ExplorationParams = field(default_factory=ExplorationParams)
    motion: MotionNodeParams = field(default_factory=MotionNodeParams)


@dataclass
class MissionResult:
    """What a mission did. `result`: completed (no reachable frontier left), incomplete (home again with
    frontiers given up: `given_up`), failed (see `reason`) or timeout."""

    result: str
    reason: str
    sim_s: float
    wall_s: float
    cpu_s: float                  # processor time this process spent (what the stack costs, whatever else runs)
    collisions: int
    home_error_m: float
    driven_m: float               # distance the robot's true pose travelled
    map: MapAgreement
    slam_rms_m: float             # RMS position error of the SLAM pose against the true pose
    slam_max_m: float
    stats: ExplorerStats
    faults: list[str] = field(default_factory=list)
    given_up: list[dict] = field(default_factory=list)          # place, size, why, and the floor it left unknown
    slam_counts: dict[str, int] = field(default_factory=dict)    # the (last) SLAM node's counters
    withheld: dict[str, int] = field(default_factory=dict)       # messages the faults kept off the bus, by channel
    processes: tuple[str, ...] = ()                              # the stack's processes it ran (`mbot.stack`)
    grid: OccupancyGrid | None = field(repr=False, default=None)
    trajectory: list[Pose] = field(repr=False, default_factory=list)   # every SLAM pose
    truth: list[Pose] = field(repr=False, default_factory=list)        # every TRUE_POSE

    @property
    def speedup(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else math.inf

    def summary(self) -> dict:
        out = {k: v for k, v in asdict(self).items()
               if k not in ("grid", "map", "stats", "trajectory", "truth", "processes")}
        out["speedup"] = self.speedup
        out.update(asdict(self.map))
        out["explorer"] = asdict(self.stats)
        return out

    def text(self) -> str:
        m = self.map
        lines = [f"result            {self.result}" + (f" ({self.reason})" if self.reason else ""),
                 *([f"faults            {', '.join(self.faults)}"] if self.faults else []),
                 f"simulated time    {self.sim_s:.1f} s in {self.wall_s:.1f} s of wall time "
                 f"({self.speedup:.1f}x real time; {self.cpu_s:.1f} s of processor time)",
                 f"explored          {100 * m.explored_fraction:.1f}% of the reachable free space "
                 f"({m.reachable_free_cells} cells); the lidar saw {100 * m.seen_fraction:.1f}%",
                 f"collisions        {self.collisions}",
                 f"home error        {self.home_error_m:.3f} m (true pose to the start)",
                 f"driven            {self.driven_m:.1f} m",
                 f"map vs world      {100 * m.cell_accuracy:.2f}% of {m.known_cells} known cells right, "
                 f"{100 * m.walls_mapped:.1f}% of the wall cells facing free space mapped",
                 f"SLAM pose error   RMS {self.slam_rms_m:.3f} m, max {self.slam_max_m:.3f} m",
                 *[f"given up          {g['x_m']:.2f}, {g['y_m']:.2f} m, {g['span_m']:.2f} m wide "
                   f"({g['unexplored_m2']:.2f} m2 of floor left unknown around it): {g['reason']}"
                   for g in self.given_up],
                 "explorer          " + ", ".join(f"{k} {v}" for k, v in asdict(self.stats).items() if v)]
        return "\n".join(lines)


def aligned_mapping(world: World, margin_m: float) -> MappingParams:
    """SLAM map settings covering the world and `margin_m` around it, on the world's own cell boundaries."""
    c = world.meters_per_cell
    margin = math.ceil(margin_m / c)
    return MappingParams(meters_per_cell=c, width_m=(world.width + 2 * margin) * c,
                         height_m=(world.height + 2 * margin) * c,
                         origin_x_m=world.origin_x_m - margin * c, origin_y_m=world.origin_y_m - margin * c)


class SlamProcess:
    """The SLAM node as a process on the simulated runner: `kill` takes it off the bus (no stop, so no last
    save), `restart` starts a new one resumed from the autosave, as `mbot slam --autosave PREFIX` and
    `mbot slam --resume PREFIX` do live. `lives` holds every node it ran, the current one last."""

    def __init__(self, robot: HeadlessRobot, options: SlamOptions, base: SlamNodeParams) -> None:
        self.robot, self.runner, self.options, self.base = robot, robot.runner, options, base
        self.lives: list[SlamNode] = robot.processes.setdefault("slam", [])   # the robot's own list: each life added
        robot.add_process("slam", slam_node(options, base))

    @property
    def node(self) -> SlamNode:
        return self.lives[-1]

    def kill(self) -> None:
        if self.node in self.runner.nodes:
            self.runner.remove(self.node)
            log.info("SLAM killed")

    def restart(self) -> None:
        self.kill()
        assert self.options.autosave is not None
        self.robot.add_process("slam", slam_node(replace(self.options, resume=self.options.autosave), self.base))
        log.info("SLAM restarted from its autosave")

    @property
    def trajectory(self) -> list[Pose]:
        return [pose for node in self.lives for pose in node.record.trajectory]

    @property
    def truth(self) -> list[Pose]:
        return [pose for node in self.lives for pose in node.record.truth]

    @property
    def seen_maps(self) -> list[OccupancyGrid]:
        """Each life's map made at the true poses (`SlamNodeParams.truth_map`)."""
        return [node.truth_map.grid for node in self.lives if node.truth_map is not None
                and node.truth_map.grid is not None]


def run_mission(world: World, start: Pose, params: MissionParams = MissionParams(),
                record: str | Path | None = None, observers: Sequence[Node] = ()) -> MissionResult:
    """Explore `world` from `start` until exploration completes or fails, or `max_sim_s` passes. `observers`:
    more nodes on the bus (to watch it)."""
    with tempfile.TemporaryDirectory(prefix="mbot-mission-") as tmp:
        return _run_mission(world, start, params, record, observers, Path(tmp) / "slam")


def _run_mission(world: World, start: Pose, params: MissionParams, record: str | Path | None,
                 observers: Sequence[Node], autosave_prefix: Path) -> MissionResult:
    restarts = any(f.kind == "slam-kill" for f in params.faults)
    slam_options = SlamOptions(method=params.method, particles=params.particles, seed=params.seed,
                               autosave=str(autosave_prefix) if restarts else None)
    slam_base = SlamNodeParams(slam=SlamParams(mapping=aligned_mapping(world, params.map_margin_m)),
                               record_trajectory=True, truth_map=TruthMapParams())
    exploration = ExplorationNode(params.exploration)
    explorer = exploration.explorer
    headless = HeadlessParams(seed=params.seed, motion=params.motion)
    wall, cpu = time.perf_counter(), time.process_time()
    with HeadlessRobot(world, start, headless, record=record) as robot:
        runner = robot.runner
        slam = SlamProcess(robot, slam_options, slam_base)
        robot.add_process("explore", exploration)
        robot.check_needs()
        for node in observers:
            runner.add(node)
        runner.drop_probability = params.message_loss
        runner.drop_channels = set(LOSSY_CHANNELS)
        t0 = runner.now_us()
        for spec in params.faults:
            faults.install(spec, runner, t0, slam, seed=params.seed)
        finished = runner.run_while(lambda: explorer.state not in TERMINAL, params.max_sim_s, step_s=0.5)
        robot.run_for(1.0)  # the last stop reaches the wheels
        sim_s = (runner.now_us() - t0) / 1e6
        true_end = robot.true_pose
        collisions = robot.robot.collisions
        withheld = dict(runner.withheld)
        processes = tuple(robot.processes)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    grid = slam.node.slam.grid if slam.node.slam is not None else None
    radius = RobotParams().robot_radius_m
    errors = track_errors(slam.trajectory, slam.truth)
    position = (errors.errors[:, 0] ** 2 + errors.errors[:, 1] ** 2) ** 0.5 if errors.errors.size else None
    if not finished:
        result, reason = "timeout", f"still {explorer.state.name} after {params.max_sim_s:.0f} s"
    elif explorer.state == State.COMPLETED_EXPLORATION:
        result, reason = "completed", ""
    elif explorer.state == State.INCOMPLETE_EXPLORATION:
        result, reason = "incomplete", f"{len(explorer.given_up)} frontiers given up"
    else:
        result, reason = "failed", explorer.reason
    empty = OccupancyGrid.unknown(1, 1, world.meters_per_cell)
    return MissionResult(
        result=result, reason=reason, sim_s=sim_s, wall_s=wall, cpu_s=cpu, collisions=collisions,
        home_error_m=true_end.distance_to(start),
        driven_m=sum(a.distance_to(b) for a, b in zip(slam.truth, slam.truth[1:])),
        map=agreement(grid or empty, world, start, radius, slam.seen_maps),
        slam_rms_m=float((position ** 2).mean() ** 0.5) if position is not None else math.nan,
        slam_max_m=float(position.max()) if position is not None else math.nan,
        stats=explorer.stats, faults=[str(f) for f in params.faults], slam_counts=slam.node.counts(),
        withheld=withheld, processes=processes,
        given_up=[_given_up(g, grid or empty, world, start, radius) for g in explorer.given_up],
        grid=grid, trajectory=slam.trajectory, truth=slam.truth)


def _given_up(frontier: GivenUp, grid: OccupancyGrid, world: World, start: Pose, radius_m: float) -> dict:
    return {**asdict(frontier), "unexplored_m2": unexplored_floor_m2(grid, world, start, radius_m,
                                                                     frontier.x_m, frontier.y_m)}


def write_outputs(out: Path, result: MissionResult, world: World) -> list[Path]:
    """In `out`: the map (.map and PNG), the mission over the map and the world (PNG), SLAM's trajectory and
    its error (PNG), and the summary (text and JSON)."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    if result.grid is not None:
        write_map(result.grid, out / "map.map")
        save_png(result.grid, out / "map.png", pixels_per_cell=4)
        save_mission_png(out / "mission.png", result, world)
        plot_against_truth(out / "trajectory.png", result.trajectory, result.truth, result.grid,
                           title=f"exploration: {result.result}")
        written += [out / "map.map", out / "map.png", out / "mission.png", out / "trajectory.png"]
    (out / "summary.txt").write_text(result.text() + "\n")
    (out / "summary.json").write_text(json.dumps(result.summary(), indent=2) + "\n")
    return written + [out / "summary.txt", out / "summary.json"]


def probability(text: str) -> float:
    """argparse type: a number in [0, 1)."""
    value = non_negative_float(text)
    if not value < 1:
        raise argparse.ArgumentTypeError(f"{text} is not below 1")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--world", choices=sorted(WORLD_NAMES), default=DEFAULT_WORLD,
                        help=f"generated world (default {DEFAULT_WORLD})")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED,
                        help=f"world variation, robot and sensor noise (default {DEFAULT_SEED})")
    parser.add_argument("--map", help="explore the world of this .map or ROS map_server .yaml file instead "
                                      "(occupied cells are walls)")
    parser.add_argument("--start", type=parse_pose, metavar="X,Y,THETA",
                        help="start pose in metres and radians, '--start=-1,0.5,0' when X is negative (default: "
                             "the world's; for --map the free place nearest its middle)")
    parser.add_argument("--particles", type=positive_int, default=MissionParams.particles,
                        help="a fixed SLAM particle count (default: SLAM's adaptive count)")
    add_method_argument(parser)
    parser.add_argument("--max-time", type=positive_float, default=MissionParams.max_sim_s,
                        help=f"simulated seconds allowed (default {MissionParams.max_sim_s:.0f})")
    add_strategy_argument(parser)
    parser.add_argument("--message-loss", type=probability, default=0.0, metavar="P",
                        help="drop each path, acknowledgement, controller status and map with probability P "
                             "(default 0)")
    parser.add_argument("--fault", type=parse_fault, action="append", default=[],
                        metavar="NAME[:START[:DURATION[:SIZE]]]",
                        help="inject a fault (repeatable), START and DURATION in simulated seconds (inf: to the "
                             "end): " + "; ".join(faults.describe(name) for name in faults.KINDS))
    parser.add_argument("--out", default="out/mission", help="folder for the map, log and summary (default out/mission)")
    parser.add_argument("--no-log", action="store_true", help="do not record the LCM log")


def run(args: argparse.Namespace) -> int:
    world, start = load_world(WORLD_NAMES[args.world], args.map, args.seed, args.start)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UserError(f"{out}: cannot create the output folder: {err.strerror or err}") from None
    log_path = None if args.no_log else out / "mission.log"
    source = args.map or f"{args.world} world, seed {args.seed}"
    print(f"exploring the {source}: {world}", flush=True)
    params = MissionParams(seed=args.seed, method=args.method, particles=args.particles, max_sim_s=args.max_time,
                           message_loss=args.message_loss, faults=tuple(args.fault),
                           exploration=exploration_params(ExploreOptions(args.strategy)))
    result = run_mission(world, start, params, record=log_path)
    written = write_outputs(out, result, world)
    print(result.text())
    for path in ([log_path] if log_path else []) + written:
        print(f"wrote {path}")
    return 0 if result.result == "completed" else 1
