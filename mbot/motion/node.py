"""The motion controller as a node: CONTROLLER_PATH in, MBOT_MOTOR_COMMAND out, acknowledged on MSG_CONFIRM."""

from __future__ import annotations

import enum
import math
from collections.abc import Iterable
from dataclasses import dataclass, field

from lcmtypes import controller_status_t, message_received_t, odometry_t, pose_xyt_t, robot_path_t
from mbot import channels
from mbot.messages import MessageError, motor_command_to_msg, path_from_msg, pose_from_msg
from mbot.motion.follower import MotionParams, PathFollower, Phase
from mbot.motion.handover import Handover
from mbot.motion.pose_source import MapPoseEstimate
from mbot.runtime import Node, Subscription, Timer
from mbot.staleness import Staleness, StalenessParams


class ControllerState(enum.IntEnum):
    """The controller's state, as CONTROLLER_STATUS carries it."""

    IDLE = controller_status_t.STATE_IDLE              # no path
    FOLLOWING = controller_status_t.STATE_FOLLOWING    # driving or turning along a path
    REACHED = controller_status_t.STATE_REACHED        # the path's goal pose was reached
    STOPPED = controller_status_t.STATE_STOPPED        # stopped on a fault (see the detail)


@dataclass(frozen=True)
class MotionNodeParams:
    """`pose_timeout_s`: odometry older than this stops the robot until it is fresh again; `slam_timeout`:
    likewise SLAM_POSE, once it has been heard (SLAM, or the lidar it maps from, has stopped: the robot would
    drive on by odometry, blind to what is in its way), by default a few of the intervals SLAM_POSE comes at
    (a pose a scan: a 1-2 Hz lidar is not stale between scans) and 1 s at least; `pose_history_s`: the
    odometry kept to carry a SLAM pose from its time to now (scans may come seconds late);
    `odometry_stuck_s`: odometry unchanged, bit for bit,
    this long while the robot is told to move (frozen odometry or stalled wheels; the MBot's odometry changes
    within 60 ms of a start) stops it until the odometry changes; `stop_hold_s`:
    after stopping, zero commands go out this long, then the controller falls silent (so a direct driver can
    drive: `mbot.motion.handover`);
    `max_path_length_m`: a longer path is refused (no map of the stack is that big; SLAM's grows to 200 m
    at most), since the follower resamples a path every `interval_m` and would need memory without bound."""

    rate_hz: float = 25.0
    pose_timeout_s: float = 0.5
    slam_timeout: StalenessParams = StalenessParams(floor_s=1.0)
    pose_history_s: float = 15.0
    odometry_stuck_s: float = 0.3
    stop_hold_s: float = Handover.stop_hold_s
    status_period_s: float = 0.5
    max_path_length_m: float = 1000.0
    use_slam: bool = True
    follower: MotionParams = field(default_factory=MotionParams)


