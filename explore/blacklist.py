"""Failures remembered per frontier, recognised by its cells from map to map: a frontier that keeps failing
is given up (blacklisted), and tried again once the map around it has changed or the robot can come at it
from another side."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from explore.frontiers import Frontier, shared_fraction
from mbot.grid import OccupancyGrid


@dataclass(frozen=True)
class RetryParams:
    """A frontier given up is tried again (at most `max_retries` times; one more failure gives it up again)
    when, in the map within `margin_m` of its cells, at least `changed_cells` cells became known or turned
    from occupied to free; or when the robot stands at least `side_m` from, and more than `side_rad` around
    the frontier from, every place it failed from."""

    max_retries: int = 2
    margin_m: float = 0.5
    changed_cells: int = 40
    side_m: float = 1.0
    side_rad: float = math.pi / 2

    def __post_init__(self) -> None:
        if self.max_retries < 0 or self.changed_cells < 1:
            raise ValueError(f"need max_retries >= 0 and changed_cells >= 1, got {self.max_retries}, "
                             f"{self.changed_cells}")
        for name in ("margin_m", "side_m", "side_rad"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {getattr(self, name)}")


@dataclass
class Remembered:
    points_m: np.ndarray      # the cell centres of the frontier when it last failed
    failures: int = 0
    blacklisted: bool = False
    reason: str = ""                              # why it failed last
    centroid_m: tuple[float, float] = (math.nan, math.nan)
    span_m: float = 0.0
    retries: int = 0
    from_m: list[tuple[float, float]] = field(default_factory=list)   # where the robot was at each failure
    window: tuple[int, int, int, int] = (0, 0, 0, 0)                   # map cells around it: i0, j0, i1, j1
    snapshot: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.int8))   # their signs then


def _window(grid: OccupancyGrid, points_m: np.ndarray, margin_m: float) -> tuple[int, int, int, int]:
    lo = grid.cell_of(*(points_m.min(axis=0) - margin_m))
    hi = grid.cell_of(*(points_m.max(axis=0) + margin_m))
    return (max(0, lo[0]), max(0, lo[1]), min(grid.width, hi[0] + 1), min(grid.height, hi[1] + 1))


def _signs(grid: OccupancyGrid, window: tuple[int, int, int, int]) -> np.ndarray:
    i0, j0, i1, j1 = window
    return np.sign(grid.cells[j0:j1, i0:i1])


class FailureMemory:
    """Two frontiers are the same when at least `share` of the newer one's cells lie within `reach_cells` cells
    of the older one's (`shared_fraction`). A failure adds to the remembered frontier it is the same as
    (the best match), else starts a new one; one with `max_failures` failures is blacklisted, and so is every
    frontier that is the same as a blacklisted one, until `parole` lets it be tried again."""

    def __init__(self, max_failures: int, reach_cells: int = 2, share: float = 0.5,
                 retry: RetryParams = RetryParams()) -> None:
        if max_failures < 1 or reach_cells < 0 or not 0 < share <= 1:
            raise ValueError(f"need max_failures >= 1, reach_cells >= 0, 0 < share <= 1; got {max_failures}, "
                             f"{reach_cells}, {share}")
        self.max_failures = max_failures
        self.reach_cells = reach_cells
        self.share = share
        self.retry = retry
        self.remembered: list[Remembered] = []

    def same(self, frontier: Frontier, points_m: np.ndarray, cell_m: float) -> float:
        """How much of `frontier` lies on `points_m` (0 to 1)."""
        return shared_fraction(frontier.points_m, points_m, cell_m, self.reach_cells)

    def match(self, frontier: Frontier, cell_m: float) -> Remembered | None:
        """The remembered frontier `frontier` is (the best match), or None."""
        scored = [(self.same(frontier, r.points_m, cell_m), k) for k, r in enumerate(self.remembered)]
        best = max(scored, default=(0.0, -1))
        return self.remembered[best[1]] if best[0] >= self.share else None

    def fail(self, frontier: Frontier, grid: OccupancyGrid, why: str = "",
             robot_m: tuple[float, float] | None = None) -> bool:
        """Count one failure of `frontier` on `grid` (`why`; the robot at `robot_m`); True when it is (now)
        blacklisted."""
        entry = self.match(frontier, grid.meters_per_cell)
        if entry is None:
            entry = Remembered(frontier.points_m)
            self.remembered.append(entry)
        entry.points_m = frontier.points_m
        entry.failures += 1
        entry.reason, entry.centroid_m, entry.span_m = why, frontier.centroid_m, frontier.span_m
        if robot_m is not None:
            entry.from_m.append(robot_m)
        if not entry.blacklisted and entry.failures >= self.max_failures:
            entry.blacklisted = True
            entry.window = _window(grid, frontier.points_m, self.retry.margin_m)
            entry.snapshot = _signs(grid, entry.window)
        return entry.blacklisted

    def blacklist(self, frontier: Frontier, grid: OccupancyGrid, why: str = "",
                  robot_m: tuple[float, float] | None = None) -> None:
        """Blacklist `frontier` at once."""
        while not self.fail(frontier, grid, why, robot_m):
            robot_m = None

    def failures_of(self, frontier: Frontier, cell_m: float) -> int:
        entry = self.match(frontier, cell_m)
        return 0 if entry is None else entry.failures

    def is_blacklisted(self, frontier: Frontier, cell_m: float) -> bool:
        return self.given_up_as(frontier, cell_m) is not None

    def given_up_as(self, frontier: Frontier, cell_m: float) -> Remembered | None:
        """The blacklisted frontier `frontier` is the same as, or None."""
        return next((r for r in self.remembered
                     if r.blacklisted and self.same(frontier, r.points_m, cell_m) >= self.share), None)

    def changed_cells(self, entry: Remembered, grid: OccupancyGrid) -> int:
        """Cells around a blacklisted frontier that became known, or turned from occupied to free, since."""
        now = _signs(grid, entry.window)
        if now.shape != entry.snapshot.shape:
            return 0
        return int(((entry.snapshot == 0) & (now != 0)).sum() + ((entry.snapshot > 0) & (now < 0)).sum())

    def from_another_side(self, entry: Remembered, robot_m: tuple[float, float]) -> bool:
        """Whether the robot stands `side_m` or more from, and more than `side_rad` around the frontier's
        centroid from, every place the frontier failed from."""
        if not entry.from_m:
            return False
        cx, cy = entry.centroid_m
        here = math.atan2(robot_m[1] - cy, robot_m[0] - cx)
        for x, y in entry.from_m:
            turn = abs(math.remainder(here - math.atan2(y - cy, x - cx), 2 * math.pi))
            if math.hypot(robot_m[0] - x, robot_m[1] - y) < self.retry.side_m or turn <= self.retry.side_rad:
                return False
        return True

    def parole(self, grid: OccupancyGrid, robot_m: tuple[float, float]) -> list[tuple[Remembered, str]]:
        """Lift the blacklisting of every frontier worth another try (see `RetryParams`): one more failure
        blacklists it again. Returns those lifted, each with why."""
        lifted = []
        for entry in self.remembered:
            if not entry.blacklisted or entry.retries >= self.retry.max_retries:
                continue
            changed = self.changed_cells(entry, grid)
            if changed >= self.retry.changed_cells:
                why = f"{changed} cells around it changed"
            elif self.from_another_side(entry, robot_m):
                why = "the robot can try it from another side"
            else:
                continue
            entry.blacklisted, entry.failures, entry.retries = False, self.max_failures - 1, entry.retries + 1
            lifted.append((entry, why))
        return lifted

    @property
    def blacklisted_count(self) -> int:
        return sum(r.blacklisted for r in self.remembered)
