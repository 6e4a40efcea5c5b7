"""Failures remembered by place: a frontier that keeps failing is blacklisted, whatever shape it has by then."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class Place:
    x_m: float
    y_m: float
    failures: int = 0
    blacklisted: bool = False


class FailureMemory:
    """Counts failures at places: a failure within `radius_m` of a known place adds to the nearest such
    place, else starts a new one; a place with `max_failures` failures is blacklisted, and so is every point
    within `radius_m` of it."""

    def __init__(self, radius_m: float, max_failures: int) -> None:
        if not (math.isfinite(radius_m) and radius_m >= 0 and max_failures >= 1):
            raise ValueError(f"need radius_m >= 0 and max_failures >= 1, got {radius_m}, {max_failures}")
        self.radius_m = radius_m
        self.max_failures = max_failures
        self.places: list[Place] = []

    def _nearest(self, x_m: float, y_m: float) -> Place | None:
        near = [(math.hypot(p.x_m - x_m, p.y_m - y_m), k) for k, p in enumerate(self.places)]
        near = [item for item in near if item[0] <= self.radius_m]
        return self.places[min(near)[1]] if near else None

    def fail(self, x_m: float, y_m: float) -> bool:
        """Count one failure at (x, y); True when the place is (now) blacklisted."""
        place = self._nearest(x_m, y_m)
        if place is None:
            place = Place(x_m, y_m)
            self.places.append(place)
        place.failures += 1
        place.blacklisted = place.blacklisted or place.failures >= self.max_failures
        return place.blacklisted

    def blacklist(self, x_m: float, y_m: float) -> None:
        """Blacklist (x, y) at once."""
        while not self.fail(x_m, y_m):
            pass

    def failures_at(self, x_m: float, y_m: float) -> int:
        place = self._nearest(x_m, y_m)
        return 0 if place is None else place.failures

    def is_blacklisted(self, x_m: float, y_m: float) -> bool:
        return any(p.blacklisted and math.hypot(p.x_m - x_m, p.y_m - y_m) <= self.radius_m for p in self.places)

    @property
    def blacklisted_count(self) -> int:
        return sum(p.blacklisted for p in self.places)
