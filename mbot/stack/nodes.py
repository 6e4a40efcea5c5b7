"""The stack's processes on the simulated bus: the node each process of `mbot.stack.processes` runs there, made
from the same typed options as its command line, on a base of the parameters a command line does not carry."""

from __future__ import annotations

from dataclasses import replace

from explore.cli import with_strategy
from explore.node import ExplorationNode
from explore.params import ExplorationParams
from mbot.grid import OccupancyGrid
from mbot.maps.load import load_map
from mbot.stack.processes import ExploreOptions, PlannerOptions, SlamOptions
from planner.node import PlannerNode, PlannerParams
from slam import autosave
from slam.node import SlamNode, SlamNodeParams
from slam.slam import LOCALIZATION_ONLY


def slam_node_params(options: SlamOptions, base: SlamNodeParams = SlamNodeParams()) -> SlamNodeParams:
    """What `mbot slam` runs with `options.args()`, on `base` for the rest (a runner's map aligned with its world,
    recording the trajectory, a trial's filter settings). On the default base, exactly the command's."""
    slam = base.slam
    mapping = slam.mapping if options.max_range_m is None else replace(slam.mapping, max_range_m=options.max_range_m)
    particles = slam.filter if options.particles is None else replace(slam.filter, num_particles=options.particles)
    slam = replace(slam, method=options.method or slam.method, mapping=mapping, filter=particles,
                   mode=LOCALIZATION_ONLY if options.localize_on else slam.mode,
                   global_localization=replace(slam.global_localization, unknown_start=options.global_start))
    return replace(base, slam=slam, autosave_prefix=options.autosave or base.autosave_prefix,
                   autosave_period_s=options.autosave_period_s or base.autosave_period_s,
                   seed=base.seed if options.seed is None else options.seed)


def slam_node(options: SlamOptions, base: SlamNodeParams = SlamNodeParams(),
              grid: OccupancyGrid | None = None) -> SlamNode:
    """The SLAM node of `options` (resumed from `options.resume`'s autosave when set); `grid`: the map to localize
    on, else the file `options.localize_on` names."""
    if grid is None and options.localize_on:
        grid = load_map(options.localize_on)
    resume = autosave.load(options.resume) if options.resume else None
    return SlamNode(slam_node_params(options, base), grid=grid, resume=resume)


def planner_params(options: PlannerOptions, base: PlannerParams = PlannerParams()) -> PlannerParams:
    """What `mbot planner` runs with `options.args()`, on `base` for the rest."""
    if options.robot_radius_m is None:
        return base
    return replace(base, astar=replace(base.astar, robot_radius_m=options.robot_radius_m))


def planner_node(options: PlannerOptions, base: PlannerParams = PlannerParams()) -> PlannerNode:
    return PlannerNode(planner_params(options, base))


def exploration_params(options: ExploreOptions, base: ExplorationParams = ExplorationParams()) -> ExplorationParams:
    """What `mbot explore` runs with `options.args()`, on `base` for the rest."""
    return base if options.strategy is None else with_strategy(base, options.strategy)


def exploration_node(options: ExploreOptions, base: ExplorationParams = ExplorationParams()) -> ExplorationNode:
    return ExplorationNode(exploration_params(options, base))
