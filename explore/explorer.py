"""The exploration state machine (seed II.C.2.a), without LCM: SLAM poses and maps, path acknowledgements and
the motion controller's "reached" in; paths, motor commands and status reports out (`take_commands`).

States (exploration_status_t): INITIALIZING until a SLAM pose and map are in (the first pose is home);
EXPLORING_MAP drives to frontier after frontier; RETURNING_HOME once no frontier is left; then
COMPLETED_EXPLORATION, or FAILED_EXPLORATION with a logged reason. Every change of state is reported as
(old state, COMPLETE or FAILED) and then (new state, its status), as the course's exploration does.

While exploring or returning:
- Target: the frontier with the cheapest A* path less a bonus for its size (`explore.targets`); frontiers
  without a reachable goal or blacklisted are skipped. A new target is chosen on the first map after the
  last one was reached, or at once when the target frontier has vanished (explored on the way). Frontiers
  are recognised from map to map by their cells (`explore.blacklist.FailureMemory`).
- Every path goes out on CONTROLLER_PATH and again every `confirm_timeout_s` until MSG_CONFIRM acknowledges
  it (its utime); after `max_sends` sends without one, exploration fails.
- On every new map, the rest of the path is checked (`planner.astar.is_path_safe`); when it turns unsafe
  the robot is stopped first if the unsafe stretch is within `stop_distance_m`, and the path is re-planned.
- A frontier fails when no path to it is found, when its goal was reached but the frontier is still there,
  or when every recovery failed; after `max_failures` failures it is blacklisted.
- No progress (the pose moving less than `progress_min_m` and turning less than `progress_min_rad`) for
  `progress_timeout_s` while following a path escalates: re-plan; back off (`back_off_m`) and re-plan;
  rotate in place (a full turn, to refresh the scan and the filter) and re-plan; then the target fails for
  good (blacklisted; returning home: exploration fails).
- A SLAM pose older than `pose_timeout_s` or a map older than `map_timeout_s` stops the robot (a path of
  one pose, which the motion controller takes as "stop"); fresh again, it re-plans. Stale for longer than
  `max_stale_s`: exploration fails.
- While the motion controller reports the current path stopped on a fault of its own input (stale or
  frozen odometry), exploration waits: no progress is expected and no recovery manoeuvre drives the robot
  blind. Held for longer than `max_stale_s`: exploration fails.
- Home is reached when the motion controller reports the path to it done (or, when no controller status
  is heard, when the pose is within `home_tolerance_m`) and the pose is within `home_tolerance_m`.
"""

from __future__ import annotations

import enum
import logging
import math
from dataclasses import dataclass, field

import numpy as np

from explore.blacklist import FailureMemory
from explore.frontiers import Frontier, FrontierParams, find_frontiers
from explore.manoeuvre import Manoeuvre, ManoeuvreRun, back_off, rotation
from explore.path_check import first_unsafe_m, path_ahead
from explore.targets import choose_target
from mbot.geometry import Pose, wrap_angle
from mbot.grid import OccupancyGrid
from mbot.runtime.ratelimit import LogLimiter
from planner.astar import AStarParams, PlanFailure, path_costs, plan_path, reachable_cells
from planner.distance import DistanceGrid, DistanceTracker

log = logging.getLogger("mbot.explore")


class State(enum.IntEnum):
    """exploration_status_t's STATE_ values."""

    INITIALIZING = 0
    EXPLORING_MAP = 1
    RETURNING_HOME = 2
    COMPLETED_EXPLORATION = 3
    FAILED_EXPLORATION = 4


class Status(enum.IntEnum):
    """exploration_status_t's STATUS_ values."""

    IN_PROGRESS = 0
    COMPLETE = 1
    FAILED = 2


TERMINAL = (State.COMPLETED_EXPLORATION, State.FAILED_EXPLORATION)


