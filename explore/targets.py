"""Which frontier to drive to: the cheapest A* path (the planner's cost, not straight-line distance), less a
bonus for the frontier's size."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from explore.frontiers import Frontier
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from planner.astar import AStarParams, PlanResult, plan_path
from planner.distance import DistanceGrid


@dataclass(frozen=True)
class Target:
    frontier: Frontier
    goal: Pose
    plan: PlanResult
    score_m: float


@dataclass
class Choice:
    """The chosen target (None when no candidate had a path), the frontiers whose plan failed, and how many
    paths were planned."""

    target: Target | None = None
    failed: list[tuple[Frontier, PlanResult]] = field(default_factory=list)
    planned: int = 0


def goal_pose(frontier: Frontier, utime: int = 0) -> Pose:
    """The pose to plan to for a frontier: its goal, heading left to the path (NaN: keep the last segment's)."""
    assert frontier.goal_m is not None
    return Pose(frontier.goal_m[0], frontier.goal_m[1], math.nan, utime)


def choose_target(frontiers: Sequence[Frontier], grid: OccupancyGrid, distances: DistanceGrid, start: Pose,
                  astar: AStarParams, size_weight: float) -> Choice:
    """The frontier (with a goal) of least score = path cost (m) - `size_weight` * span (m).

    Branch and bound: a path costs at least the straight-line distance to its goal less the start's move
    to a safe cell and a cell each end, so frontiers are planned in order of that bound and the search
    stops once the bound cannot beat the best score found. Ties go to the frontier listed first.
    """
    slack = astar.snap_radius_m + 2 * grid.meters_per_cell
    bounds = sorted((math.hypot(f.goal_m[0] - start.x, f.goal_m[1] - start.y) - slack - size_weight * f.span_m, k)
                    for k, f in enumerate(frontiers) if f.goal_m is not None)
    choice = Choice()
    for bound, k in bounds:
        if choice.target is not None and bound >= choice.target.score_m:
            break
        frontier = frontiers[k]
        goal = goal_pose(frontier, start.utime)
        result = plan_path(grid, start, goal, astar, distances)
        choice.planned += 1
        if not result.found:
            choice.failed.append((frontier, result))
            continue
        score = result.cost_m - size_weight * frontier.span_m
        if choice.target is None or score < choice.target.score_m:
            choice.target = Target(frontier, goal, result, score)
    return choice
