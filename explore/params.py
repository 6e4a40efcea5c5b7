"""Every setting of exploration, grouped by the part it belongs to."""

from __future__ import annotations

from dataclasses import dataclass, field

from explore.checks import require_non_negative, require_positive
from explore.courier import CourierParams
from explore.homing import HomeParams
from explore.recovery import RecoveryParams
from explore.selection import SelectionParams
from explore.watchdog import WatchdogParams
from planner.astar import AStarParams


@dataclass(frozen=True)
class ExplorationParams:
    """The parts' parameter groups, and what the state machine itself uses."""

    # Planning keeps the robot's centre 0.14 m from obstacle cell centres: its 0.1 m radius, half a cell (a
    # wall's face lies up to half a cell nearer than the centre of the cell that maps it) and 1.5 cm for
    # path following and localization errors.
    astar: AStarParams = field(default_factory=lambda: AStarParams(robot_radius_m=0.14))
    selection: SelectionParams = field(default_factory=SelectionParams)
    courier: CourierParams = field(default_factory=CourierParams)
    watchdog: WatchdogParams = field(default_factory=WatchdogParams)
    recovery: RecoveryParams = field(default_factory=RecoveryParams)
    home: HomeParams = field(default_factory=HomeParams)
    frontier_reached_m: float = 0.1       # a frontier goal counts as reached this close (the controller need not finish)
    stop_distance_m: float = 0.3          # a path turning unsafe nearer than this ahead stops the robot first
    tick_period_s: float = 0.05
    status_period_s: float = 1.0
    team_number: int = 0

    def __post_init__(self) -> None:
        require_positive(self, "frontier_reached_m", "tick_period_s", "status_period_s")
        require_non_negative(self, "stop_distance_m")
