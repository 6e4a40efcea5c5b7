"""`mbot explore`: frontier exploration and return home as an LCM process (needs SLAM and the motion
controller running: `mbot slam`, `mbot motion`)."""

from __future__ import annotations

import argparse
from dataclasses import replace

from explore.node import ExplorationNode
from explore.params import ExplorationParams
from explore.targets import Strategy
from mbot.cli import add_lcm_arguments, non_negative_float, positive_float, positive_int
from mbot.runtime import LiveRunner
from mbot.staleness import StalenessParams, adaptive_limit_help
from planner.cli import add_astar_arguments, astar_params_from_args

DEFAULTS = ExplorationParams()


def add_strategy_argument(parser: argparse.ArgumentParser) -> None:
    """--strategy: how the next frontier is chosen (`explore.targets`)."""
    default = DEFAULTS.selection.scoring.strategy.value
    parser.add_argument("--strategy", choices=[s.value for s in Strategy], default=default,
                        help="choose frontiers by straight-line distance (nearest: explore_lite's baseline), "
                             f"path cost less a size bonus (cost) or unknown area per metre (gain); default {default}")


def with_strategy(params: ExplorationParams, strategy: str) -> ExplorationParams:
    """`params` choosing frontiers by `strategy` (a `Strategy` value)."""
    selection = params.selection
    return replace(params, selection=replace(selection, scoring=replace(selection.scoring, strategy=Strategy(strategy))))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_lcm_arguments(parser)
    add_astar_arguments(parser, robot_radius_m=DEFAULTS.astar.robot_radius_m)
    selection = DEFAULTS.selection
    parser.add_argument("--min-frontier", type=non_negative_float, default=selection.frontiers.min_span_m, metavar="M",
                        help=f"smallest frontier span that counts (default {selection.frontiers.min_span_m} m)")
    add_strategy_argument(parser)
    parser.add_argument("--size-weight", type=non_negative_float, default=selection.scoring.size_weight,
                        help="metres of path cost one metre of frontier span is worth when choosing by cost "
                             f"(default {selection.scoring.size_weight})")
    parser.add_argument("--max-failures", type=positive_int, default=selection.max_failures,
                        help=f"failures before a frontier is given up (default {selection.max_failures})")
    parser.add_argument("--progress-timeout", type=positive_float, default=DEFAULTS.recovery.progress_timeout_s,
                        metavar="S", help="no progress this long starts a recovery "
                                          f"(default {DEFAULTS.recovery.progress_timeout_s:.0f} s)")
    parser.add_argument("--pose-timeout", type=positive_float, metavar="S",
                        help=adaptive_limit_help("stop the robot when SLAM_POSE is older",
                                                 StalenessParams(floor_s=DEFAULTS.watchdog.pose_timeout_s)))
    parser.add_argument("--team-number", type=int, default=DEFAULTS.team_number,
                        help="team_number in EXPLORATION_STATUS (default 0)")


def params_from_args(args: argparse.Namespace) -> ExplorationParams:
    selection = DEFAULTS.selection
    selection = replace(selection, frontiers=replace(selection.frontiers, min_span_m=args.min_frontier),
                        scoring=replace(selection.scoring, strategy=Strategy(args.strategy),
                                        size_weight=args.size_weight),
                        max_failures=args.max_failures)
    return replace(DEFAULTS, astar=astar_params_from_args(args), selection=selection,
                   recovery=replace(DEFAULTS.recovery, progress_timeout_s=args.progress_timeout),
                   team_number=args.team_number)


def run(args: argparse.Namespace) -> int:
    params = params_from_args(args)
    pose_timeout = StalenessParams(limit_s=args.pose_timeout, floor_s=params.watchdog.pose_timeout_s)
    LiveRunner([ExplorationNode(params, pose_timeout)], args.lcm_url, args.channel_prefix).run()
    return 0
