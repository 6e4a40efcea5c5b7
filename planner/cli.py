"""`mbot planner`: the A* planner process (goals on PLANNER_GOAL, paths on CONTROLLER_PATH)."""

from __future__ import annotations

import argparse

from mbot.cli import add_lcm_arguments, non_negative_float
from mbot.runtime import LiveRunner
from planner.astar import AStarParams
from planner.node import PlannerNode, PlannerParams


def add_astar_arguments(parser: argparse.ArgumentParser, robot_radius_m: float = AStarParams.robot_radius_m) -> None:
    """The A* options shared by `mbot planner` and `mbot astar-test`."""
    defaults = AStarParams()
    parser.add_argument("--connectivity", type=int, choices=(4, 8), default=defaults.connectivity,
                        help=f"4- or 8-connected moves (default {defaults.connectivity})")
    parser.add_argument("--robot-radius", type=non_negative_float, default=robot_radius_m, metavar="M",
                        help=f"cells closer than this to an obstacle are refused (default {robot_radius_m} m)")
    parser.add_argument("--cost-distance", type=non_negative_float, default=defaults.max_cost_distance_m,
                        metavar="M", help="obstacle cost (md - od)^dce below this obstacle distance md "
                                          f"(default {defaults.max_cost_distance_m} m; 0 disables it)")
    parser.add_argument("--cost-exponent", type=non_negative_float, default=defaults.distance_cost_exponent,
                        metavar="DCE",
                        help=f"exponent dce of the obstacle cost (default {defaults.distance_cost_exponent})")
    parser.add_argument("--snap-radius", type=non_negative_float, default=defaults.snap_radius_m, metavar="M",
                        help="an unsafe start or goal moves to a safe cell this close "
                             f"(default {defaults.snap_radius_m} m; 0 never moves them)")
    parser.add_argument("--unknown-free", action="store_true",
                        help="plan through unknown cells (log-odds 0); by default they are obstacles")


def astar_params_from_args(args: argparse.Namespace) -> AStarParams:
    return AStarParams(robot_radius_m=args.robot_radius, connectivity=args.connectivity,
                       max_cost_distance_m=args.cost_distance, distance_cost_exponent=args.cost_exponent,
                       snap_radius_m=args.snap_radius, unknown_is_obstacle=not args.unknown_free)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_lcm_arguments(parser)
    add_astar_arguments(parser)
    parser.add_argument("--goal-reached", type=non_negative_float, default=PlannerParams.goal_reached_m,
                        metavar="M", help="the goal is done (no more re-planning) once the robot is this close "
                                          f"(default {PlannerParams.goal_reached_m} m)")


def params_from_args(args: argparse.Namespace) -> PlannerParams:
    return PlannerParams(astar=astar_params_from_args(args), goal_reached_m=args.goal_reached)


def run(args: argparse.Namespace) -> int:
    params = params_from_args(args)
    LiveRunner([PlannerNode(params)], args.lcm_url, args.channel_prefix).run()
    return 0
