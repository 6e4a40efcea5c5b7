"""The trip home: the first SLAM pose is home; the path back is planned from wherever the robot is, tried
again on later maps when there is none, and the trip fails after `max_home_failures` maps in a row without
one. Home is reached within `home_tolerance_m` of it, or of the safe cell the planner moved the goal to when home
lies inside an obstacle's clearance on the current map (a map that shifted after a SLAM restart or a loop closure:
driving to that cell again and again would never come nearer)."""

from __future__ import annotations

import enum
import logging
from dataclasses import dataclass

from explore.checks import require_at_least_one, require_positive
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from planner.astar import AStarParams, PlanFailure, PlanResult, plan_path
from planner.distance import DistanceGrid

log = logging.getLogger("mbot.explore")


@dataclass(frozen=True)
class HomeParams:
    home_tolerance_m: float = 0.05
    max_home_failures: int = 10           # maps in a row without a path home before failing

    def __post_init__(self) -> None:
        require_positive(self, "home_tolerance_m")
        require_at_least_one(self, "max_home_failures")


class HomeStep(enum.Enum):
    FOLLOW = "follow"      # drive the path found
    RECOVER = "recover"    # the robot stands where no path can start
    WAIT = "wait"          # no path yet: try again on the next map
    FAIL = "fail"          # no path for too long (`TripHome.reason`)


class TripHome:
    """`set_home` with the first pose; `plan` each time a path home is wanted; `error_m` how far off it is."""

    def __init__(self, params: HomeParams = HomeParams()) -> None:
        self.params = params
        self.home: Pose | None = None
        self.end: Pose | None = None          # where the last path home ends: home, or the safe cell nearest it
        self.failures = 0
        self.reason = ""

    def set_home(self, pose: Pose) -> None:
        if self.home is None:
            self.home = pose

    def plan(self, grid: OccupancyGrid, start: Pose, astar: AStarParams,
             distances: DistanceGrid) -> tuple[HomeStep, PlanResult]:
        assert self.home is not None
        result = plan_path(grid, start, self.home, astar, distances)
        if result.found:
            self.failures = 0
            self.end = result.path[-1]
            log.info("path home: %.2f m", result.length_m)
            return HomeStep.FOLLOW, result
        if result.failure == PlanFailure.START_UNSAFE:
            return HomeStep.RECOVER, result
        self.failures += 1
        log.warning("no path home yet (%d): %s", self.failures, result.reason)
        if self.failures >= self.params.max_home_failures:
            self.reason = f"no safe path home: {result.reason}"
            return HomeStep.FAIL, result
        return HomeStep.WAIT, result

    def error_m(self, pose: Pose) -> float:
        assert self.home is not None
        return pose.distance_to(self.home)

    def at_home(self, pose: Pose) -> bool:
        """Within `home_tolerance_m` of home, or of where the last path home ended (the planner's safe cell
        nearest home, when home itself is not safe on the map)."""
        tolerance = self.params.home_tolerance_m
        return self.error_m(pose) <= tolerance or (self.end is not None and pose.distance_to(self.end) <= tolerance)
