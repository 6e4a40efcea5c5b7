"""The exploration state machine (seed II.C.2.a), without LCM: SLAM poses and maps, path acknowledgements and
the motion controller's "reached" in; paths, motor commands and status reports out (`take_commands`).

States (exploration_status_t): INITIALIZING until a SLAM pose and map are in (the first pose is home);
EXPLORING_MAP drives to frontier after frontier; RETURNING_HOME once no frontier is left to try; then
COMPLETED_EXPLORATION when no reachable frontier is left, INCOMPLETE_EXPLORATION when some were given up
(`given_up` names them; one that stayed when the robot reached its goal is out of reach, named but no bar to
completion), or FAILED_EXPLORATION with a logged reason. Every change of state is reported as
(old state, COMPLETE or FAILED) and then (new state, its status), as the course's exploration does.

The parts, each with its own parameters:
- `explore.selection.TargetSelector`: the frontiers, which is next (`explore.targets`), failures, give-ups
  and second chances. A new target is chosen on the first map after the last one was reached, or at once
  when the target frontier has vanished (explored on the way). A frontier fails when no path to it is
  found, when its goal was reached but it is still there, or when every recovery failed.
- `explore.courier.PathCourier`: every path out on CONTROLLER_PATH, again until MSG_CONFIRM acknowledges it.
- `explore.watchdog`: stale SLAM input, or the motion controller holding the robot on a fault of its own,
  stops the robot and waits (no recovery manoeuvre drives it blind); too long, and exploration fails.
- `explore.recovery`: no progress while following a path climbs the recovery ladder.
- `explore.homing.TripHome`: the way back. Home is reached when the motion controller reports the path to
  it done (or, when no controller status is heard, when the pose is within `home_tolerance_m`) and the pose
  is within `home_tolerance_m`.
On every new map, the rest of the path is checked (`explore.path_check`); when it turns unsafe the robot is
stopped first if the unsafe stretch is within `stop_distance_m`, and the path is re-planned.
"""

from __future__ import annotations

import logging

from explore.blacklist import FailureMemory
from explore.frontiers import Frontier
from explore.navigation import Goal
from explore.params import ExplorationParams
from explore.pursuit import Pursuit
from explore.selection import GivenUp
from explore.states import TERMINAL, Command, Drive, ExplorerStats, Report, SendPath, State, Status
from explore.watchdog import ControllerHold, StalenessWatchdog, Verdict
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid

__all__ = ["Drive", "ExplorationParams", "Explorer", "ExplorerStats", "Report", "SendPath", "State", "Status",
           "TERMINAL"]

log = logging.getLogger("mbot.explore")


