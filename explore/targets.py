"""Which frontier to drive to, by one of three strategies (`Strategy`), each scoring the frontiers with a
reachable goal (lower is better); the best that plans wins.

- `nearest`: explore_lite's plain rule, the straight-line distance from the robot to the frontier's nearest
  cell (the baseline).
- `cost`: the planner's own path cost to the frontier's goal, less `size_weight` metres per metre of span.
- `gain`: information gain per metre: the unknown area (m^2) within `gain_radius_m` of the goal, divided by
  the path cost plus `gain_offset_m` (which keeps a frontier next to the robot from winning on nothing).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from explore.frontiers import Frontier
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from planner.astar import AStarParams, PlanResult, plan_path
from planner.distance import DistanceGrid


class Strategy(enum.Enum):
    NEAREST = "nearest"
    COST = "cost"
    GAIN = "gain"


@dataclass(frozen=True)
class Target:
    frontier: Frontier
    goal: Pose
    plan: PlanResult
    score: float


@dataclass
class Choice:
    """The chosen target (None when no candidate had a path) and the frontiers whose plan failed."""

    target: Target | None = None
    failed: list[tuple[Frontier, PlanResult]] = field(default_factory=list)


@dataclass(frozen=True)
class Scoring:
    """How `score` ranks frontiers (see the module docstring)."""

    strategy: Strategy = Strategy.COST
    size_weight: float = 0.5              # metres of path cost one metre of frontier span is worth (cost)
    gain_radius_m: float = 1.0            # unknown area counted this far around a goal, in x and in y (gain)
    gain_offset_m: float = 1.0            # metres added to every path cost (gain)


def goal_pose(frontier: Frontier, utime: int = 0) -> Pose:
    """The pose to plan to for a frontier: its goal, heading left to the path (NaN: keep the last segment's)."""
    assert frontier.goal_m is not None
    return Pose(frontier.goal_m[0], frontier.goal_m[1], math.nan, utime)


def unknown_area_m2(grid: OccupancyGrid, points_m: Sequence[tuple[float, float]], radius_m: float) -> np.ndarray:
    """Unknown area (m^2) in the square of half-side `radius_m` around each point, from one summed-area table."""
    table = np.zeros((grid.height + 1, grid.width + 1), np.int64)
    table[1:, 1:] = np.cumsum(np.cumsum(grid.cells == 0, axis=0), axis=1)
    r = max(0, round(radius_m / grid.meters_per_cell))
    out = np.zeros(len(points_m))
    for k, (x, y) in enumerate(points_m):
        i, j = grid.cell_of(x, y)
        i0, i1 = min(max(i - r, 0), grid.width), min(max(i + r + 1, 0), grid.width)
        j0, j1 = min(max(j - r, 0), grid.height), min(max(j + r + 1, 0), grid.height)
        out[k] = table[j1, i1] - table[j0, i1] - table[j1, i0] + table[j0, i0]
    return out * grid.meters_per_cell ** 2


def score(frontiers: Sequence[Frontier], costs: np.ndarray, grid: OccupancyGrid, start: Pose,
          scoring: Scoring) -> list[tuple[float, int]]:
    """(score, index) of every frontier with a goal of finite path cost (`costs`: `planner.astar.path_costs`
    from `start` on `grid`), best (least) first; ties keep the order of `frontiers`."""
    usable = []
    for k, f in enumerate(frontiers):
        if f.goal_m is not None:
            i, j = grid.cell_of(*f.goal_m)
            if math.isfinite(cost := float(costs[j, i])):
                usable.append((k, cost))
    if scoring.strategy == Strategy.NEAREST:
        values = [float(np.hypot(*(frontiers[k].points_m - (start.x, start.y)).T).min()) for k, _ in usable]
    elif scoring.strategy == Strategy.COST:
        values = [cost - scoring.size_weight * frontiers[k].span_m for k, cost in usable]
    else:
        gains = unknown_area_m2(grid, [frontiers[k].goal_m for k, _ in usable], scoring.gain_radius_m)
        values = [-gain / (cost + scoring.gain_offset_m) for gain, (_, cost) in zip(gains, usable)]
    return sorted((value, k) for value, (k, _) in zip(values, usable))


def choose_target(frontiers: Sequence[Frontier], costs: np.ndarray, grid: OccupancyGrid, distances: DistanceGrid,
                  start: Pose, astar: AStarParams, scoring: Scoring = Scoring()) -> Choice:
    """The best-scored frontier (`score`) that plans: frontiers are tried in order of score until one does."""
    choice = Choice()
    for value, k in score(frontiers, costs, grid, start, scoring):
        frontier = frontiers[k]
        goal = goal_pose(frontier, start.utime)
        result = plan_path(grid, start, goal, astar, distances)
        if result.found:
            choice.target = Target(frontier, goal, result, value)
            return choice
        choice.failed.append((frontier, result))
    return choice