class MotionNode(Node):
    """Follows the newest path; steers by SLAM-corrected odometry when SLAM_POSE is present."""

    name = "motion"

    def __init__(self, params: MotionNodeParams = MotionNodeParams()) -> None:
        super().__init__()
        params.follower.gains.check()
        if not params.rate_hz >= 20.0:
            raise ValueError(f"motion control must run at 20 Hz or more, got {params.rate_hz}")
        self.params = params
        self.follower = PathFollower(params.follower)
        self.estimate = MapPoseEstimate(params.pose_history_s)
        self.slam_staleness = Staleness(params.slam_timeout)
        self.state = ControllerState.IDLE
        self.detail = "no path"
        self.path_utime = 0
        self.paths_received = 0
        self._odometry_rx_us: int | None = None
        self._odometry_last: tuple[float, float, float] | None = None
        self._odometry_changed_us = 0
        self._moving_since_us: int | None = None   # since when the commands sent have not been zero
        self._stuck = False                         # odometry stuck while moving: stopped until it changes
        self._stopped_us: int | None = None
        self._stale: str | None = None      # why the input is stale, while it is

    def subscriptions(self) -> Iterable[Subscription]:
        subs = [Subscription(channels.CONTROLLER_PATH, robot_path_t, self.on_path, check_finite=False),
                Subscription(channels.ODOMETRY, odometry_t, self.on_odometry)]
        if self.params.use_slam:
            subs.append(Subscription(channels.SLAM_POSE, pose_xyt_t, self.on_slam_pose))
        return subs

    def timers(self) -> Iterable[Timer]:
        return (Timer(1.0 / self.params.rate_hz, self.control),
                Timer(self.params.status_period_s, self.publish_status))

    def on_odometry(self, msg: odometry_t) -> None:
        self.estimate.add_odometry(pose_from_msg(msg))
        self._odometry_rx_us = self.now_us()
        values = (msg.x, msg.y, msg.theta)
        if values != self._odometry_last:
            self._odometry_last, self._odometry_changed_us = values, self._odometry_rx_us
            self._stuck = False

    def on_slam_pose(self, msg: pose_xyt_t) -> None:
        self.estimate.add_slam(pose_from_msg(msg))
        self.slam_staleness.heard(self.now_us())

    def on_path(self, msg: robot_path_t) -> None:
        ack = message_received_t()
        ack.utime = self.now_us()
        ack.creation_time = int(msg.utime)
        ack.channel = channels.CONTROLLER_PATH
        self.publish(channels.MSG_CONFIRM, ack)
        self.paths_received += 1
        self.path_utime = int(msg.utime)
        try:
            path = path_from_msg(msg)
        except MessageError:
            self._halt("path length disagrees with its poses")
            raise
        if not all(p.is_finite() for p in path):
            self._halt("path has a non-finite pose")
            raise MessageError("robot_path_t holds a NaN or infinite pose")
        length_m = sum(a.distance_to(b) for a, b in zip(path, path[1:]))
        if length_m > self.params.max_path_length_m:
            self._halt("path too long")
            raise MessageError(f"robot_path_t is {length_m:.3g} m long, more than {self.params.max_path_length_m} m")
        if len(path) < 2:
            self._halt("empty path" if not path else "path has one pose (no path found)",
                       ControllerState.IDLE)
            return
        self.follower.set_path(path)
        self._set_state(ControllerState.FOLLOWING, f"following {len(path)} poses")

    def control(self) -> None:
        now = self.now_us()
        if self.follower.phase is Phase.IDLE or self.follower.phase is Phase.REACHED:
            self._hold_stop(now)
            return
        pose = self.estimate.current()
        stale = self._stale_input(now)
        if stale:
            if stale != self._stale:
                self.log.warning("%s: robot stopped", stale)
            self._stale = stale
            self._set_state(ControllerState.STOPPED, stale)
            self.follower.stand_still()
            self._send(0.0, 0.0)
            return
        if self._stale:
            self._stale = None
            self.log.info("pose input fresh again: resuming the path")
            self._set_state(ControllerState.FOLLOWING, "resumed")
        v, w = self.follower.update(pose, 1.0 / self.params.rate_hz)
        if not (math.isfinite(v) and math.isfinite(w)):
            self._halt("controller produced a non-finite command")
            return
        if self.follower.phase is Phase.REACHED:
            self._set_state(ControllerState.REACHED, "goal reached")
            self._stopped_us = now
        else:
            self._stopped_us = None
        self._send(v, w)

    def _stale_input(self, now: int) -> str | None:
        """Why the pose to steer by cannot be trusted now, or None."""
        p = self.params
        if (self.estimate.current() is None or self._odometry_rx_us is None
                or now - self._odometry_rx_us > p.pose_timeout_s * 1e6):
            return "pose input stale"
        if self.slam_staleness.stale(now):
            return "SLAM pose stale"
        moving_us = 0 if self._moving_since_us is None else now - max(self._moving_since_us, self._odometry_changed_us)
        unchanged_heard = self._odometry_rx_us > self._odometry_changed_us   # odometry came, the same as before
        self._stuck = self._stuck or (unchanged_heard and moving_us > p.odometry_stuck_s * 1e6)
        return "odometry not changing while driving" if self._stuck else None

    def publish_status(self) -> None:
        msg = controller_status_t()
        msg.utime = self.now_us()
        msg.path_utime = self.path_utime
        msg.state = int(self.state)
        msg.leg = self.follower.leg_index if self.follower.legs else 0
        msg.remaining_m = self.follower.remaining_m()
        msg.detail = self.detail
        self.publish(channels.CONTROLLER_STATUS, msg)

    def _halt(self, reason: str, state: ControllerState = ControllerState.STOPPED) -> None:
        self.follower.clear()
        self._stopped_us = self.now_us()
        self._send(0.0, 0.0)
        self.warn_limited("stopped", "stopped: %s", reason)
        self._set_state(state, reason)

    def _hold_stop(self, now: int) -> None:
        if self._stopped_us is None:
            self._stopped_us = now
        if now - self._stopped_us <= self.params.stop_hold_s * 1e6:
            self._send(0.0, 0.0)

    def _set_state(self, state: ControllerState, detail: str) -> None:
        if state != self.state or detail != self.detail:
            self.state, self.detail = state, detail
            self.publish_status()

    def _send(self, v: float, w: float) -> None:
        if v == 0.0 and w == 0.0:
            self._moving_since_us = None
        elif self._moving_since_us is None:
            self._moving_since_us = self.now_us()
        self.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(v, w, self.now_us()))
