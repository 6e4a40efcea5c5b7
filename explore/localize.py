"""`mbot localize`: while SLAM is not localized, drive toward the longest free beam to gather evidence (seed II.C.2.b).

The seed's procedure: turn toward the beam with the longest range, drive to its end less the robot's
radius and a safety margin, and repeat; when every beam is too short, turn in place; when the robot keeps
coming back to the same places, try one of the other long beams at random. Here "how far" is the free
travel of the robot's disc along the beam (`explore.free_travel`), so a long beam through a narrow gap
does not lead the robot into the gap's sides.

Why motor commands and not CONTROLLER_PATH: the motion controller steers by SLAM-corrected odometry,
and while SLAM is not localized its pose jumps between hypotheses, carrying any map-frame path with it.
Each leg here is a turn and a straight drive measured by odometry alone, which is right whatever SLAM
believes. Each leg is checked against the scan taken at rest before it (the truth about the robot's
surroundings), and, where possible, against the map at SLAM's current estimate (planner.astar.is_path_safe):
legs safe on both are preferred; a leg only the scan calls safe is taken when no leg is safe on the map
(the estimate is then most likely wrong). While driving, each new scan is checked for anything ahead.

The node is silent while SLAM is localized (or says nothing): it starts when SLAM_STATUS reports
`localized` false, first halting the motion controller (a one-pose CONTROLLER_PATH), and stops the robot
and falls silent again when SLAM reports localized.
"""

from __future__ import annotations

import argparse
import enum
import math
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from lcmtypes import lidar_t, occupancy_grid_t, odometry_t, pose_xyt_t, slam_status_t
from mbot import channels
from mbot.cli import add_lcm_arguments, positive_float
from mbot.geometry import Pose, compose, relative_pose, wrap_angle
from mbot.motion.handover import Handover, stop_path
from mbot.messages import (GridMessage, grid_from_msg, motor_command_to_msg, path_to_msg, pose_from_msg,
                           scan_from_msg, slam_status_from_msg)
from mbot.robot.params import RobotParams
from mbot.runtime import LiveRunner, Node, Subscription, Timer
from mbot.scan import RPLIDAR_MAX_RANGE_M, LidarScan
from mbot.slam_status import SlamStatus
from explore.free_travel import free_travel, scan_points
from planner.astar import is_path_safe
from planner.distance import DistanceGrid


@dataclass(frozen=True)
class LocalizeDriveParams:
    """How the robot wanders while SLAM localizes. Distances in metres, times in seconds."""

    robot_radius_m: float = RobotParams.robot_radius_m
    safety_margin_m: float = 0.1          # the seed's "safe distance threshold" beyond the robot's radius
    tight_margin_m: float = 0.03          # when no leg keeps the full margin (a narrow corridor)
    min_drive_m: float = 0.15             # the best leg is shorter: turn in place instead
    max_drive_m: float = 1.5              # longer legs are cut: the next scan at rest chooses again
    legs_kept: int = 100                  # the latest legs kept for inspection (a long search makes many)
    turn_in_place_rad: float = math.pi / 2
    min_range_m: float = 0.15             # returns at or below this are the lidar's blind zone
    max_range_m: float = RPLIDAR_MAX_RANGE_M   # a reading this long is a no-return (no point to steer by)
    speed_mps: float = 0.2
    turn_rate_radps: float = 1.0
    min_turn_rate_radps: float = 0.3      # turns slower than this stall the motors
    k_turn_per_s: float = 2.5
    k_heading_per_s: float = 2.0
    k_speed_per_s: float = 1.5
    heading_tolerance_rad: float = 0.05
    goal_tolerance_m: float = 0.02
    settle_s: float = Handover().controller_silent_after_s   # stand still before choosing (the controller is silent)
    brake_s: float = 0.2                  # a scan starting this long after stopping was taken at rest
    leg_timeout_s: float = 15.0
    visited_radius_m: float = 0.4         # a leg ending this close to a remembered leg end is a revisit
    visited_memory: int = 6               # leg ends remembered
    long_beam_fraction: float = 0.5       # revisiting: pick at random among legs at least this fraction of the best
    rate_hz: float = 20.0
    input_timeout_s: float = 0.5          # odometry older than this stops the robot
    status_timeout_s: float = 1.5         # no SLAM_STATUS for this long: stop and fall silent
    stop_hold_s: float = 0.3              # zero commands sent this long when stopping
    seed: int = 0

    def __post_init__(self) -> None:
        if not (self.speed_mps > 0 and self.turn_rate_radps > 0 and self.rate_hz > 0 and self.max_drive_m > 0):
            raise ValueError("speed, turn rate, rate and max drive must be positive")
        if min(self.robot_radius_m, self.safety_margin_m, self.tight_margin_m, self.min_drive_m) < 0:
            raise ValueError("radius, margins and min drive must be non-negative")
        if self.legs_kept < 1:
            raise ValueError(f"legs_kept must be at least 1, got {self.legs_kept}")
        if not 0 < self.long_beam_fraction <= 1:
            raise ValueError(f"long_beam_fraction must lie in (0, 1], got {self.long_beam_fraction}")


