"""What SLAM says about its own localization (published on SLAM_STATUS): mode, localized flag, particle spread."""

from __future__ import annotations

from dataclasses import dataclass

MAPPING = "mapping"     # SLAM builds its own map (full SLAM, mapping-only, action-only): always localized
TRACKING = "tracking"   # localization on a given map, converged
GLOBAL = "global"       # particles spread over the given map: not localized (yet, or again after a kidnapping)
MODES = (MAPPING, TRACKING, GLOBAL)


@dataclass(frozen=True)
class SlamStatus:
    """SLAM's localization state at `utime` (microseconds).

    The spreads are those of the weighted particle set: rms distance of the particles from their mean
    (metres) and circular standard deviation of their headings (radians). `fit_short` and `fit_long` are
    short- and long-term averages of the scan's log-likelihood per beam while tracking (0 before the first
    filter update, both the latest fit while global); a kidnapping shows as `fit_short` falling well below
    `fit_long`. `recoveries` counts the kidnappings
    detected (particles spread over the map again) since start.
    """

    utime: int
    mode: str
    localized: bool
    position_spread_m: float = 0.0
    heading_spread_rad: float = 0.0
    num_particles: int = 0
    fit_short: float = 0.0
    fit_long: float = 0.0
    recoveries: int = 0
    scans_processed: int = 0
    scans_dropped: int = 0
    main_drop_reason: str = ""
    loop_closures: int = 0

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"SLAM status mode must be one of {', '.join(MODES)}, got '{self.mode}'")