@dataclass(frozen=True)
class ExplorationParams:
    """Every setting of exploration (see the module docstring for what each does)."""

    frontiers: FrontierParams = field(default_factory=FrontierParams)
    # Planning keeps the robot's centre 0.14 m from obstacle cell centres: its 0.1 m radius, half a cell (a
    # wall's face lies up to half a cell nearer than the centre of the cell that maps it) and 1.5 cm for
    # path following and localization errors.
    astar: AStarParams = field(default_factory=lambda: AStarParams(robot_radius_m=0.14))
    size_weight: float = 0.5              # metres of path cost one metre of frontier span is worth
    same_frontier_cells: int = 2          # a frontier is the same one on a newer map when at least ...
    same_frontier_share: float = 0.5      # ... this share of its cells lies within that many cells of the old one's
    frontier_reached_m: float = 0.1       # a frontier goal counts as reached this close (the controller need not finish)
    confirm_timeout_s: float = 0.5
    max_sends: int = 20
    stop_distance_m: float = 0.3
    max_failures: int = 3
    progress_timeout_s: float = 8.0
    progress_min_m: float = 0.05
    progress_min_rad: float = 0.3
    back_off_m: float = 0.15
    back_off_speed_mps: float = 0.1
    rotate_rate_radps: float = 1.0
    controller_quiet_s: float = 0.6       # the motion controller sends zeros for 0.5 s after a stop
    manoeuvre_settle_s: float = 0.3
    pose_timeout_s: float = 1.0
    map_timeout_s: float = 3.0
    max_stale_s: float = 30.0
    max_unlocalized_s: float = 60.0       # SLAM lost on its map (a kidnapping) this long: exploration fails
    home_tolerance_m: float = 0.05
    max_home_failures: int = 10           # maps in a row without a path home before failing
    tick_period_s: float = 0.05
    waiting_report_s: float = 10.0        # while initializing, say what is missing this often
    status_period_s: float = 1.0
    team_number: int = 0

    def __post_init__(self) -> None:
        positive = ("frontier_reached_m", "confirm_timeout_s", "progress_timeout_s",
                    "progress_min_m", "progress_min_rad", "back_off_m", "back_off_speed_mps", "rotate_rate_radps",
                    "pose_timeout_s", "map_timeout_s", "max_stale_s", "max_unlocalized_s", "home_tolerance_m", "tick_period_s",
                    "waiting_report_s",
                    "status_period_s")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive finite number, got {value}")
        for name in ("size_weight", "stop_distance_m", "controller_quiet_s", "manoeuvre_settle_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value}")
        if min(self.max_sends, self.max_failures, self.max_home_failures) < 1:
            raise ValueError("max_sends, max_failures and max_home_failures must be at least 1")
        if self.same_frontier_cells < 0 or not 0 < self.same_frontier_share <= 1:
            raise ValueError("same_frontier_cells must be >= 0 and same_frontier_share in (0, 1]")


@dataclass(frozen=True)
class SendPath:
    """Publish `path` on CONTROLLER_PATH with this utime (a re-send keeps the utime)."""

    path: tuple[Pose, ...]
    utime: int


@dataclass(frozen=True)
class Drive:
    """Publish a motor command (m/s, rad/s)."""

    v_mps: float
    w_radps: float


@dataclass(frozen=True)
class Report:
    """Publish an exploration status."""

    state: State
    status: Status


Command = SendPath | Drive | Report


@dataclass
class ExplorerStats:
    paths_sent: int = 0
    resends: int = 0
    targets_chosen: int = 0
    targets_reached: int = 0
    targets_vanished: int = 0
    plans: int = 0
    unsafe_paths: int = 0
    stops: int = 0
    frontier_failures: int = 0
    no_progress: int = 0
    back_offs: int = 0
    rotations: int = 0
    stale_stops: int = 0


@dataclass
class _Goal:
    """Where the robot is driving: a frontier (or home when `frontier` is None), and the path to it."""

    pose: Pose
    frontier: Frontier | None
    path: list[Pose] | None = None
    path_utime: int = 0
    segment: int = 0


@dataclass
class _Outgoing:
    path: tuple[Pose, ...]
    utime: int
    sends: int
    last_send_us: int
    confirmed: bool = False