@dataclass(frozen=True)
class Leg:
    """One move: turn to `heading_rad` (robot frame when chosen), then drive `distance_m` (0: turn only)."""

    heading_rad: float
    distance_m: float
    reason: str


def plan_leg(points: np.ndarray, params: LocalizeDriveParams, rng: np.random.Generator,
             is_revisit: Callable[[float, float], bool] = lambda heading, distance: False,
             is_map_safe: Callable[[float, float], bool] = lambda heading, distance: True) -> Leg:
    """The next leg from a scan taken at rest (`points`, (n, 2) robot frame).

    Candidates are the beam directions, ranked by free travel (capped at `max_drive_m`), then by beam
    length: the seed's longest beam, made safe for the robot's disc. Legs safe on the map are preferred;
    a revisit gives way to a random other long leg; nothing long enough gives a turn in place.
    """
    p = params
    if points.shape[0] == 0:
        return Leg(p.turn_in_place_rad, 0.0, "no returns in the scan: turning in place")
    headings = np.arctan2(points[:, 1], points[:, 0])
    lengths = np.hypot(points[:, 0], points[:, 1])
    for margin in (p.safety_margin_m, p.tight_margin_m):
        travel = free_travel(points, headings, p.robot_radius_m + margin, p.max_drive_m)
        if travel.max() >= p.min_drive_m:
            break
    else:
        return Leg(p.turn_in_place_rad, 0.0, "no beam is long enough: turning in place")
    order = np.lexsort((-lengths, -travel))
    order = order[travel[order] >= p.min_drive_m]
    on_map = [k for k in order if is_map_safe(float(headings[k]), float(travel[k]))]
    ranked = on_map or list(order)
    best = ranked[0]
    if not is_revisit(float(headings[best]), float(travel[best])):
        return Leg(float(headings[best]), float(travel[best]), "longest free beam")
    long = [k for k in ranked if travel[k] >= p.long_beam_fraction * travel[best]]
    fresh = [k for k in long if not is_revisit(float(headings[k]), float(travel[k]))]
    pick = int(rng.choice(fresh or long))
    return Leg(float(headings[pick]), float(travel[pick]), "another long beam (been there)")


class Phase(enum.Enum):
    IDLE = "idle"          # SLAM localized or silent: publish nothing
    SETTLE = "settle"      # standing still for a scan at rest
    TURN = "turn"
    DRIVE = "drive"
    STOPPING = "stopping"  # localized: zero commands for a moment, then idle