class Explorer:
    """The state machine; call the `on_*` methods and `tick` with the time in microseconds, then publish
    `take_commands()`. It holds the inputs and their watchdogs; `pursuit` decides."""

    def __init__(self, params: ExplorationParams = ExplorationParams()) -> None:
        self.params = params
        self._commands: list[Command] = []
        self.pursuit = Pursuit(params, self._commands)
        self.watchdog = StalenessWatchdog(params.watchdog)
        self.hold = ControllerHold(params.watchdog.max_stale_s)
        self.localized: bool | None = None     # SLAM_STATUS's word; None until heard (SLAM without it)
        self._controller_heard = False

    # --- outputs and views

    def take_commands(self) -> list[Command]:
        commands = self._commands[:]
        self._commands.clear()
        return commands

    @property
    def state(self) -> State:
        return self.pursuit.state

    @property
    def status(self) -> Status:
        return self.pursuit.status

    @property
    def reason(self) -> str:
        """Why exploration failed ("" unless it did)."""
        return self.pursuit.reason

    @property
    def stats(self) -> ExplorerStats:
        return self.pursuit.stats

    @property
    def given_up(self) -> list[GivenUp]:
        """The frontiers given up when exploring ended."""
        return self.pursuit.given_up

    @property
    def active(self) -> bool:
        return self.pursuit.active

    @property
    def pose(self) -> Pose | None:
        return self.pursuit.pose

    @property
    def grid(self) -> OccupancyGrid | None:
        return self.pursuit.grid

    @property
    def home(self) -> Pose | None:
        return self.pursuit.trip.home

    @property
    def goal(self) -> Goal | None:
        return self.pursuit.nav.goal

    @property
    def frontiers(self) -> list[Frontier]:
        return self.pursuit.selector.frontiers

    @property
    def memory(self) -> FailureMemory:
        return self.pursuit.selector.memory

    # --- inputs

    def on_pose(self, pose: Pose, now_us: int) -> None:
        self.pursuit.pose = pose
        self.watchdog.pose_in(now_us)
        self.pursuit.trip.set_home(pose)
        self.pursuit.progress.on_pose(pose, now_us)
        if self.state == State.INITIALIZING:
            self._try_start(now_us)

    def on_map(self, grid: OccupancyGrid, now_us: int) -> None:
        self.pursuit.set_map(grid)
        self.watchdog.map_in(now_us)
        if self.state == State.INITIALIZING:
            self._try_start(now_us)
        elif self.active and not self.watchdog.stale and not self.pursuit.ladder.manoeuvring and not self.hold.held:
            self.pursuit.on_new_map(now_us)

    def on_confirm(self, creation_time: int, now_us: int) -> None:
        if self.pursuit.nav.courier.confirm(creation_time):
            self.pursuit.progress.no_earlier_than(now_us)

    def on_localization(self, localized: bool, now_us: int) -> None:
        """SLAM_STATUS: whether SLAM knows where the robot is on its map. Exploration waits while it does
        not (an unknown start, a kidnapping), and the localization driver moves the robot meanwhile."""
        self.localized = localized
        if self.state == State.INITIALIZING:
            self._try_start(now_us)

    def on_controller_status(self, path_utime: int, reached: bool, now_us: int, stopped: str = "") -> None:
        """The motion controller's CONTROLLER_STATUS: the path it follows (or last followed), whether it
        reports that path's goal reached, and, when it holds the robot on a fault, why (`stopped`)."""
        self._controller_heard = True
        following = self.pursuit.nav.following
        if stopped and following(path_utime) and self.active:
            self.hold.hold(stopped, now_us)
        elif self.hold.release():
            self.pursuit.progress.restart(self.pose, now_us)
            if self.active and self.grid is not None and not self.watchdog.stale:
                log.info("the motion controller no longer holds the robot")
                self.pursuit.on_new_map(now_us)  # the maps that came while it waited
        # again: the maps acted on just above may have given the robot a new path
        if reached and following(path_utime):
            self.pursuit.reached(now_us)

    def tick(self, now_us: int) -> None:
        if self.state == State.INITIALIZING:
            self.watchdog.report_waiting(now_us, [name for name, value in (
                ("SLAM_POSE", self.pose), ("SLAM_MAP", self.grid), ("localization", self.localized is not False))
                if not value])
        if not self.active or self._input_stale(now_us):
            return
        pursuit = self.pursuit
        pursuit.resend(now_us)
        if not self.active:
            return
        if pursuit.ladder.manoeuvring:
            pursuit.drive_manoeuvre(now_us)
            return
        goal = self.goal
        if goal is None or goal.path is None or self.pose is None:
            return
        if self.hold.held:
            if why := self.hold.expired(now_us):
                pursuit.fail(why, now_us)
            return
        near = self.pose.distance_to(goal.path[-1])
        if goal.frontier is not None and near <= self.params.frontier_reached_m:
            pursuit.reached(now_us)
        elif goal.frontier is None and not self._controller_heard and near <= self.params.home.home_tolerance_m:
            pursuit.reached(now_us)
        elif pursuit.nav.courier.confirmed and pursuit.progress.stuck(now_us):
            self.stats.no_progress += 1
            pursuit.recover(f"no progress for {self.params.recovery.progress_timeout_s:.0f} s", now_us)

    def _try_start(self, now_us: int) -> None:
        if self.pose is not None and self.grid is not None and self.localized is not False:
            self.pursuit.start(now_us)

    def _input_stale(self, now_us: int) -> bool:
        """Whether the watchdog holds the robot (stopping it when inputs just turned stale)."""
        verdict = self.watchdog.check(now_us, self.localized is False)
        if verdict == Verdict.RESUMED:
            self.pursuit.resume(now_us)
        elif verdict == Verdict.STOPPED:   # any manoeuvre ends, and the robot stops
            self.stats.stale_stops += 1
            if self.pursuit.ladder.cancel():
                self._commands.append(Drive(0.0, 0.0))
            self.pursuit.stop(now_us)
        elif verdict == Verdict.EXPIRED:
            self.pursuit.fail(self.watchdog.reason, now_us)
        elif verdict == Verdict.HELD:
            self.pursuit.resend(now_us)
        return verdict not in (Verdict.FRESH, Verdict.RESUMED)
