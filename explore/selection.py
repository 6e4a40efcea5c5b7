"""Target selection: the frontiers of the latest map (found again only when the map or the pose changed),
whether an earlier target is still one of them, the failures and give-ups of frontiers, their second
chances, and the choice of the next target (`explore.targets`)."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from explore.blacklist import FailureMemory, RetryParams
from explore.frontiers import Frontier, FrontierMasks, FrontierParams, find_frontiers
from explore.targets import Choice, Scoring, choose_target
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from planner.astar import AStarParams, path_costs, reachable_cells
from planner.distance import DistanceGrid

log = logging.getLogger("mbot.explore")


@dataclass(frozen=True)
class SelectionParams:
    frontiers: FrontierParams = field(default_factory=FrontierParams)
    scoring: Scoring = field(default_factory=Scoring)
    retry: RetryParams = field(default_factory=RetryParams)
    max_failures: int = 3                 # failures before a frontier is given up
    same_frontier_cells: int = 2          # a frontier is the same one on a newer map when at least ...
    same_frontier_share: float = 0.5      # ... this share of its cells lies within that many cells of the old one's

    def __post_init__(self) -> None:
        if self.max_failures < 1:
            raise ValueError(f"max_failures must be at least 1, got {self.max_failures}")
        if self.same_frontier_cells < 0 or not 0 < self.same_frontier_share <= 1:
            raise ValueError("same_frontier_cells must be >= 0 and same_frontier_share in (0, 1]")
        scoring = self.scoring
        if min(scoring.size_weight, scoring.gain_radius_m, scoring.gain_weight_m_per_m2) < 0:
            raise ValueError("size_weight, gain_radius_m and gain_weight_m_per_m2 must be >= 0")


# Why a frontier that stays after the robot reached its goal is given up: the robot stood at the reachable
# place nearest to it and still could not see into it (a slit, a gap too narrow to pass): it is out of reach.
OUT_OF_REACH = "its goal was reached but it is still there"


@dataclass(frozen=True)
class GivenUp:
    """A frontier still on the map that exploration gave up: where (m), how wide (m), why."""

    x_m: float
    y_m: float
    span_m: float
    reason: str

    @property
    def out_of_reach(self) -> bool:
        """Given up because no reachable place shows it: it leaves no reachable frontier unexplored."""
        return self.reason == OUT_OF_REACH

    def __str__(self) -> str:
        return f"({self.x_m:.2f}, {self.y_m:.2f}) {self.span_m:.2f} m wide: {self.reason}"


class TargetSelector:
    """`survey` the latest map from the pose, then `choose`; report failures with `fail` and `give_up`."""

    def __init__(self, params: SelectionParams = SelectionParams()) -> None:
        self.params = params
        self.memory = FailureMemory(params.max_failures, params.same_frontier_cells, params.same_frontier_share,
                                    params.retry)
        self.frontiers: list[Frontier] = []
        self.reachable = np.zeros((0, 0), bool)   # cells a path reaches from the surveyed pose on the surveyed map
        self.retries = 0
        self._key: tuple | None = None
        self._masks = FrontierMasks()             # kept from map to map: redone where the map changed

    def survey(self, grid: OccupancyGrid, pose: Pose, map_number: int, astar: AStarParams,
               distances: DistanceGrid) -> list[Frontier]:
        """The frontiers of `grid` (the `map_number`th map), with goals reachable from `pose`."""
        key = (map_number, pose.x, pose.y)
        if self._key != key:
            self.reachable = reachable_cells(grid, pose, astar, distances)
            self.frontiers = find_frontiers(grid, self.reachable, self.params.frontiers, self._masks)
            self._key = key
        return self.frontiers

    @property
    def stranded(self) -> bool:
        """The surveyed pose reaches no cell at all (it stands where no path can start)."""
        return not self.reachable.any()

    def alive(self, frontier: Frontier, cell_m: float) -> bool:
        """Whether `frontier` (found on an earlier map) is still a frontier of the surveyed one."""
        return any(self.memory.same(frontier, f.points_m, cell_m) >= self.params.same_frontier_share
                   for f in self.frontiers)

    def candidates(self, grid: OccupancyGrid, robot_m: tuple[float, float]) -> list[Frontier]:
        """The surveyed frontiers with a goal that are not given up (after giving second chances)."""
        for entry, why in self.memory.parole(grid, robot_m):
            self.retries += 1
            log.info("frontier at (%.2f, %.2f) tried again: %s", *entry.centroid_m, why)
        mpc = grid.meters_per_cell
        return [f for f in self.frontiers if not f.blacklisted and not self.memory.is_blacklisted(f, mpc)]

    def choose(self, candidates: list[Frontier], grid: OccupancyGrid, distances: DistanceGrid, start: Pose,
               astar: AStarParams) -> Choice:
        """The best candidate that plans (see `explore.targets`); those that did not plan failed."""
        costs = path_costs(grid, start, astar, distances)   # the one search, only when a target is chosen
        choice = choose_target(candidates, costs, grid, distances, start, astar, self.params.scoring)
        for frontier, result in choice.failed:
            self.fail(frontier, f"no path: {result.reason}", grid, start)
        return choice

    def fail(self, frontier: Frontier, why: str, grid: OccupancyGrid, robot: Pose | None) -> None:
        """One failure of `frontier`; the `max_failures`th gives it up."""
        given_up = self.memory.fail(frontier, grid, why, None if robot is None else (robot.x, robot.y))
        log.info("frontier at (%.2f, %.2f) failed (%d): %s%s", *frontier.centroid_m,
                 self.memory.failures_of(frontier, grid.meters_per_cell), why, "; blacklisted" if given_up else "")

    def give_up(self, frontier: Frontier, why: str, grid: OccupancyGrid, robot: Pose | None) -> None:
        """Give `frontier` up at once."""
        self.memory.blacklist(frontier, grid, why, None if robot is None else (robot.x, robot.y))
        log.info("%s: frontier at (%.2f, %.2f) blacklisted", why, *frontier.centroid_m)

    def given_up(self, cell_m: float) -> list[GivenUp]:
        """The surveyed frontiers that were given up, with why."""
        out = []
        for frontier in self.frontiers:
            entry = self.memory.given_up_as(frontier, cell_m)
            if entry is not None and frontier.goal_m is not None:
                out.append(GivenUp(*frontier.centroid_m, frontier.span_m, entry.reason))
        return out
