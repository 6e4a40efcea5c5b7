"""The planner process: goals (PLANNER_GOAL), the SLAM map and pose in; A* paths out on CONTROLLER_PATH.

Behaviour:
- A goal (`planner_goal_t`) is planned from the latest SLAM pose on the latest SLAM map; until both have
  arrived it waits. A new goal replaces the old one.
- Every answer is a `robot_path_t` on CONTROLLER_PATH (pose 0 the robot's pose, SPEC section 1). No path
  (goal outside the map or not finite, unsafe or unreachable, map empty or too large, robot outside the
  map) is answered once with a path of length 1, the robot's pose, and the reason is logged.
- On each new map, the rest of the current path (from the robot's nearest point on it) is checked
  against the map; when it is no longer safe the planner re-plans from the robot's pose (and answers
  with a path of length 1 when there is now none, so the robot stops). A goal without a path is tried
  again on each new map, and answered when a path appears.
- Once the robot is within `goal_reached_m` of the path's end the goal is done: no more re-planning.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

from lcmtypes import occupancy_grid_t, planner_goal_t, pose_xyt_t, robot_path_t
from mbot import channels
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.messages import GridMessage, MessageError, goal_from_msg, grid_from_msg, path_to_msg, pose_from_msg
from mbot.runtime import Node, Subscription
from planner.astar import AStarParams, PlanResult, is_path_safe, plan_path
from planner.distance import DistanceGrid
from planner.paths import nearest_point_on_path


@dataclass(frozen=True)
class PlannerParams:
    """Parameters of the planner process."""

    astar: AStarParams = field(default_factory=AStarParams)
    goal_reached_m: float = 0.1   # the goal is done once the robot is this close to the path's end

    def __post_init__(self) -> None:
        if not (math.isfinite(self.goal_reached_m) and self.goal_reached_m >= 0):
            raise ValueError(f"goal_reached_m must be a finite number >= 0, got {self.goal_reached_m}")


class PlannerNode(Node):
    """Plans, publishes and keeps safe one path at a time (see the module docstring)."""

    name = "planner"

    def __init__(self, params: PlannerParams = PlannerParams()) -> None:
        super().__init__()
        self.params = params
        self.grid: OccupancyGrid | None = None
        self.pose: Pose | None = None
        self.goal: Pose | None = None          # the goal being pursued; None when none or reached
        self.path: list[Pose] | None = None    # the current path to it; None while there is none
        self.last_result: PlanResult | None = None
        self.plans = 0                         # searches run
        self._distances: DistanceGrid | None = None
        self._segment = 0                      # the path segment the robot is on
        self._answered = False                 # the current goal has had an answer on CONTROLLER_PATH

    def subscriptions(self) -> Iterable[Subscription]:
        return [Subscription(channels.SLAM_MAP, GridMessage, self.on_map),
                Subscription(channels.SLAM_POSE, pose_xyt_t, self.on_pose),
                # Goals are checked here, so that a NaN goal still gets its answer (a path of length 1).
                Subscription(channels.PLANNER_GOAL, planner_goal_t, self.on_goal, check_finite=False)]

    def start(self) -> None:
        a = self.params.astar
        self.log.info("planning %d-connected, robot radius %.2f m, obstacle cost within %.2f m; goals on %s",
                      a.connectivity, a.robot_radius_m, a.max_cost_distance_m, channels.PLANNER_GOAL)

    def stop(self) -> None:
        self.log.info("stopped after %d plans", self.plans)

    # --- inputs

    def on_goal(self, msg: planner_goal_t) -> None:
        goal = goal_from_msg(msg)
        self.goal, self.path, self._segment, self._answered = goal, None, 0, False
        if not (math.isfinite(goal.x) and math.isfinite(goal.y)):
            self.goal = None
            reason = f"goal ({goal.x}, {goal.y}) is not a finite position"
            self._publish_no_path(reason)
            raise MessageError(reason)
        if self.grid is None or self.pose is None:
            missing = " and ".join(name for name, value in (("map", self.grid), ("pose", self.pose)) if value is None)
            self.log.info("goal (%.2f, %.2f) received; waiting for the first SLAM %s", goal.x, goal.y, missing)
            return
        self._plan("new goal")

    def on_map(self, msg: occupancy_grid_t) -> None:
        self.grid = grid_from_msg(msg)  # a MessageError is counted by the runtime; the old map stays
        self._distances = None
        if self.goal is None or self.pose is None:
            return
        if self.path is None:
            self._plan("new map")
        elif not self._rest_of_path_safe():
            self._plan("the new map blocks the path")

    def on_pose(self, msg: pose_xyt_t) -> None:
        self.pose = pose_from_msg(msg)
        if self.goal is None:
            return
        if self.path is None:
            if not self._answered and self.grid is not None:
                self._plan("first pose")
            return
        self._segment = nearest_point_on_path(self.path, self.pose.x, self.pose.y, self._segment)[0]
        end = self.path[-1]
        if math.hypot(end.x - self.pose.x, end.y - self.pose.y) <= self.params.goal_reached_m:
            self.log.info("goal (%.2f, %.2f) reached", self.goal.x, self.goal.y)
            self.goal, self.path = None, None

    # --- planning

    def distances(self) -> DistanceGrid | None:
        """The current map's distance grid (built on first use), or None for a map the planner refuses."""
        grid = self.grid
        if grid is None or grid.width * grid.height == 0 or grid.width * grid.height > self.params.astar.max_map_cells:
            return None
        if self._distances is None:
            self._distances = DistanceGrid.from_grid(grid, self.params.astar.unknown_is_obstacle)
        return self._distances

    def _rest_of_path_safe(self) -> bool:
        """Whether the path ahead of the robot (from its nearest point on the path) is still safe."""
        distances = self.distances()
        if distances is None or self.path is None or self.pose is None:
            return False
        radius = self.params.astar.robot_radius_m
        k, x, y = nearest_point_on_path(self.path, self.pose.x, self.pose.y, self._segment)
        ahead = self.path[k + 1:]
        # From the robot's point on the path, unless that point is where the path leaves an inflated
        # obstacle (a start that had to be moved to safety): then from the next pose.
        if distances.distance_at(x, y) > radius:
            ahead = [Pose(x, y, 0.0)] + ahead
        return is_path_safe(ahead, distances, radius)

    def _plan(self, why: str) -> None:
        assert self.grid is not None and self.pose is not None and self.goal is not None
        start = Pose(self.pose.x, self.pose.y, self.pose.theta, self.now_us())
        result = plan_path(self.grid, start, self.goal, self.params.astar, self.distances())
        self.plans += 1
        self.last_result = result
        if result.found:
            self.path, self._segment = result.path, 0
            self.log.info("%s: path of %d poses, %.2f m to (%.2f, %.2f)", why, len(result.path), result.length_m,
                          self.goal.x, self.goal.y)
            self._send(result.path)
            return
        had_path = self.path is not None
        self.path = None
        if had_path or not self._answered:
            self._publish_no_path(result.reason)
        else:
            self.log.debug("%s: still no path: %s", why, result.reason)

    def _publish_no_path(self, reason: str) -> None:
        here = self.pose if self.pose is not None else Pose(0.0, 0.0, 0.0)
        self.warn_limited("no path", "no path: %s", reason)
        self._send([Pose(here.x, here.y, here.theta, self.now_us())])

    def _send(self, path: list[Pose]) -> None:
        self._answered = True
        msg: robot_path_t = path_to_msg(path, self.now_us())
        self.publish(channels.CONTROLLER_PATH, msg)