class Explorer:
    """The state machine; call the `on_*` methods and `tick` with the time in microseconds, then publish
    `take_commands()`."""

    def __init__(self, params: ExplorationParams = ExplorationParams()) -> None:
        self.params = params
        self.state = State.INITIALIZING
        self.status = Status.IN_PROGRESS
        self.reason = ""                      # why exploration failed
        self.stats = ExplorerStats()
        self.memory = FailureMemory(params.max_failures, params.same_frontier_cells, params.same_frontier_share)
        self.home: Pose | None = None
        self.pose: Pose | None = None
        self.grid: OccupancyGrid | None = None
        self.maps = 0                          # maps received
        self.frontiers: list[Frontier] = []   # the frontiers found last (`_frontiers_key`: for which map and pose)
        self._frontiers_key: tuple | None = None
        self._reachable = np.zeros((0, 0), bool)  # cells a path reaches from that pose on that map
        self.goal: _Goal | None = None
        self._commands: list[Command] = []
        self._pose_rx_us: int | None = None
        self._map_rx_us: int | None = None
        self._distances: DistanceGrid | None = None
        self._distance_tracker = DistanceTracker(params.astar.unknown_is_obstacle)  # updated map to map
        self._outgoing: _Outgoing | None = None
        self._last_utime = 0
        self._visited: Frontier | None = None  # reached; judged on the next map
        self._manoeuvre: ManoeuvreRun | None = None
        self._recovery_level = 0
        self._progress_ref: Pose | None = None
        self._progress_us = 0
        self._stale_since_us: int | None = None
        self._home_failures = 0
        self._controller_heard = False
        self._controller_stopped_us: int | None = None   # since when the controller holds the path on a fault
        self._controller_fault = ""
        self._waiting_since_us: int | None = None
        self._waiting_said_us = 0
        self.localized: bool | None = None     # SLAM_STATUS's word; None until heard (SLAM without it)
        self._log_limiter = LogLimiter()

    # --- outputs

    def take_commands(self) -> list[Command]:
        commands, self._commands = self._commands, []
        return commands

    @property
    def active(self) -> bool:
        return self.state in (State.EXPLORING_MAP, State.RETURNING_HOME)

    # --- inputs

    def on_pose(self, pose: Pose, now_us: int) -> None:
        self.pose = pose
        self._pose_rx_us = now_us
        if self.home is None:
            self.home = pose
        ref = self._progress_ref
        if ref is None or (pose.distance_to(ref) >= self.params.progress_min_m
                           or abs(wrap_angle(pose.theta - ref.theta)) >= self.params.progress_min_rad):
            self._progress_ref, self._progress_us = pose, now_us
        if self.state == State.INITIALIZING:
            self._try_start(now_us)

    def on_map(self, grid: OccupancyGrid, now_us: int) -> None:
        self.grid = grid
        self.maps += 1
        self._distances = None
        self._map_rx_us = now_us
        if self.state == State.INITIALIZING:
            self._try_start(now_us)
        elif self.active and self._stale_since_us is None and self._manoeuvre is None \
                and self._controller_stopped_us is None:
            self._on_new_map(now_us)

    def on_confirm(self, creation_time: int, now_us: int) -> None:
        out = self._outgoing
        if out is not None and creation_time == out.utime and not out.confirmed:
            out.confirmed = True
            self._progress_us = max(self._progress_us, now_us)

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
        current = self.goal is not None and self.goal.path is not None and path_utime == self.goal.path_utime
        if stopped and current and self.active:
            if self._controller_stopped_us is None:
                self._controller_stopped_us = now_us
                log.warning("the motion controller stopped the robot (%s): waiting", stopped)
            self._controller_fault = stopped
        elif self._controller_stopped_us is not None:
            self._controller_stopped_us = None
            self._progress_ref, self._progress_us = self.pose, now_us
            if self.active and self.grid is not None and self._stale_since_us is None:
                log.info("the motion controller no longer holds the robot")
                self._on_new_map(now_us)  # the maps that came while it waited
        # again: the maps acted on just above may have given the robot a new path
        if reached and self.goal is not None and self.goal.path is not None and path_utime == self.goal.path_utime:
            self._reached(now_us)

    def tick(self, now_us: int) -> None:
        if self.state == State.INITIALIZING:
            self._report_waiting(now_us)
        if not self.active:
            return
        if self._check_stale(now_us):
            return
        self._resend(now_us)
        if not self.active:
            return
        if self._manoeuvre is not None:
            self._drive_manoeuvre(now_us)
            return
        goal = self.goal
        if goal is None or goal.path is None or self.pose is None:
            return
        if self._controller_stopped_us is not None:
            if now_us - self._controller_stopped_us > self.params.max_stale_s * 1e6:
                self._fail(f"the motion controller held the robot for more than {self.params.max_stale_s:.0f} s "
                           f"({self._controller_fault})", now_us)
            return
        end = goal.path[-1]
        near = self.pose.distance_to(end)
        if goal.frontier is not None and near <= self.params.frontier_reached_m:
            self._reached(now_us)
        elif goal.frontier is None and not self._controller_heard and near <= self.params.home_tolerance_m:
            self._reached(now_us)
        elif self._outgoing is not None and self._outgoing.confirmed and \
                now_us - self._progress_us > self.params.progress_timeout_s * 1e6:
            self._no_progress(now_us)

    # --- state changes

    def _report(self, state: State, status: Status) -> None:
        self._commands.append(Report(state, status))

    def _enter(self, state: State, now_us: int) -> None:
        failing = state == State.FAILED_EXPLORATION
        self._report(self.state, Status.FAILED if failing else Status.COMPLETE)
        self.state = state
        self.status = {State.COMPLETED_EXPLORATION: Status.COMPLETE,
                       State.FAILED_EXPLORATION: Status.FAILED}.get(state, Status.IN_PROGRESS)
        self._report(self.state, self.status)
        log.info("state %s", state.name)
        if state in TERMINAL:
            self.goal = None
            self._manoeuvre = None
            self._stop(now_us)

    def _fail(self, reason: str, now_us: int) -> None:
        self.reason = reason
        log.error("exploration failed: %s", reason)
        self._enter(State.FAILED_EXPLORATION, now_us)

    def _report_waiting(self, now_us: int) -> None:
        """Say what is missing, every `waiting_report_s` while initializing."""
        if self._waiting_since_us is None:
            self._waiting_since_us = self._waiting_said_us = now_us
        elif now_us - self._waiting_said_us >= self.params.waiting_report_s * 1e6:
            self._waiting_said_us = now_us
            missing = " and ".join(name for name, value in (("SLAM_POSE", self.pose), ("SLAM_MAP", self.grid),
                                                            ("localization", self.localized is not False))
                                   if not value)
            log.warning("no %s after %.0f s: waiting", missing, (now_us - self._waiting_since_us) / 1e6)

    def _try_start(self, now_us: int) -> None:
        if self.pose is None or self.grid is None or self.localized is False:
            return
        assert self.home is not None
        log.info("home is (%.2f, %.2f, %.2f); exploring", self.home.x, self.home.y, self.home.theta)
        self._enter(State.EXPLORING_MAP, now_us)
        self._select(now_us)

    # --- paths out

    def _send(self, path: list[Pose], now_us: int) -> int:
        utime = max(now_us, self._last_utime + 1)
        self._last_utime = utime
        self._outgoing = _Outgoing(tuple(path), utime, 1, now_us)
        self._commands.append(SendPath(tuple(path), utime))
        self.stats.paths_sent += 1
        return utime

    def _resend(self, now_us: int) -> None:
        out = self._outgoing
        if out is None or out.confirmed or now_us - out.last_send_us < self.params.confirm_timeout_s * 1e6:
            return
        if out.sends >= self.params.max_sends:
            self._fail(f"the motion controller acknowledged none of {out.sends} sends of a path on CONTROLLER_PATH",
                       now_us)
            return
        out.sends += 1
        out.last_send_us = now_us
        self.stats.resends += 1
        self._commands.append(SendPath(out.path, out.utime))

    def _stop(self, now_us: int) -> None:
        """A path of one pose, the robot's: the motion controller stops."""
        here = self.pose or self.home or Pose(0.0, 0.0, 0.0)
        self._send([Pose(here.x, here.y, here.theta, now_us)], now_us)
        self.stats.stops += 1
        if self.goal is not None:
            self.goal.path = None

    def _follow(self, goal: _Goal, path: list[Pose], now_us: int) -> None:
        goal.path, goal.segment = path, 0
        goal.path_utime = self._send(path, now_us)
        self._progress_ref, self._progress_us = self.pose, now_us
        self.goal = goal

    # --- maps

    def distances(self) -> DistanceGrid:
        assert self.grid is not None
        if self._distances is None:
            self._distances = self._distance_tracker.grid_for(self.grid)
        return self._distances

    def _on_new_map(self, now_us: int) -> None:
        if self.state == State.EXPLORING_MAP:
            self._find_frontiers()
            if self._visited is not None:
                if self._alive(self._visited):
                    self._frontier_failed(self._visited, "its goal was reached but it is still there")
                self._visited = None
            goal = self.goal
            if goal is None:
                self._select(now_us)
                return
            if goal.frontier is not None and not self._alive(goal.frontier):
                self.stats.targets_vanished += 1
                log.debug("target frontier at (%.2f, %.2f) explored on the way", *goal.frontier.centroid_m)
                self._select(now_us)
                return
        elif self.goal is None:
            self._plan_home(now_us)
            return
        if self.goal is not None and self.goal.path is not None:
            self._check_path(now_us)

    def _find_frontiers(self) -> list[Frontier]:
        """The frontiers of the current map, with goals reachable from the current pose, and the path cost to
        every cell (found again only when the map or the pose changed)."""
        assert self.pose is not None and self.grid is not None
        key = (self.maps, self.pose.x, self.pose.y)
        if self._frontiers_key != key:
            self._reachable = reachable_cells(self.grid, self.pose, self.params.astar, self.distances())
            self.frontiers = find_frontiers(self.grid, self._reachable, self.params.frontiers)
            self._frontiers_key = key
        return self.frontiers

    def _alive(self, frontier: Frontier) -> bool:
        """Whether `frontier` (found on an earlier map) is still a frontier of the latest one."""
        assert self.grid is not None
        return any(self.memory.same(frontier, f.points_m, self.grid.meters_per_cell) >= self.params.same_frontier_share
                   for f in self.frontiers)

    def _check_path(self, now_us: int) -> None:
        goal, pose = self.goal, self.pose
        assert goal is not None and goal.path is not None and pose is not None
        goal.segment, ahead = path_ahead(goal.path, pose.x, pose.y, goal.segment)
        distances = self.distances()
        radius = self.params.astar.robot_radius_m
        if distances.distance_at(ahead[0].x, ahead[0].y) <= radius:
            ahead = ahead[1:]  # the robot is off the safe space already: judge the way out from the next pose
        unsafe_at = first_unsafe_m(ahead, distances, radius)
        if unsafe_at is None:
            return
        self.stats.unsafe_paths += 1
        log.info("the new map makes the path unsafe %.2f m ahead: %sre-planning", unsafe_at,
                 "stopping, " if unsafe_at < self.params.stop_distance_m else "")
        if unsafe_at < self.params.stop_distance_m:
            self._stop(now_us)
        self._replan(now_us)

    # --- choosing and planning

    def _select(self, now_us: int) -> None:
        """Choose the next frontier and send the path to it; return home when none is left."""
        assert self.pose is not None and self.grid is not None
        self.goal = None
        self._find_frontiers()
        mpc = self.grid.meters_per_cell
        candidates = [f for f in self.frontiers if not f.blacklisted and not self.memory.is_blacklisted(f, mpc)]
        if not candidates:
            if not self._reachable.any():
                self._recover("the robot stands where no path can start", now_us)
                return
            log.info("no frontier left (%d without a reachable goal, %d places blacklisted): returning home",
                     sum(f.blacklisted for f in self.frontiers), self.memory.blacklisted_count)
            self._enter(State.RETURNING_HOME, now_us)
            self._plan_home(now_us)
            return
        start = self._start_pose(now_us)
        costs = path_costs(self.grid, self.pose, self.params.astar, self.distances())  # one search, for the choice
        choice = choose_target(candidates, costs, self.grid, self.distances(), start, self.params.astar,
                               self.params.size_weight)
        self.stats.plans += len(choice.failed) + (choice.target is not None)
        for frontier, result in choice.failed:
            self._frontier_failed(frontier, f"no path: {result.reason}")
        target = choice.target
        if target is None:
            return  # the next map may open a way
        self.stats.targets_chosen += 1
        self._recovery_level = 0
        log.debug("frontier at (%.2f, %.2f), %.2f m wide: path of %.2f m (cost %.2f)", *target.frontier.centroid_m,
                 target.frontier.span_m, target.plan.length_m, target.plan.cost_m)
        self._follow(_Goal(target.goal, target.frontier), target.plan.path, now_us)

    def _start_pose(self, now_us: int) -> Pose:
        assert self.pose is not None
        return Pose(self.pose.x, self.pose.y, self.pose.theta, now_us)

    def _replan(self, now_us: int) -> None:
        """A new path to the current goal from where the robot is; when there is none, the frontier fails
        and another is chosen (returning home: tried again on the next maps)."""
        goal = self.goal
        assert goal is not None and self.grid is not None
        if goal.frontier is None:
            self.goal = None
            self._plan_home(now_us)
            return
        result = plan_path(self.grid, self._start_pose(now_us), goal.pose, self.params.astar, self.distances())
        self.stats.plans += 1
        if result.found:
            self._follow(goal, result.path, now_us)
            return
        self._frontier_failed(goal.frontier, f"no path any more: {result.reason}")
        self._select(now_us)

    def _plan_home(self, now_us: int) -> None:
        assert self.home is not None and self.grid is not None
        result = plan_path(self.grid, self._start_pose(now_us), self.home, self.params.astar, self.distances())
        self.stats.plans += 1
        if result.found:
            self._home_failures = 0
            log.info("path home: %.2f m", result.length_m)
            self._follow(_Goal(self.home, None), result.path, now_us)
            return
        self.goal = None
        if result.failure == PlanFailure.START_UNSAFE:
            self._recover("the robot stands where no path can start", now_us)
            return
        self._home_failures += 1
        log.warning("no path home yet (%d): %s", self._home_failures, result.reason)
        if self._home_failures >= self.params.max_home_failures:
            self._fail(f"no safe path home: {result.reason}", now_us)

    def _frontier_failed(self, frontier: Frontier, why: str) -> None:
        self.stats.frontier_failures += 1
        assert self.grid is not None
        mpc = self.grid.meters_per_cell
        blacklisted = self.memory.fail(frontier, mpc)
        log.info("frontier at (%.2f, %.2f) failed (%d): %s%s", *frontier.centroid_m, self.memory.failures_of(frontier, mpc), why,
                 "; blacklisted" if blacklisted else "")

    def _reached(self, now_us: int) -> None:
        goal = self.goal
        assert goal is not None and self.pose is not None
        self._recovery_level = 0
        if goal.frontier is not None:
            self.stats.targets_reached += 1
            self._visited = goal.frontier
            self.goal = None      # the next map tells whether the frontier was explored, and what is next
            return
        error = self.pose.distance_to(goal.pose)
        if error <= self.params.home_tolerance_m:
            log.info("home reached (%.3f m off)", error)
            self._enter(State.COMPLETED_EXPLORATION, now_us)
        else:
            log.info("path home done but %.3f m off: planning again", error)
            self.goal = None
            self._plan_home(now_us)

    # --- stale input, progress and recovery

    def _check_stale(self, now_us: int) -> bool:
        p = self.params
        assert self._pose_rx_us is not None and self._map_rx_us is not None
        pose_age = (now_us - self._pose_rx_us) / 1e6
        map_age = (now_us - self._map_rx_us) / 1e6
        lost = self.localized is False
        if pose_age <= p.pose_timeout_s and map_age <= p.map_timeout_s and not lost:
            if self._stale_since_us is not None:
                self._stale_since_us = None
                if self._log_limiter.allow("resumed", now_us):
                    log.info("SLAM pose and map fresh and localized again: re-planning")
                self._resume(now_us)
            return False
        limit_s = p.max_unlocalized_s if lost else p.max_stale_s
        if self._stale_since_us is None:
            self._stale_since_us = now_us
            self.stats.stale_stops += 1
            # SLAM_STATUS or a lossy link can flap at any rate: one line every few seconds at most
            if self._log_limiter.allow("stopped", now_us):
                held = self._log_limiter.held_back("stopped")
                again = f" ({held} more stops since the last line)" if held else ""
                if lost:
                    log.warning("SLAM is not localized: robot stopped until it is%s", again)
                else:
                    what = "pose" if pose_age > p.pose_timeout_s else "map"
                    log.warning("SLAM %s stale (%.1f s old): robot stopped%s", what, max(pose_age, map_age), again)
            if self._manoeuvre is not None:
                self._manoeuvre = None
                self._commands.append(Drive(0.0, 0.0))
            self._stop(now_us)
        elif now_us - self._stale_since_us > limit_s * 1e6:
            self._fail(f"SLAM not localized for more than {limit_s:.0f} s" if lost else
                       f"SLAM pose or map stale for more than {limit_s:.0f} s", now_us)
        else:
            self._resend(now_us)
        return True

    def _resume(self, now_us: int) -> None:
        """Plan again from where the robot is now, to the same goal (or choose one)."""
        if self.goal is None:
            if self.state == State.EXPLORING_MAP:
                self._select(now_us)
            else:
                self._plan_home(now_us)
        else:
            self._replan(now_us)

    def _no_progress(self, now_us: int) -> None:
        self.stats.no_progress += 1
        self._recover(f"no progress for {self.params.progress_timeout_s:.0f} s", now_us)

    def _recover(self, why: str, now_us: int) -> None:
        """The next step of recovery, each time the robot is stuck again: re-plan; back off and re-plan; rotate
        in place and re-plan; give up (the frontier is blacklisted; without one, exploration fails)."""
        p = self.params
        self._recovery_level += 1
        if self._recovery_level == 1:
            if self.goal is not None:
                log.info("%s: re-planning", why)
                self._resume(now_us)
                return
            self._recovery_level += 1
        if self._recovery_level == 2:
            manoeuvre = back_off(self.pose, self.distances(), p.back_off_m, p.back_off_speed_mps) \
                if self.pose is not None and self.grid is not None else None
            if manoeuvre is not None:
                self.stats.back_offs += 1
                log.info("%s: %s %.2f m", why, manoeuvre.name, p.back_off_m)
                self._start_manoeuvre(manoeuvre, now_us)
                return
            self._recovery_level += 1
        if self._recovery_level == 3:
            self.stats.rotations += 1
            log.info("%s: rotating in place", why)
            self._start_manoeuvre(rotation(2 * math.pi, p.rotate_rate_radps), now_us)
            return
        goal = self.goal
        self._recovery_level = 0
        if goal is None or goal.frontier is None:
            where = " on the way home" if self.state == State.RETURNING_HOME else ""
            self._fail(f"{why}{where}, and every recovery failed", now_us)
            return
        assert self.grid is not None
        self.memory.blacklist(goal.frontier, self.grid.meters_per_cell)
        self.stats.frontier_failures += 1
        log.info("%s after every recovery: frontier at (%.2f, %.2f) blacklisted", why, *goal.frontier.centroid_m)
        self._stop(now_us)
        self._select(now_us)

    def _start_manoeuvre(self, manoeuvre: Manoeuvre, now_us: int) -> None:
        self._stop(now_us)
        p = self.params
        self._manoeuvre = ManoeuvreRun(manoeuvre, now_us, p.controller_quiet_s, p.manoeuvre_settle_s)

    def _drive_manoeuvre(self, now_us: int) -> None:
        run = self._manoeuvre
        assert run is not None
        command = run.command(now_us)
        if command is not None:
            self._commands.append(Drive(*command))
        if run.finished(now_us):
            self._manoeuvre = None
            self._progress_ref, self._progress_us = self.pose, now_us
            self._resume(now_us)
