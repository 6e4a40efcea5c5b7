"""`mbot explore`: frontier exploration and return home as an LCM process (needs SLAM and the motion
controller running: `mbot slam`, `mbot motion`)."""

from __future__ import annotations

import argparse
from dataclasses import replace

from explore.explorer import ExplorationParams
from explore.frontiers import FrontierParams
from explore.node import ExplorationNode
from mbot.cli import add_lcm_arguments, non_negative_float, positive_float, positive_int
from mbot.runtime import LiveRunner
from mbot.staleness import StalenessParams
from planner.cli import add_astar_arguments, astar_params_from_args

DEFAULTS = ExplorationParams()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_lcm_arguments(parser)
    add_astar_arguments(parser, robot_radius_m=DEFAULTS.astar.robot_radius_m)
    parser.add_argument("--min-frontier", type=non_negative_float, default=DEFAULTS.frontiers.min_span_m, metavar="M",
                        help=f"smallest frontier span that counts (default {DEFAULTS.frontiers.min_span_m} m)")
    parser.add_argument("--size-weight", type=non_negative_float, default=DEFAULTS.size_weight,
                        help="metres of path cost one metre of frontier span is worth when choosing "
                             f"(default {DEFAULTS.size_weight})")
    parser.add_argument("--max-failures", type=positive_int, default=DEFAULTS.max_failures,
                        help=f"failures before a frontier is blacklisted (default {DEFAULTS.max_failures})")
    parser.add_argument("--progress-timeout", type=positive_float, default=DEFAULTS.progress_timeout_s, metavar="S",
                        help=f"no progress this long starts a recovery (default {DEFAULTS.progress_timeout_s:.0f} s)")
    parser.add_argument("--pose-timeout", type=positive_float, metavar="S",
                        help="stop the robot when SLAM_POSE is older (default: "
                             f"{StalenessParams.periods:g} of the longer intervals it comes at "
                             "(their 90th percentile), "
                             f"{DEFAULTS.pose_timeout_s:g} s at least)")
    parser.add_argument("--team-number", type=int, default=DEFAULTS.team_number,
                        help="team_number in EXPLORATION_STATUS (default 0)")


def params_from_args(args: argparse.Namespace) -> ExplorationParams:
    return replace(DEFAULTS, astar=astar_params_from_args(args),
                   frontiers=FrontierParams(min_span_m=args.min_frontier,
                                            goal_search_cells=DEFAULTS.frontiers.goal_search_cells),
                   size_weight=args.size_weight, max_failures=args.max_failures,
                   progress_timeout_s=args.progress_timeout, team_number=args.team_number)


def run(args: argparse.Namespace) -> int:
    params = params_from_args(args)
    pose_timeout = StalenessParams(limit_s=args.pose_timeout, floor_s=params.pose_timeout_s)
    LiveRunner([ExplorationNode(params, pose_timeout)], args.lcm_url, args.channel_prefix).run()
    return 0