class LocalizeDriveNode(Node):
    """Drives legs chosen by `plan_leg` on motor commands while SLAM_STATUS says not localized."""

    name = "localize"

    def __init__(self, params: LocalizeDriveParams = LocalizeDriveParams()) -> None:
        super().__init__()
        self.params = params
        self.rng = np.random.default_rng(params.seed)
        self.phase = Phase.IDLE
        self.status: SlamStatus | None = None
        self.legs: deque[Leg] = deque(maxlen=params.legs_kept)  # the latest legs chosen, in order
        self.legs_chosen = 0
        self._status_rx_us: int | None = None
        self._odometry: Pose | None = None
        self._odometry_rx_us: int | None = None
        self._scan: LidarScan | None = None
        self._slam_pose: Pose | None = None
        self._distances: DistanceGrid | None = None
        self._since_us = 0                          # when the current phase began
        self._turn_to = 0.0                         # odometry-frame heading of the turn
        self._leg_start: Pose | None = None         # odometry pose where the drive began
        self._leg: Leg | None = None
        self._visited: deque[tuple[float, float]] = deque(maxlen=params.visited_memory)  # leg ends, odometry frame

    def subscriptions(self) -> Iterable[Subscription]:
        return [Subscription(channels.SLAM_STATUS, slam_status_t, self.on_status),
                Subscription(channels.ODOMETRY, odometry_t, self.on_odometry),
                Subscription(channels.LIDAR, lidar_t, self.on_lidar),
                Subscription(channels.SLAM_POSE, pose_xyt_t, self.on_slam_pose),
                Subscription(channels.SLAM_MAP, GridMessage, self.on_map)]

    def timers(self) -> Iterable[Timer]:
        return [Timer(1.0 / self.params.rate_hz, self.control)]

    # input

    def on_status(self, msg: slam_status_t) -> None:
        self.status = slam_status_from_msg(msg)
        self._status_rx_us = self.now_us()

    def on_odometry(self, msg: odometry_t) -> None:
        self._odometry = pose_from_msg(msg)
        self._odometry_rx_us = self.now_us()

    def on_lidar(self, msg: lidar_t) -> None:
        self._scan = scan_from_msg(msg)

    def on_slam_pose(self, msg: pose_xyt_t) -> None:
        self._slam_pose = pose_from_msg(msg)

    def on_map(self, msg: occupancy_grid_t) -> None:
        grid = grid_from_msg(msg)
        if self._distances is None or not self._distances.grid == grid:
            self._distances = DistanceGrid.from_grid(grid)

    # control

    def control(self) -> None:
        now = self.now_us()
        p = self.params
        status_fresh = self._status_rx_us is not None and now - self._status_rx_us <= p.status_timeout_s * 1e6
        wanted = status_fresh and self.status is not None and not self.status.localized
        if not wanted:
            self._wind_down(now)
            return
        if self.phase in (Phase.IDLE, Phase.STOPPING):
            self.log.info("SLAM is not localized: driving toward long beams to gather evidence")
            # halt the motion controller (not localized: the pose it is told is the odometry's, for display only)
            here = self._odometry or Pose(0.0, 0.0, 0.0)
            self.publish(channels.CONTROLLER_PATH, path_to_msg(stop_path(here, now), now))
            self._enter(Phase.SETTLE, now)
        odometry = self._odometry
        if odometry is None or self._odometry_rx_us is None or now - self._odometry_rx_us > p.input_timeout_s * 1e6:
            self._send(0.0, 0.0, now)
            return
        if self.phase is Phase.SETTLE:
            self._send(0.0, 0.0, now)
            if now - self._since_us >= p.settle_s * 1e6 and self._scan_at_rest():
                self._start_leg(odometry, now)
            return
        if now - self._since_us > p.leg_timeout_s * 1e6:
            self.log.warning("leg took longer than %.0f s: stopping to choose again", p.leg_timeout_s)
            self._enter(Phase.SETTLE, now)
            self._send(0.0, 0.0, now)
            return
        if self.phase is Phase.TURN:
            self._turn(odometry, now)
        else:
            self._drive(odometry, now)

    def _scan_at_rest(self) -> bool:
        scan = self._scan
        return (scan is not None and len(scan) > 0
                and int(scan.times_us.min()) >= self._since_us + self.params.brake_s * 1e6)

    def _start_leg(self, odometry: Pose, now: int) -> None:
        assert self._scan is not None
        p = self.params
        points = scan_points(self._scan, p.min_range_m, p.max_range_m)
        leg = plan_leg(points, p, self.rng, lambda h, d: self._is_revisit(odometry, h, d),
                       self._map_check())
        self.legs.append(leg)
        self.legs_chosen += 1
        self.log.info("%s: turning %+.0f deg, then %.2f m", leg.reason, math.degrees(leg.heading_rad),
                      leg.distance_m)
        self._leg = leg
        self._turn_to = wrap_angle(odometry.theta + leg.heading_rad)
        if leg.distance_m > 0:
            end = compose(odometry, (leg.distance_m * math.cos(leg.heading_rad),
                                     leg.distance_m * math.sin(leg.heading_rad), 0.0))
            self._visited.append((end.x, end.y))
        self._enter(Phase.TURN, now)

    def _is_revisit(self, odometry: Pose, heading: float, distance: float) -> bool:
        end = compose(odometry, (distance * math.cos(heading), distance * math.sin(heading), 0.0))
        r = self.params.visited_radius_m
        return any(math.hypot(end.x - x, end.y - y) < r for x, y in self._visited)

    def _map_check(self) -> Callable[[float, float], bool]:
        distances, pose = self._distances, self._slam_pose
        if distances is None or pose is None:
            return lambda heading, distance: True
        radius = self.params.robot_radius_m

        def safe(heading: float, distance: float) -> bool:
            start = Pose(pose.x, pose.y, wrap_angle(pose.theta + heading))
            end = compose(start, (distance, 0.0, 0.0))
            return is_path_safe([start, end], distances, radius)
        return safe

    def _turn(self, odometry: Pose, now: int) -> None:
        p = self.params
        error = wrap_angle(self._turn_to - odometry.theta)
        if abs(error) <= p.heading_tolerance_rad:
            assert self._leg is not None
            if self._leg.distance_m > 0:
                self._leg_start = Pose(odometry.x, odometry.y, self._turn_to)
                self._enter(Phase.DRIVE, now)
                self._drive(odometry, now)
            else:
                self._enter(Phase.SETTLE, now)
                self._send(0.0, 0.0, now)
            return
        w = max(p.min_turn_rate_radps, min(p.turn_rate_radps, p.k_turn_per_s * abs(error)))
        self._send(0.0, math.copysign(w, error), now)

    def _drive(self, odometry: Pose, now: int) -> None:
        p = self.params
        assert self._leg is not None and self._leg_start is not None
        along, lateral, _ = relative_pose(self._leg_start, odometry)
        remaining = self._leg.distance_m - along
        if remaining <= p.goal_tolerance_m or self._blocked_ahead(remaining):
            self._enter(Phase.SETTLE, now)
            self._send(0.0, 0.0, now)
            return
        # steer back onto the leg's line: aim at a point ahead on it
        aim = math.atan2(-lateral, max(remaining, 0.1))
        heading_error = wrap_angle(self._leg_start.theta + aim - odometry.theta)
        v = min(p.speed_mps, max(0.05, p.k_speed_per_s * remaining))
        w = max(-p.turn_rate_radps, min(p.turn_rate_radps, p.k_heading_per_s * heading_error))
        self._send(v, w, now)

    def _blocked_ahead(self, remaining_m: float) -> bool:
        """Whether the newest scan shows something within the tight clearance before the leg's end.

        Only scans begun since the drive did (the robot then faces the leg's way) count: before, the leg's
        own check on the scan at rest holds."""
        scan = self._scan
        if scan is None or len(scan) == 0 or int(scan.times_us.min()) < self._since_us:
            return False
        p = self.params
        points = scan_points(scan, p.min_range_m, p.max_range_m)
        travel = free_travel(points, np.zeros(1), p.robot_radius_m + p.tight_margin_m, remaining_m)
        blocked = bool(travel[0] < remaining_m - p.goal_tolerance_m)
        if blocked:
            self.log.info("something ahead at %.2f m: stopping the leg early", float(travel[0]))
        return blocked

    def _wind_down(self, now: int) -> None:
        p = self.params
        if self.phase in (Phase.SETTLE, Phase.TURN, Phase.DRIVE):
            if self.status is not None and self.status.localized:
                self.log.info("SLAM is localized: stopping")
            else:
                self.log.warning("no SLAM_STATUS for %.1f s: stopping", p.status_timeout_s)
            self._enter(Phase.STOPPING, now)
        if self.phase is Phase.STOPPING:
            if now - self._since_us <= p.stop_hold_s * 1e6:
                self._send(0.0, 0.0, now)
            else:
                self._enter(Phase.IDLE, now)

    def _enter(self, phase: Phase, now: int) -> None:
        self.phase, self._since_us = phase, now

    def _send(self, v_mps: float, w_radps: float, now: int) -> None:
        self.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(v_mps, w_radps, now))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    d = LocalizeDriveParams()
    parser.add_argument("--speed", type=positive_float, default=d.speed_mps, metavar="M/S",
                        help=f"driving speed (default {d.speed_mps})")
    parser.add_argument("--margin", type=positive_float, default=d.safety_margin_m, metavar="M",
                        help=f"clearance kept beyond the robot's radius (default {d.safety_margin_m})")
    parser.add_argument("--max-drive", type=positive_float, default=d.max_drive_m, metavar="M",
                        help=f"longest leg before choosing again (default {d.max_drive_m})")
    parser.add_argument("--seed", type=int, default=d.seed, help="random seed of the leg choice (default 0)")
    parser.add_argument("--max-range-m", type=positive_float, default=d.max_range_m, metavar="M",
                        help=f"the lidar's maximum range: readings there are no-returns (default {d.max_range_m:g})")
    add_lcm_arguments(parser)


def run(args: argparse.Namespace) -> int:
    params = LocalizeDriveParams(speed_mps=args.speed, safety_margin_m=args.margin, max_drive_m=args.max_drive,
                                 seed=args.seed, max_range_m=args.max_range_m)
    LiveRunner([LocalizeDriveNode(params)], args.lcm_url, args.channel_prefix).run()
    return 0
