"""What the robot drives to, and the exploration state: frontier after frontier, recovery when stuck, the
trip home, the end (see `explore.explorer` for the whole); driven by `Explorer`, which holds the inputs."""

from __future__ import annotations

import logging
from dataclasses import replace

from explore.courier import PathCourier
from explore.frontiers import Frontier
from explore.homing import HomeStep, TripHome
from explore.navigation import Goal, Navigator
from explore.params import ExplorationParams
from explore.recovery import ProgressMonitor, RecoveryLadder, Rung
from explore.selection import OUT_OF_REACH, GivenUp, TargetSelector
from explore.states import TERMINAL, Command, Drive, ExplorerStats, Report, State, Status
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from planner.astar import plan_path
from planner.distance import DistanceGrid, DistanceTracker

log = logging.getLogger("mbot.explore")

_STATUS_OF = {State.COMPLETED_EXPLORATION: Status.COMPLETE, State.FAILED_EXPLORATION: Status.FAILED,
              State.INCOMPLETE_EXPLORATION: Status.FAILED}


class Pursuit:
    """The state and the decisions; `pose` and `grid` are the latest SLAM pose and map (set by `Explorer`)."""

    def __init__(self, params: ExplorationParams, commands: list[Command]) -> None:
        self.params = params
        self.state, self.status = State.INITIALIZING, Status.IN_PROGRESS
        self.reason = ""                      # why exploration failed
        self.stats = ExplorerStats()
        self.commands = commands
        self.nav = Navigator(PathCourier(params.courier), commands, self.stats)
        self.selector = TargetSelector(params.selection)
        self.progress = ProgressMonitor(params.recovery)
        self.ladder = RecoveryLadder(params.recovery)
        self.trip = TripHome(params.home)
        self.given_up: list[GivenUp] = []     # frontiers given up when exploring ended
        self.pose: Pose | None = None
        self.grid: OccupancyGrid | None = None
        self.maps = 0                          # maps received
        self._distances: DistanceGrid | None = None
        self._distance_tracker = DistanceTracker(params.astar.unknown_is_obstacle)  # updated map to map
        self._visited: Frontier | None = None  # reached; judged on the next map

    @property
    def active(self) -> bool:
        return self.state in (State.EXPLORING_MAP, State.RETURNING_HOME)

    def set_map(self, grid: OccupancyGrid) -> None:
        self.grid, self._distances = grid, None
        self.maps += 1

    def distances(self) -> DistanceGrid:
        assert self.grid is not None
        if self._distances is None:
            self._distances = self._distance_tracker.grid_for(self.grid)
        return self._distances

    # --- state changes

    def enter(self, state: State, now_us: int) -> None:
        self.commands.append(Report(self.state, Status.FAILED if state == State.FAILED_EXPLORATION else Status.COMPLETE))
        self.state, self.status = state, _STATUS_OF.get(state, Status.IN_PROGRESS)
        self.commands.append(Report(self.state, self.status))
        log.info("state %s", state.name)
        if state in TERMINAL:
            self.nav.goal = None
            self.ladder.cancel()
            self.stop(now_us)

    def fail(self, reason: str, now_us: int) -> None:
        self.reason = reason
        log.error("exploration failed: %s", reason)
        self.enter(State.FAILED_EXPLORATION, now_us)

    def start(self, now_us: int) -> None:
        assert self.trip.home is not None
        home = self.trip.home
        log.info("home is (%.2f, %.2f, %.2f); exploring", home.x, home.y, home.theta)
        self.enter(State.EXPLORING_MAP, now_us)
        self.select(now_us)

    # --- paths out

    def stop(self, now_us: int) -> None:
        self.nav.stop(self.pose or self.trip.home or Pose(0.0, 0.0, 0.0), now_us)

    def _follow(self, goal: Goal, path: list[Pose], now_us: int) -> None:
        self.nav.follow(goal, path, now_us)
        self.progress.restart(self.pose, now_us)

    def resend(self, now_us: int) -> None:
        if failure := self.nav.resend(now_us):
            self.fail(failure, now_us)

    # --- maps

    def _survey(self) -> list[Frontier]:
        assert self.pose is not None and self.grid is not None
        return self.selector.survey(self.grid, self.pose, self.maps, self.params.astar, self.distances())

    def on_new_map(self, now_us: int) -> None:
        assert self.grid is not None
        if self.state == State.EXPLORING_MAP:
            self._survey()
            mpc = self.grid.meters_per_cell
            if self._visited is not None and self.selector.alive(self._visited, mpc):
                self.stats.frontier_failures += 1     # reached, and still there: out of reach from here
                self.selector.fail(self._visited, OUT_OF_REACH, self.grid, self.pose)
            self._visited = None
            goal = self.nav.goal
            if goal is None or (goal.frontier is not None and not self.selector.alive(goal.frontier, mpc)):
                self.stats.targets_vanished += goal is not None     # explored on the way
                self.select(now_us)
                return
        elif self.given_up and self._candidates():
            log.info("a frontier given up is worth another try: exploring again")
            self.given_up = []
            self.enter(State.EXPLORING_MAP, now_us)
            self.select(now_us)
            return
        elif self.nav.goal is None:
            self._plan_home(now_us)
            return
        if self.nav.goal is not None and self.nav.goal.path is not None:
            self._check_path(now_us)

    def _check_path(self, now_us: int) -> None:
        assert self.pose is not None
        unsafe_at = self.nav.unsafe_ahead_m(self.pose, self.distances(), self.params.astar.robot_radius_m)
        if unsafe_at is None:
            return
        self.stats.unsafe_paths += 1
        stopping = unsafe_at < self.params.stop_distance_m
        log.info("the new map makes the path unsafe %.2f m ahead: %sre-planning", unsafe_at,
                 "stopping, " if stopping else "")
        if stopping:
            self.stop(now_us)
        self._replan(now_us)

    # --- choosing and planning

    def _candidates(self) -> list[Frontier]:
        """The frontiers of the latest map worth trying from the pose (`TargetSelector.candidates`)."""
        assert self.pose is not None and self.grid is not None
        self._survey()
        candidates = self.selector.candidates(self.grid, (self.pose.x, self.pose.y))
        self.stats.retries = self.selector.retries
        return candidates

    def select(self, now_us: int) -> None:
        """Choose the next frontier and send the path to it; return home when none is left to try."""
        assert self.pose is not None and self.grid is not None
        self.nav.goal = None
        candidates = self._candidates()
        if not candidates:
            if self.selector.stranded:
                self.recover("the robot stands where no path can start", now_us)
                return
            self.given_up = self.selector.given_up(self.grid.meters_per_cell)
            log.info("no frontier left to try (%d without a reachable goal, %d given up): returning home",
                     sum(f.blacklisted for f in self.selector.frontiers), len(self.given_up))
            self.enter(State.RETURNING_HOME, now_us)
            self._plan_home(now_us)
            return
        choice = self.selector.choose(candidates, self.grid, self.distances(), replace(self.pose, utime=now_us),
                                      self.params.astar)
        self.stats.plans += len(choice.failed) + (choice.target is not None)
        self.stats.frontier_failures += len(choice.failed)
        target = choice.target
        if target is None:
            return  # the next map may open a way
        self.stats.targets_chosen += 1
        self.ladder.reset()
        self._follow(Goal(target.goal, target.frontier), target.plan.path, now_us)

    def _replan(self, now_us: int) -> None:
        """A new path to the current goal from where the robot is; when there is none, the frontier fails
        and another is chosen (returning home: tried again on the next maps)."""
        goal = self.nav.goal
        assert goal is not None and self.grid is not None
        if goal.frontier is None:
            self.nav.goal = None
            self._plan_home(now_us)
            return
        result = plan_path(self.grid, replace(self.pose, utime=now_us), goal.pose, self.params.astar, self.distances())
        self.stats.plans += 1
        if result.found:
            self._follow(goal, result.path, now_us)
            return
        self.stats.frontier_failures += 1
        self.selector.fail(goal.frontier, f"no path any more: {result.reason}", self.grid, self.pose)
        self.select(now_us)

    def _plan_home(self, now_us: int) -> None:
        assert self.grid is not None
        step, result = self.trip.plan(self.grid, replace(self.pose, utime=now_us), self.params.astar, self.distances())
        self.stats.plans += 1
        if step == HomeStep.FOLLOW:
            assert self.trip.home is not None
            self._follow(Goal(self.trip.home, None), result.path, now_us)
            return
        self.nav.goal = None
        if step == HomeStep.RECOVER:
            self.recover("the robot stands where no path can start", now_us)
        elif step == HomeStep.FAIL:
            self.fail(self.trip.reason, now_us)

    def reached(self, now_us: int) -> None:
        goal = self.nav.goal
        assert goal is not None and self.pose is not None
        self.ladder.reset()
        if goal.frontier is not None:
            self.stats.targets_reached += 1
            self._visited = goal.frontier
            self.nav.goal = None      # the next map tells whether the frontier was explored, and what is next
            return
        error = self.trip.error_m(self.pose)
        if self.trip.at_home(self.pose):
            log.info("home reached (%.3f m off)%s", error, f"; {len(self.given_up)} frontiers given up: " +
                     "; ".join(map(str, self.given_up)) if self.given_up else "")
            unexplored = [g for g in self.given_up if not g.out_of_reach]
            self.enter(State.INCOMPLETE_EXPLORATION if unexplored else State.COMPLETED_EXPLORATION, now_us)
        else:
            log.info("path home done but %.3f m off: planning again", error)
            self.nav.goal = None
            self._plan_home(now_us)

    # --- recovery

    def resume(self, now_us: int) -> None:
        """Plan again from where the robot is now, to the same goal (or choose one)."""
        if self.nav.goal is not None:
            self._replan(now_us)
        elif self.state == State.EXPLORING_MAP:
            self.select(now_us)
        else:
            self._plan_home(now_us)

    def recover(self, why: str, now_us: int) -> None:
        """The next rung of the recovery ladder, each time the robot is stuck again (`explore.recovery`)."""
        rung, manoeuvre = self.ladder.climb(self.nav.goal is not None, self.pose,
                                            self.distances if self.grid is not None else None)
        if rung == Rung.REPLAN:
            log.info("%s: re-planning", why)
            self.resume(now_us)
        elif manoeuvre is not None:
            if rung == Rung.BACK_OFF:
                self.stats.back_offs += 1
                log.info("%s: %s %.2f m", why, manoeuvre.name, self.params.recovery.back_off_m)
            else:
                self.stats.rotations += 1
                log.info("%s: rotating in place", why)
            self.stop(now_us)
            self.ladder.start(manoeuvre, now_us)
        elif self.nav.goal is None or self.nav.goal.frontier is None:
            where = " on the way home" if self.state == State.RETURNING_HOME else ""
            self.fail(f"{why}{where}, and every recovery failed", now_us)
        else:
            assert self.grid is not None
            self.stats.frontier_failures += 1
            self.selector.give_up(self.nav.goal.frontier, f"{why} after every recovery", self.grid, self.pose)
            self.stop(now_us)
            self.select(now_us)

    def drive_manoeuvre(self, now_us: int) -> None:
        command, finished = self.ladder.drive(now_us)
        if command is not None:
            self.commands.append(Drive(*command))
        if finished:
            self.progress.restart(self.pose, now_us)
            self.resume(now_us)
