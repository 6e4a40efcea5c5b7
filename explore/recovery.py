"""The recovery ladder: no progress (the pose moving less than `progress_min_m` and turning less than
`progress_min_rad`) for `progress_timeout_s` while following a path climbs one rung each time: re-plan;
back off (`back_off_m`) and re-plan; rotate in place (a full turn, to refresh the scan and the filter) and
re-plan; then give up (the caller blacklists the target, or fails)."""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass

from explore.checks import require_non_negative, require_positive
from explore.manoeuvre import Manoeuvre, ManoeuvreRun, back_off, rotation
from mbot.geometry import Pose, wrap_angle
from mbot.motion.handover import Handover
from planner.distance import DistanceGrid


@dataclass(frozen=True)
class RecoveryParams:
    progress_timeout_s: float = 8.0
    progress_min_m: float = 0.05
    progress_min_rad: float = 0.3
    back_off_m: float = 0.15
    back_off_speed_mps: float = 0.1
    rotate_rate_radps: float = 1.0
    controller_quiet_s: float = Handover().controller_silent_after_s   # after the stop, before a manoeuvre
    manoeuvre_settle_s: float = 0.3

    def __post_init__(self) -> None:
        require_positive(self, "progress_timeout_s", "progress_min_m", "progress_min_rad", "back_off_m",
                         "back_off_speed_mps", "rotate_rate_radps")
        require_non_negative(self, "controller_quiet_s", "manoeuvre_settle_s")


class ProgressMonitor:
    """Whether the robot made progress within `progress_timeout_s`: moved or turned enough since `since_us`."""

    def __init__(self, params: RecoveryParams = RecoveryParams()) -> None:
        self.params = params
        self.ref: Pose | None = None
        self.since_us = 0

    def on_pose(self, pose: Pose, now_us: int) -> None:
        ref = self.ref
        if ref is None or (pose.distance_to(ref) >= self.params.progress_min_m
                           or abs(wrap_angle(pose.theta - ref.theta)) >= self.params.progress_min_rad):
            self.restart(pose, now_us)

    def restart(self, pose: Pose | None, now_us: int) -> None:
        """Count from now, from `pose` (a new path, a manoeuvre done)."""
        self.ref, self.since_us = pose, now_us

    def no_earlier_than(self, now_us: int) -> None:
        """Count from `now_us` at the earliest (the controller just took the path)."""
        self.since_us = max(self.since_us, now_us)

    def stuck(self, now_us: int) -> bool:
        return now_us - self.since_us > self.params.progress_timeout_s * 1e6


class Rung(enum.Enum):
    REPLAN = "re-plan"
    BACK_OFF = "back off"
    ROTATE = "rotate in place"
    GIVE_UP = "give up"


class RecoveryLadder:
    """`climb` once each time the robot is found stuck; `reset` when it is not (a new target, a goal reached).
    A manoeuvre climbed to is run by `start` and `drive`."""

    def __init__(self, params: RecoveryParams = RecoveryParams()) -> None:
        self.params = params
        self.level = 0
        self.run: ManoeuvreRun | None = None

    def reset(self) -> None:
        self.level = 0

    def climb(self, has_goal: bool, pose: Pose | None,
              distances: Callable[[], DistanceGrid] | None) -> tuple[Rung, Manoeuvre | None]:
        """The next rung, and its manoeuvre. Re-planning needs a goal and backing off a pose and a map
        (`distances`) with room behind or ahead; a rung that cannot be taken is stepped over."""
        p = self.params
        self.level += 1
        if self.level == 1:
            if has_goal:
                return Rung.REPLAN, None
            self.level += 1
        if self.level == 2:
            manoeuvre = back_off(pose, distances(), p.back_off_m, p.back_off_speed_mps) \
                if pose is not None and distances is not None else None
            if manoeuvre is not None:
                return Rung.BACK_OFF, manoeuvre
            self.level += 1
        if self.level == 3:
            return Rung.ROTATE, rotation(2 * math.pi, p.rotate_rate_radps)
        self.level = 0
        return Rung.GIVE_UP, None

    @property
    def manoeuvring(self) -> bool:
        return self.run is not None

    def start(self, manoeuvre: Manoeuvre, now_us: int) -> None:
        self.run = ManoeuvreRun(manoeuvre, now_us, self.params.controller_quiet_s, self.params.manoeuvre_settle_s)

    def cancel(self) -> bool:
        """Drop the manoeuvre under way; True when there was one."""
        running, self.run = self.run is not None, None
        return running

    def drive(self, now_us: int) -> tuple[tuple[float, float] | None, bool]:
        """(motor command (v m/s, w rad/s) to send now or None, whether the manoeuvre is over)."""
        run = self.run
        assert run is not None
        command = run.command(now_us)
        if run.finished(now_us):
            self.run = None
            return command, True
        return command, False
