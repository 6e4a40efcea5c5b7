"""The staleness watchdog: a SLAM pose older than `pose_timeout_s`, a map older than `map_timeout_s` or SLAM
lost on its map stops the robot until all is fresh again; stale for longer than `max_stale_s` (lost: longer
than `max_unlocalized_s`) ends exploration. The same patience holds while the motion controller holds the
robot on a fault of its own input (`ControllerHold`). Before exploration starts it says what is missing."""

from __future__ import annotations

import enum
import logging
from dataclasses import dataclass

from explore.checks import require_positive
from mbot.ratelimit import LogLimiter

log = logging.getLogger("mbot.explore")


@dataclass(frozen=True)
class WatchdogParams:
    pose_timeout_s: float = 1.0
    map_timeout_s: float = 3.0
    max_stale_s: float = 30.0
    max_unlocalized_s: float = 60.0       # SLAM lost on its map (a kidnapping) this long: exploration fails
    waiting_report_s: float = 10.0        # while initializing, say what is missing this often

    def __post_init__(self) -> None:
        require_positive(self, "pose_timeout_s", "map_timeout_s", "max_stale_s", "max_unlocalized_s",
                         "waiting_report_s")


class Verdict(enum.Enum):
    FRESH = "fresh"          # inputs fresh, as they were
    RESUMED = "resumed"      # fresh again after a stop: plan again from where the robot is
    STOPPED = "stopped"      # just turned stale: stop the robot
    HELD = "held"            # still stale: keep still
    EXPIRED = "expired"      # stale too long: exploration fails (`reason`)


class StalenessWatchdog:
    """Call `pose_in` and `map_in` as they arrive and `check` on every tick."""

    def __init__(self, params: WatchdogParams = WatchdogParams()) -> None:
        self.params = params
        self.reason = ""
        self.pose_rx_us: int | None = None
        self.map_rx_us: int | None = None
        self.stale_since_us: int | None = None
        self._log_limiter = LogLimiter()
        self._waiting_since_us: int | None = None
        self._waiting_said_us = 0

    @property
    def stale(self) -> bool:
        return self.stale_since_us is not None

    def pose_in(self, now_us: int) -> None:
        self.pose_rx_us = now_us

    def map_in(self, now_us: int) -> None:
        self.map_rx_us = now_us

    def check(self, now_us: int, lost: bool) -> Verdict:
        """The verdict on the inputs at `now_us` (`lost`: SLAM says it is not localized)."""
        p = self.params
        assert self.pose_rx_us is not None and self.map_rx_us is not None
        pose_age = (now_us - self.pose_rx_us) / 1e6
        map_age = (now_us - self.map_rx_us) / 1e6
        if pose_age <= p.pose_timeout_s and map_age <= p.map_timeout_s and not lost:
            if self.stale_since_us is None:
                return Verdict.FRESH
            self.stale_since_us = None
            if self._log_limiter.allow("resumed", now_us):
                log.info("SLAM pose and map fresh and localized again: re-planning")
            return Verdict.RESUMED
        limit_s = p.max_unlocalized_s if lost else p.max_stale_s
        if self.stale_since_us is None:
            self.stale_since_us = now_us
            # SLAM_STATUS or a lossy link can flap at any rate: one line every few seconds at most
            if self._log_limiter.allow("stopped", now_us):
                held = self._log_limiter.held_back("stopped")
                again = f" ({held} more stops since the last line)" if held else ""
                if lost:
                    log.warning("SLAM is not localized: robot stopped until it is%s", again)
                else:
                    what = "pose" if pose_age > p.pose_timeout_s else "map"
                    log.warning("SLAM %s stale (%.1f s old): robot stopped%s", what, max(pose_age, map_age), again)
            return Verdict.STOPPED
        if now_us - self.stale_since_us > limit_s * 1e6:
            self.reason = (f"SLAM not localized for more than {limit_s:.0f} s" if lost else
                           f"SLAM pose or map stale for more than {limit_s:.0f} s")
            return Verdict.EXPIRED
        return Verdict.HELD

    def report_waiting(self, now_us: int, missing: list[str]) -> None:
        """Before exploration starts: say what is `missing`, every `waiting_report_s`."""
        if self._waiting_since_us is None:
            self._waiting_since_us = self._waiting_said_us = now_us
        elif now_us - self._waiting_said_us >= self.params.waiting_report_s * 1e6:
            self._waiting_said_us = now_us
            log.warning("no %s after %.0f s: waiting", " and ".join(missing), (now_us - self._waiting_since_us) / 1e6)


class ControllerHold:
    """The motion controller stopped the robot on a fault of its own input (stale or frozen odometry):
    exploration waits, for at most `max_s`."""

    def __init__(self, max_s: float) -> None:
        self.max_s = max_s
        self.since_us: int | None = None
        self.fault = ""

    @property
    def held(self) -> bool:
        return self.since_us is not None

    def hold(self, fault: str, now_us: int) -> None:
        if self.since_us is None:
            self.since_us = now_us
            log.warning("the motion controller stopped the robot (%s): waiting", fault)
        self.fault = fault

    def release(self) -> bool:
        """End the hold; True when there was one."""
        held, self.since_us = self.since_us is not None, None
        return held

    def expired(self, now_us: int) -> str:
        """Why exploration fails now ("" while the hold has not lasted too long)."""
        if self.since_us is None or now_us - self.since_us <= self.max_s * 1e6:
            return ""
        return f"the motion controller held the robot for more than {self.max_s:.0f} s ({self.fault})"
