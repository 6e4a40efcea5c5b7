"""Patrol: drive to one random reachable place of SLAM's map after another, for as long as it runs (goals on
PLANNER_GOAL for the planner; what keeps the robot busy in soaks and demos once the map is explored)."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from lcmtypes import controller_status_t, occupancy_grid_t, pose_xyt_t
from mbot import channels
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.messages import GridMessage, goal_to_msg, grid_from_msg, pose_from_msg
from mbot.runtime import Node, Subscription, Timer
from planner.astar import AStarParams, path_costs
from planner.distance import DistanceGrid


@dataclass(frozen=True)
class PatrolParams:
    """`min_leg_m`: goals at least this far from the robot; `clearance_m`: and this far from obstacles;
    `goal_timeout_s`: a goal not reached by then is given up for the next one; `no_path_s`: so is one whose
    controller has stood idle this long (the planner found no path); `pause_s`: the wait between."""

    astar: AStarParams = AStarParams(robot_radius_m=0.14)
    min_leg_m: float = 1.0
    clearance_m: float = 0.2
    reached_m: float = 0.15
    goal_timeout_s: float = 60.0
    no_path_s: float = 2.0
    pause_s: float = 1.0
    check_period_s: float = 0.5
    seed: int = 0


@dataclass
class PatrolStats:
    goals: int = 0
    reached: int = 0
    given_up: int = 0        # not reached in time, or the planner found no path (the controller stood idle)


class PatrolNode(Node):
    """Sends a goal, waits until the robot is there (or the goal times out or gets no path), pauses, repeats.
    Starts once `active` is set (e.g. when exploration has completed)."""

    name = "patrol"

    def __init__(self, params: PatrolParams = PatrolParams(), active: bool = True) -> None:
        super().__init__()
        self.params = params
        self.active = active
        self.stats = PatrolStats()
        self.goal: Pose | None = None
        self._rng = np.random.default_rng(params.seed)
        self._grid: OccupancyGrid | None = None
        self._pose: Pose | None = None
        self._goal_us = 0
        self._idle_since_us: int | None = None
        self._done_us: int | None = None

    def subscriptions(self) -> Iterable[Subscription]:
        return [Subscription(channels.SLAM_MAP, GridMessage, self.on_map),
                Subscription(channels.SLAM_POSE, pose_xyt_t, self.on_pose),
                Subscription(channels.CONTROLLER_STATUS, controller_status_t, self.on_status)]

    def timers(self) -> Iterable[Timer]:
        return (Timer(self.params.check_period_s, self.check),)

    def on_map(self, msg: occupancy_grid_t) -> None:
        self._grid = grid_from_msg(msg)

    def on_pose(self, msg: pose_xyt_t) -> None:
        self._pose = pose_from_msg(msg)

    def on_status(self, msg: controller_status_t) -> None:
        if msg.state == controller_status_t.STATE_IDLE:
            self._idle_since_us = self._idle_since_us or self.now_us()
        else:
            self._idle_since_us = None

    def check(self) -> None:
        now, p = self.now_us(), self.params
        if not self.active or self._grid is None or self._pose is None:
            return
        if self.goal is not None:
            there = self._pose.distance_to(self.goal) <= p.reached_m
            late = now - self._goal_us > p.goal_timeout_s * 1e6
            no_path_us = p.no_path_s * 1e6
            no_path = self._idle_since_us is not None and now - self._idle_since_us > no_path_us \
                and now - self._goal_us > no_path_us
            if not (there or late or no_path):
                return
            self.stats.reached += there
            self.stats.given_up += not there
            self.goal, self._done_us = None, now
        if self._done_us is not None and now - self._done_us < p.pause_s * 1e6:
            return
        goal = self.next_goal()
        if goal is not None:
            self.goal, self._goal_us, self._idle_since_us = goal, now, None
            self.stats.goals += 1
            self.publish(channels.PLANNER_GOAL, goal_to_msg(goal, now))

    def next_goal(self) -> Pose | None:
        """A random reachable cell at least `min_leg_m` from the robot and `clearance_m` from obstacles."""
        grid, pose, p = self._grid, self._pose, self.params
        assert grid is not None and pose is not None
        distances = DistanceGrid.from_grid(grid, p.astar.unknown_is_obstacle)
        costs = path_costs(grid, pose, p.astar, distances)
        rows, cols = np.nonzero(np.isfinite(costs) & (costs >= p.min_leg_m) & distances.safe_mask(p.clearance_m))
        if rows.size == 0:
            return None
        k = int(self._rng.integers(rows.size))
        x, y = grid.cell_center(int(cols[k]), int(rows[k]))
        return Pose(x, y, math.nan)
