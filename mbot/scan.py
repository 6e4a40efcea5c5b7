"""A lidar scan as plain arrays, the form every algorithm takes (SPEC section 3 for angles and times)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MIN_VALID_RANGE_M = 0.15
# utimes are microseconds since 1970; beyond 2**62 (the year 148,000) sums of times and offsets could
# overflow the int64 fields they are published in.
MAX_UTIME_US = 2**62
RPLIDAR_MAX_RANGE_M = 12.0     # the RPLidar A1's maximum range
MAX_RANGE_TOLERANCE_M = 0.01   # a reading this close to a lidar's maximum range is a no-return


@dataclass(frozen=True)
class LidarScan:
    """One rotation of the lidar.

    `thetas_rad` grow clockwise seen from above (RPLidar convention): the world direction of beam i is
    `pose.theta - thetas_rad[i]`. `times_us[i]` is when beam i was measured.
    """

    utime: int
    ranges_m: np.ndarray      # float32 (n,)
    thetas_rad: np.ndarray    # float32 (n,)
    times_us: np.ndarray      # int64 (n,)
    intensities: np.ndarray   # float32 (n,)

    def __len__(self) -> int:
        return int(self.ranges_m.shape[0])

    def valid_mask(self, min_range_m: float = MIN_VALID_RANGE_M, max_range_m: float = np.inf) -> np.ndarray:
        """Beams with a finite range in (min_range_m, max_range_m] and a finite angle."""
        r = self.ranges_m
        with np.errstate(invalid="ignore"):
            return np.isfinite(r) & (r > min_range_m) & (r <= max_range_m) & np.isfinite(self.thetas_rad)

    def returns_mask(self, min_range_m: float = MIN_VALID_RANGE_M, max_range_m: float = RPLIDAR_MAX_RANGE_M,
                     tolerance_m: float = MAX_RANGE_TOLERANCE_M) -> np.ndarray:
        """Beams that hit something: valid, and short of the lidar's maximum range by more than `tolerance_m`
        (a lidar that sees nothing may report its maximum: the course simulator reads 8.0 m)."""
        return self.valid_mask(min_range_m, max_range_m) & (self.ranges_m < max_range_m - tolerance_m)
