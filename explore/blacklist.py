"""Failures remembered per frontier, recognised by its cells from map to map: a frontier that keeps failing
is blacklisted."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from explore.frontiers import Frontier, shared_fraction


@dataclass
class Remembered:
    points_m: np.ndarray      # the cell centres of the frontier when it last failed
    failures: int = 0
    blacklisted: bool = False


class FailureMemory:
    """Two frontiers are the same when at least `share` of the newer one's cells lie within `reach_cells` cells
    of the older one's (`shared_fraction`). A failure adds to the remembered frontier it is the same as
    (the best match), else starts a new one; one with `max_failures` failures is blacklisted, and so is every
    frontier that is the same as a blacklisted one."""

    def __init__(self, max_failures: int, reach_cells: int = 2, share: float = 0.5) -> None:
        if max_failures < 1 or reach_cells < 0 or not 0 < share <= 1:
            raise ValueError(f"need max_failures >= 1, reach_cells >= 0, 0 < share <= 1; got {max_failures}, "
                             f"{reach_cells}, {share}")
        self.max_failures = max_failures
        self.reach_cells = reach_cells
        self.share = share
        self.remembered: list[Remembered] = []

    def same(self, frontier: Frontier, points_m: np.ndarray, cell_m: float) -> float:
        """How much of `frontier` lies on `points_m` (0 to 1)."""
        return shared_fraction(frontier.points_m, points_m, cell_m, self.reach_cells)

    def _match(self, frontier: Frontier, cell_m: float) -> Remembered | None:
        scored = [(self.same(frontier, r.points_m, cell_m), k) for k, r in enumerate(self.remembered)]
        best = max(scored, default=(0.0, -1))
        return self.remembered[best[1]] if best[0] >= self.share else None

    def fail(self, frontier: Frontier, cell_m: float) -> bool:
        """Count one failure of `frontier` (cells of side `cell_m`); True when it is (now) blacklisted."""
        entry = self._match(frontier, cell_m)
        if entry is None:
            entry = Remembered(frontier.points_m)
            self.remembered.append(entry)
        entry.points_m = frontier.points_m
        entry.failures += 1
        entry.blacklisted = entry.blacklisted or entry.failures >= self.max_failures
        return entry.blacklisted

    def blacklist(self, frontier: Frontier, cell_m: float) -> None:
        """Blacklist `frontier` at once."""
        while not self.fail(frontier, cell_m):
            pass

    def failures_of(self, frontier: Frontier, cell_m: float) -> int:
        entry = self._match(frontier, cell_m)
        return 0 if entry is None else entry.failures

    def is_blacklisted(self, frontier: Frontier, cell_m: float) -> bool:
        return any(r.blacklisted and self.same(frontier, r.points_m, cell_m) >= self.share for r in self.remembered)

    @property
    def blacklisted_count(self) -> int:
        return sum(r.blacklisted for r in self.remembered)
