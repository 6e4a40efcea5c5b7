"""Which frontier to drive to: the cheapest path (the planner's own path cost, not straight-line distance),
less a bonus for the frontier's size."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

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
    """The chosen target (None when no candidate had a path) and the frontiers whose plan failed."""

    target: Target | None = None
    failed: list[tuple[Frontier, PlanResult]] = field(default_factory=list)


def goal_pose(frontier: Frontier, utime: int = 0) -> Pose:
    """The pose to plan to for a frontier: its goal, heading left to the path (NaN: keep the last segment's)."""
    assert frontier.goal_m is not None
    return Pose(frontier.goal_m[0], frontier.goal_m[1], math.nan, utime)


def choose_target(frontiers: Sequence[Frontier], costs: np.ndarray, grid: OccupancyGrid, distances: DistanceGrid,
                  start: Pose, astar: AStarParams, size_weight: float) -> Choice:
    """The frontier (with a goal) of least score = path cost (m) - `size_weight` * span (m), planned.

    `costs` is `planner.astar.path_costs` from `start` on `grid`: the cost `plan_path` finds to every cell,
    from one search. Frontiers are tried in order of score (ties: the first listed) until one plans.
    """
    scored = []
    for k, f in enumerate(frontiers):
        if f.goal_m is None:
            continue
        i, j = grid.cell_of(*f.goal_m)
        cost = float(costs[j, i])
        if math.isfinite(cost):
            scored.append((cost - size_weight * f.span_m, k))
    choice = Choice()
    for score, k in sorted(scored):
        frontier = frontiers[k]
        goal = goal_pose(frontier, start.utime)
        result = plan_path(grid, start, goal, astar, distances)
        if result.found:
            choice.target = Target(frontier, goal, result, score)
            return choice
        choice.failed.append((frontier, result))
    return choice
