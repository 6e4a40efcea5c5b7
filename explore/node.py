"""The exploration node: SLAM_POSE, SLAM_MAP, SLAM_STATUS, MSG_CONFIRM and CONTROLLER_STATUS in; CONTROLLER_PATH,
MBOT_MOTOR_COMMAND (recovery manoeuvres only) and EXPLORATION_STATUS out. The logic is `explore.explorer`."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import replace

from lcmtypes import controller_status_t, message_received_t, occupancy_grid_t, pose_xyt_t, slam_status_t
from mbot import channels
from explore.explorer import Drive, ExplorationParams, Explorer, Report, SendPath
from mbot.messages import (GridMessage, exploration_status_to_msg, grid_from_msg, motor_command_to_msg, path_to_msg,
                           pose_from_msg, slam_status_from_msg)
from mbot.runtime import Node, Subscription, Timer
from mbot.staleness import Staleness, StalenessParams


class ExplorationNode(Node):
    """Runs an `Explorer`; publishes its status on every change and every `status_period_s`.

    `pose_timeout`: how old SLAM_POSE may be before the explorer stops the robot; by default a few of the
    intervals it comes at (a pose a scan: a 1-2 Hz lidar is not stale between scans), at least the explorer's
    watchdog's own `pose_timeout_s`.
    """

    name = "explore"

    def __init__(self, params: ExplorationParams = ExplorationParams(),
                 pose_timeout: StalenessParams | None = None) -> None:
        super().__init__()
        self.params = params
        self.explorer = Explorer(params)
        self.pose_staleness = Staleness(pose_timeout or StalenessParams(floor_s=params.watchdog.pose_timeout_s))

    def subscriptions(self) -> Iterable[Subscription]:
        return [Subscription(channels.SLAM_POSE, pose_xyt_t, self.on_pose),
                Subscription(channels.SLAM_MAP, GridMessage, self.on_map),
                Subscription(channels.MSG_CONFIRM, message_received_t, self.on_confirm),
                Subscription(channels.CONTROLLER_STATUS, controller_status_t, self.on_controller_status),
                Subscription(channels.SLAM_STATUS, slam_status_t, self.on_slam_status)]

    def timers(self) -> Iterable[Timer]:
        return (Timer(self.params.tick_period_s, self.tick), Timer(self.params.status_period_s, self.publish_status))

    def start(self) -> None:
        self.publish_status()

    def on_pose(self, msg: pose_xyt_t) -> None:
        self.pose_staleness.heard(self.now_us())
        limit_s = self.pose_staleness.limit_s
        watchdog = self.explorer.watchdog
        if limit_s != watchdog.params.pose_timeout_s:   # the watchdog judges by its params
            watchdog.params = replace(watchdog.params, pose_timeout_s=limit_s)
        self.explorer.on_pose(pose_from_msg(msg), self.now_us())
        self._flush()

    def on_map(self, msg: occupancy_grid_t) -> None:
        self.explorer.on_map(grid_from_msg(msg), self.now_us())  # a MessageError is counted by the runtime
        self._flush()

    def on_confirm(self, msg: message_received_t) -> None:
        if msg.channel == channels.CONTROLLER_PATH:
            self.explorer.on_confirm(int(msg.creation_time), self.now_us())
            self._flush()

    def on_slam_status(self, msg: slam_status_t) -> None:
        self.explorer.on_localization(slam_status_from_msg(msg).localized, self.now_us())
        self._flush()

    def on_controller_status(self, msg: controller_status_t) -> None:
        stopped = (msg.detail or "stopped") if msg.state == controller_status_t.STATE_STOPPED else ""
        self.explorer.on_controller_status(int(msg.path_utime), msg.state == controller_status_t.STATE_REACHED,
                                           self.now_us(), stopped)
        self._flush()

    def tick(self) -> None:
        self.explorer.tick(self.now_us())
        self._flush()

    def publish_status(self) -> None:
        e = self.explorer
        self.publish(channels.EXPLORATION_STATUS,
                     exploration_status_to_msg(e.state, e.status, self.now_us(), self.params.team_number))

    def _flush(self) -> None:
        now = self.now_us()
        for command in self.explorer.take_commands():
            if isinstance(command, SendPath):
                self.publish(channels.CONTROLLER_PATH, path_to_msg(command.path, command.utime))
            elif isinstance(command, Drive):
                self.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(command.v_mps, command.w_radps, now))
            elif isinstance(command, Report):
                self.publish(channels.EXPLORATION_STATUS,
                             exploration_status_to_msg(command.state, command.status, now, self.params.team_number))
