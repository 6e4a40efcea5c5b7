"""The viewer's node: feeds the viewer state from the stack's channels and publishes teleop and goal requests."""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from lcmtypes import (exploration_status_t, lidar_t, occupancy_grid_t, odometry_t, particles_t, pose_xyt_t,
                      robot_path_t, slam_status_t)
from mbot import channels
from mbot.geometry import Pose
from mbot.messages import (GridMessage, exploration_status_names, grid_from_msg, motor_command_to_msg,
                           particles_from_msg, path_from_msg, goal_to_msg, pose_from_msg, scan_from_msg, slam_status_from_msg)
from mbot.runtime import Node, Subscription, Timer
from botgui.state import ViewerState
from botgui.teleop import Teleop


class ViewerNode(Node):
    """Subscribes to everything the viewer draws; drives the robot from the keyboard and asks for paths."""

    name = "botgui"

    def __init__(self, state: ViewerState, teleop: Teleop | None = None) -> None:
        super().__init__()
        self.state = state
        self.teleop = teleop or Teleop()
        self.nonfinite_particles = 0  # particles dropped for a NaN or infinite pose

    def subscriptions(self) -> Iterable[Subscription]:
        return [
            Subscription(channels.SLAM_MAP, GridMessage, self._on_map),
            Subscription(channels.SLAM_POSE, pose_xyt_t, self._pose_handler(channels.SLAM_POSE)),
            Subscription(channels.ODOMETRY, odometry_t, self._pose_handler(channels.ODOMETRY)),
            Subscription(channels.TRUE_POSE, pose_xyt_t, self._pose_handler(channels.TRUE_POSE)),
            Subscription(channels.LIDAR, lidar_t, self._on_lidar),
            # checked here, particle by particle: one bad particle is dropped, not the whole set
            Subscription(channels.SLAM_PARTICLES, particles_t, self._on_particles, check_finite=False),
            Subscription(channels.CONTROLLER_PATH, robot_path_t, self._on_path),
            Subscription(channels.EXPLORATION_STATUS, exploration_status_t, self._on_exploration),
            Subscription(channels.SLAM_STATUS, slam_status_t, self._on_slam_status),
        ]

    def timers(self) -> Iterable[Timer]:
        return [Timer(self.teleop.params.repeat_period_s, self._repeat_teleop)]

    def stop(self) -> None:
        if self.teleop.active:  # never leave the robot driving when the viewer goes away
            self.drive("stop")

    # --- requests from the user ---

    def drive(self, action: str) -> tuple[float, float]:
        """Apply a teleop action ('faster', 'slower', 'left', 'right', 'stop') and send the command now."""
        self.teleop.apply(action)
        command = self.teleop.command()
        self.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(*command, self.now_us()))
        return command

    def request_goal(self, x_m: float, y_m: float) -> Pose:
        """Ask the planner for a path to (x, y); the goal heading points along the line from
        the robot's current pose to the goal."""
        here = self.state.ray_pose()
        theta = 0.0 if here is None or (here.x, here.y) == (x_m, y_m) else math.atan2(y_m - here.y, x_m - here.x)
        now = self.now_us()
        goal = Pose(float(x_m), float(y_m), theta, now)
        self.publish(channels.PLANNER_GOAL, goal_to_msg(goal, now))
        self.state.set_goal(goal)
        return goal

    # --- handlers ---

    def _repeat_teleop(self) -> None:
        if self.teleop.active:
            self.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(*self.teleop.command(), self.now_us()))

    def _on_map(self, msg: occupancy_grid_t) -> None:
        self.state.set_map(grid_from_msg(msg))
        self.state.heard(channels.SLAM_MAP, self.now_us())

    def _pose_handler(self, channel: str):
        def on_pose(msg) -> None:
            self.state.set_pose(channel, pose_from_msg(msg))
            self.state.heard(channel, self.now_us())
        return on_pose

    def _on_lidar(self, msg: lidar_t) -> None:
        self.state.set_scan(scan_from_msg(msg))
        self.state.heard(channels.LIDAR, self.now_us())

    def _on_particles(self, msg: particles_t) -> None:
        poses = particles_from_msg(msg)[0]
        finite = np.isfinite(poses).all(axis=1)
        if not finite.all():
            if self.nonfinite_particles == 0:
                self.log.warning("dropping particles with non-finite poses (counted from now on)")
            self.nonfinite_particles += int((~finite).sum())
            poses = poses[finite]
        self.state.set_particles(poses)
        self.state.heard(channels.SLAM_PARTICLES, self.now_us())

    def _on_path(self, msg: robot_path_t) -> None:
        self.state.set_path(path_from_msg(msg))
        self.state.heard(channels.CONTROLLER_PATH, self.now_us())

    def _on_slam_status(self, msg: slam_status_t) -> None:
        self.state.set_slam_status(slam_status_from_msg(msg))
        self.state.heard(channels.SLAM_STATUS, self.now_us())

    def _on_exploration(self, msg: exploration_status_t) -> None:
        self.state.set_exploration(*exploration_status_names(msg))
        self.state.heard(channels.EXPLORATION_STATUS, self.now_us())
