"""Every process node on a SimRunner, fed fuzz payloads on each channel it subscribes, between valid traffic.

A rig holds one node in a realistic state: `feed()` publishes one round of the valid traffic the node sees
in the stack and runs the clock, `template(channel)` makes a valid message that the fuzzer mutates, and
`check_healthy()` asserts that the node still does its job. `fuzz_rig` drives the fuzz and counts it, and
`RIGS` names every rig with its payloads per channel; tests (tests/test_fuzz_nodes.py) and the benchmark
(benchmarks/bench_fuzz.py) share them.
"""

from __future__ import annotations

import logging
import math
import random
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mbot.testkit.boxworld import Drive, cast, odometry_at, room, true_pose_at
from mbot.testkit.fuzzing import counts_disagree, fuzz_payloads
from lcmtypes import (controller_status_t, exploration_status_t, mbot_encoder_t, mbot_motor_command_t,
                      message_received_t, odometry_t, pose_xyt_t, reset_odometry_t, robot_path_t)
from mbot import channels
from mbot.robot.firmware.controllers import make_controller
from mbot.robot.firmware.node import FirmwareNode
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.stack.headless import true_calibration
from mbot.messages import (goal_to_msg, grid_to_msg, motor_command_to_msg, particles_to_msg, path_from_msg,
                           path_to_msg, pose_to_msg, scan_to_msg, timestamp_to_msg)
from mbot.runtime import Node, SimRunner
from mbot.ratelimit import LOG_INTERVAL_US
from mbot.runtime.validate import first_nonfinite_field
from mbot.scan import LidarScan
from mbot.robot.sim.board import SimBoard
from mbot.robot.sim.nodes import SimRobotNode
from mbot.robot.sim.robot import SimRobot
from mbot.robot.sim.worlds import make_world

Template = Callable[[random.Random], object]


@dataclass
class ChannelReport:
    """What the fuzz of one channel did: payloads sent, how many the runtime must refuse, what it counted."""

    rig: str
    channel: str
    msg_type: str
    payloads: int = 0
    undecodable: int = 0        # do not decode as the channel's type (garbage, foreign, truncated, bad counts)
    nonfinite: int = 0          # decode, but a checked field is NaN or infinite
    inconsistent: int = 0       # decode, but a count disagrees with its array: the node must refuse them
    well_formed: int = 0        # decode and pass the runtime's checks: the node's own checks decide
    malformed: int = 0          # counted by the runtime (its own refusals and the node's MessageErrors)
    runtime_s: float = 0.0      # runtime time the channel's fuzz took
    warnings: int = 0           # warnings logged meanwhile


@dataclass
class FuzzRun:
    """A fuzz of every channel of a rig: per-channel reports, warnings logged too often, and the largest
    size each retained buffer of the node reached."""

    reports: list[ChannelReport] = field(default_factory=list)
    too_frequent: list[str] = field(default_factory=list)
    max_retained: dict[str, int] = field(default_factory=dict)
    bounds: dict[str, int] = field(default_factory=dict)


class WarningRecorder(logging.Handler):
    """Every WARNING or worse from the stack's loggers, stamped with the runner's clock."""

    def __init__(self, clock: Callable[[], int]) -> None:
        super().__init__(logging.WARNING)
        self.clock = clock
        self.records: list[tuple[int, logging.LogRecord]] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append((self.clock(), record))

    def too_frequent(self, interval_us: int = LOG_INTERVAL_US) -> list[str]:
        """Warnings repeated sooner than `interval_us` after the last of their kind (same logger, and the
        same rate-limit key, else the same message template)."""
        last: dict[tuple[str, str], int] = {}
        out = []
        for t, record in self.records:
            key = (record.name, str(getattr(record, "limit_key", record.msg)))
            if key in last and t - last[key] < interval_us:
                out.append(f"{record.name}: {record.getMessage()}")
            last[key] = t
        return out


class Rig:
    """One node on a SimRunner; subclasses give the node its valid traffic and say what healthy means."""

    name = "rig"
    feed_period_s = 0.1       # runtime time one round of valid traffic takes
    bad_per_round = 2         # fuzz payloads sent per round

    def __init__(self, node: Node, others: tuple[Node, ...] = ()) -> None:
        self.node = node
        self.sim = SimRunner([*others, node])
        self._sinks: list[list] = []

    def feed(self) -> None:
        """Publish one round of valid traffic and run the clock by `feed_period_s`."""
        self.sim.run_for(self.feed_period_s)

    def template(self, channel: str) -> Template | None:
        return None

    def max_elements(self, channel: str) -> int:
        """The most array elements a fuzz payload of `channel` holds (a resize makes up to 50 times that)."""
        return 400

    def check_healthy(self) -> None:
        """Assert that the node still does its job on valid input."""

    def retained(self) -> dict[str, tuple[int, int]]:
        """(size, bound) of each of the node's internal buffers (queues, histories, the latest message),
        the bound following from the node's parameters and the rig's message rates."""
        return {}

    def per_second(self, valid_hz: float, window_s: float) -> int:
        """Most messages of a channel within `window_s`: its valid rate plus the fuzz's."""
        return math.ceil(window_s * (valid_hz + self.bad_per_round / self.feed_period_s)) + 1

    def largest(self, channel: str) -> int:
        """The most array elements a fuzz payload of `channel` can carry."""
        return 50 * self.max_elements(channel)

    def collect(self, channel: str, msg_type: type) -> list:
        """What the node publishes on `channel`, kept for `check_healthy` until `forget`."""
        sink = self.sim.collect(channel, msg_type)
        self._sinks.append(sink)
        return sink

    def forget(self) -> None:
        """Drop what was collected (so that memory measured is the node's, not the rig's)."""
        for sink in self._sinks:
            sink.clear()

    def close(self) -> None:
        self.sim.close()

    def publish(self, channel: str, msg) -> None:
        self.sim.publish(channel, msg)

    def now(self) -> int:
        return self.sim.now_us()


def classify(msg_type: type, data: bytes, check_finite: bool) -> str:
    """What a payload is before any handler sees it: 'undecodable' and 'nonfinite' (the runtime refuses
    them), 'inconsistent' (counts disagree with arrays: the node must refuse it) or 'well_formed'."""
    try:
        msg = msg_type.decode(data)
    except Exception:
        return "undecodable"
    if check_finite and first_nonfinite_field(msg) is not None:
        return "nonfinite"
    return "inconsistent" if counts_disagree(msg) else "well_formed"


def fuzz_rig(rig: Rig, per_channel: int, seed: int = 0, warm_up: bool = True) -> FuzzRun:
    """Fuzz each channel the rig's node subscribes, one after the other, with `per_channel` payloads sent
    `bad_per_round` at a time between rounds of valid traffic."""
    run = FuzzRun()
    recorder = WarningRecorder(rig.sim.now_us)
    logger = logging.getLogger("mbot")
    logger.addHandler(recorder)

    def round_() -> None:
        rig.feed()
        for name, (size, bound) in rig.retained().items():
            run.max_retained[name] = max(size, run.max_retained.get(name, 0))
            run.bounds[name] = bound

    try:
        for _ in range(3 if warm_up else 0):
            rig.feed()  # the node in its working state
        for index, sub in enumerate(rig.node.subscriptions()):
            report = ChannelReport(rig.name, sub.channel, sub.msg_type.__name__)
            stats = rig.sim.dispatcher.stats[sub.channel]
            malformed_before, start_us, warnings_before = stats.malformed, rig.now(), len(recorder.records)
            payloads = fuzz_payloads(sub.msg_type, seed * 1000 + index, per_channel,
                                     max_elements=rig.max_elements(sub.channel), template=rig.template(sub.channel))
            for k, data in enumerate(payloads):
                kind = classify(sub.msg_type, data, sub.check_finite)
                setattr(report, kind, getattr(report, kind) + 1)
                report.payloads += 1
                rig.sim.publish_raw(sub.channel, data)
                if (k + 1) % rig.bad_per_round == 0:
                    round_()
            round_()
            report.malformed = stats.malformed - malformed_before
            report.runtime_s = (rig.now() - start_us) / 1e6
            report.warnings = len(recorder.records) - warnings_before
            run.reports.append(report)
        run.too_frequent = recorder.too_frequent()
    finally:
        logger.removeHandler(recorder)
    return run


# ---- the valid world the rigs share: a 4 m x 3 m room, a robot driving squares in it ---------------------

ROOM = room(4.0, 3.0, x0=-1.0, y0=-1.0)
T0_US = 1_700_000_000_000_000


class SquareLoops(Drive):
    """A 1 m square driven counter-clockwise again and again (each loop ends where it began)."""

    def __init__(self, side_m: float = 1.0, speed: float = 0.25, turn_rate: float = 1.0) -> None:
        segments = [(speed, 0.0, side_m / speed), (0.0, turn_rate, (math.pi / 2) / turn_rate)] * 4
        super().__init__(Pose(0.0, 0.0, 0.0), segments)
        self.loop_s = sum(d for _, _, d in segments)

    def pose_at(self, t_s: float) -> Pose:
        return super().pose_at(t_s % self.loop_s)


def room_grid(meters_per_cell: float = 0.05) -> OccupancyGrid:
    """The room as a map: walls occupied, inside free."""
    x0, y0, x1, y1 = -1.5, -1.5, 3.5, 2.5
    w, h = round((x1 - x0) / meters_per_cell), round((y1 - y0) / meters_per_cell)
    grid = OccupancyGrid.unknown(w, h, meters_per_cell, x0, y0)
    xs = x0 + (np.arange(w) + 0.5) * meters_per_cell
    ys = y0 + (np.arange(h) + 0.5) * meters_per_cell
    gx, gy = np.meshgrid(xs, ys)
    inside = (gx > -1.0) & (gx < 3.0) & (gy > -1.0) & (gy < 2.0)
    wall = np.zeros_like(inside)
    for bx0, by0, bx1, by1 in ROOM:
        wall |= (gx >= bx0) & (gx <= bx1) & (gy >= by0) & (gy <= by1)
    grid.cells[inside] = -100
    grid.cells[wall] = 100
    return grid


def room_scan_msg(utime: int, pose: Pose = Pose(0.0, 0.0, 0.0), beams: int = 180):
    """A scan of the room from a still robot, its beams timed over the 0.1 s before `utime`."""
    thetas = np.linspace(0.0, 2 * np.pi, beams, endpoint=False)
    ranges = cast(ROOM, np.full(beams, pose.x), np.full(beams, pose.y), pose.theta - thetas)
    times = utime - 100_000 + (np.arange(beams) + 1) * (100_000 // beams)
    return scan_to_msg(LidarScan(int(utime), ranges.astype(np.float32), thetas.astype(np.float32),
                                 times.astype(np.int64), np.full(beams, 47.0, np.float32)))


# ---- the firmware ---------------------------------------------------------------------------------------

class FirmwareRig(Rig):
    """The firmware loop on the simulated robot's board in an empty room, commanded as the motion
    controller would (small speeds, fresh every round), with the Pi's timesync every second."""

    name = "firmware"
    feed_period_s = 0.05

    def __init__(self) -> None:
        world, start = make_world("convex", 0)
        self.robot = SimRobot(world, start_pose=start, seed=0)
        node = FirmwareNode(SimBoard(self.robot), make_controller("ff-pid", true_calibration(self.robot)))
        super().__init__(node, (SimRobotNode(self.robot),))
        self.odometry = self.collect(channels.ODOMETRY, odometry_t)
        self.encoders = self.collect(channels.MBOT_ENCODERS, mbot_encoder_t)
        self._round = 0

    def feed(self) -> None:
        self._round += 1
        turn = 0.5 if (self._round // 20) % 2 else -0.5   # turn in place, back and forth: stays clear of walls
        self.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(0.0, turn, self.now()))
        if self._round % 20 == 0:
            self.publish(channels.MBOT_TIMESYNC, timestamp_to_msg(self.now()))
        self.sim.run_for(self.feed_period_s)

    def template(self, channel: str) -> Template | None:
        if channel == channels.MBOT_MOTOR_COMMAND:
            return lambda rng: motor_command_to_msg(rng.uniform(-0.3, 0.3), rng.uniform(-1, 1), self.now())
        if channel == channels.RESET_ODOMETRY:
            def reset(rng):
                msg = reset_odometry_t()
                msg.x, msg.y, msg.theta = rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-3, 3)
                return msg
            return reset
        if channel == channels.MBOT_TIMESYNC:
            return lambda rng: timestamp_to_msg(self.now() + rng.randrange(-1000, 1000))
        return None

    def check_healthy(self) -> None:
        sim = self.sim
        sim.publish(channels.MBOT_TIMESYNC, timestamp_to_msg(sim.now_us()))
        reset = reset_odometry_t()
        sim.publish(channels.RESET_ODOMETRY, reset)
        for _ in range(20):  # stopped, then 1 s at 0.1 m/s
            sim.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(0.0, 0.0, sim.now_us()))
            sim.run_for(0.05)
        start, first = self.robot.pose, len(self.odometry)
        for _ in range(20):
            sim.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(0.1, 0.0, sim.now_us()))
            sim.run_for(0.05)
        travelled = self.robot.pose.distance_to(start)
        new = self.odometry[first:]
        assert len(new) >= 45, f"firmware published {len(new)} odometry messages in 1 s"
        assert 0.05 < travelled < 0.15, f"a 0.1 m/s command for 1 s moved the robot {travelled:.3f} m"
        assert all(abs(m.utime - sim.now_us()) < 1_100_000 for m in new), "odometry not on the Pi's clock"
        assert abs(math.hypot(new[-1].x - new[0].x, new[-1].y - new[0].y) - travelled) <= 0.03
        sim.run_for(1.0)  # no more commands: the watchdog stops the wheels
        assert self.robot.duty == (0.0, 0.0)


# ---- the motion controller ------------------------------------------------------------------------------

class MotionRig(Rig):
    """The motion controller following a long path, with odometry at 50 Hz and SLAM poses at 10 Hz."""

    name = "motion"
    feed_period_s = 0.05

    def __init__(self, use_slam: bool = True) -> None:
        from mbot.motion.node import MotionNode, MotionNodeParams
        super().__init__(MotionNode(MotionNodeParams(use_slam=use_slam)))
        self.commands = self.collect(channels.MBOT_MOTOR_COMMAND, mbot_motor_command_t)
        self.acks = self.collect(channels.MSG_CONFIRM, message_received_t)
        self.status = self.collect(channels.CONTROLLER_STATUS, controller_status_t)
        self._round = 0
        self.t0_us = self.now()

    def odometry(self):
        """Odometry near (0, 0, 0) that creeps forward, as a robot's does whose wheels turn (the controller
        stops a robot whose odometry does not change while it drives)."""
        now = self.now()
        return pose_to_msg(Pose(0.005 * (now - self.t0_us) / 1e6, 0.0, 0.0), odometry_t, now)

    def feed(self) -> None:
        self._round += 1
        now = self.now()
        self.publish(channels.ODOMETRY, self.odometry())
        if self._round % 2 == 0:
            self.publish(channels.SLAM_POSE, pose_to_msg(Pose(0.0, 0.0, 0.0), utime=now))
        if self._round % 40 == 1:
            self.publish(channels.CONTROLLER_PATH, path_to_msg([Pose(0, 0, 0), Pose(5, 0, 0), Pose(5, 5, 0)], now))
        self.sim.run_for(self.feed_period_s)

    def template(self, channel: str) -> Template | None:
        if channel == channels.CONTROLLER_PATH:
            def path(rng):
                poses = [Pose(rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-3, 3))
                         for _ in range(rng.randrange(0, 8))]
                return path_to_msg(poses, self.now())
            return path
        if channel in (channels.ODOMETRY, channels.SLAM_POSE):
            msg_type = odometry_t if channel == channels.ODOMETRY else pose_xyt_t
            return lambda rng: pose_to_msg(Pose(rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1)),
                                           msg_type, self.now() + rng.randrange(-50_000, 1))
        return None

    def check_healthy(self) -> None:
        sim = self.sim
        for _ in range(10):  # fresh odometry and SLAM poses at (0, 0, 0) for 0.5 s
            self.publish(channels.ODOMETRY, self.odometry())
            self.publish(channels.SLAM_POSE, pose_to_msg(Pose(0, 0, 0), utime=sim.now_us()))
            sim.run_for(0.05)
        utime = sim.now_us()
        self.publish(channels.CONTROLLER_PATH, path_to_msg([Pose(0, 0, 0), Pose(1, 0, 0)], utime))
        first = len(self.commands)
        for _ in range(20):
            self.publish(channels.ODOMETRY, self.odometry())
            self.publish(channels.SLAM_POSE, pose_to_msg(Pose(0, 0, 0), utime=sim.now_us()))
            sim.run_for(0.05)
        assert self.acks[-1].creation_time == utime
        forward = [c for c in self.commands[first:] if c.trans_v > 0.05 and abs(c.angular_v) < 0.5]
        assert len(forward) >= 15, f"{len(forward)} forward commands in 1 s on a straight path ahead"
        assert self.status[-1].state == controller_status_t.STATE_FOLLOWING and self.status[-1].path_utime == utime
        sim.run_for(1.0)  # odometry stops: the controller must stop the robot
        assert self.commands[-1].trans_v == 0.0 and self.commands[-1].angular_v == 0.0
        assert self.status[-1].state == controller_status_t.STATE_STOPPED

    def retained(self) -> dict[str, tuple[int, int]]:
        node, p = self.node, self.node.params
        most_points = round(p.max_path_length_m / p.follower.interval_m) + self.largest(channels.CONTROLLER_PATH)
        return {"odometry history": (len(node.estimate._odometry), self.per_second(20, node.estimate._odometry.params.horizon_s)),
                "path points": (sum(len(leg.xy) for leg in node.follower.legs), most_points)}


# ---- SLAM -----------------------------------------------------------------------------------------------

class SlamRig(Rig):
    """SLAM in one of its modes on the robot driving squares in the room: odometry and the true pose at
    50 Hz, a scan every 0.1 s (published just after its rotation, as a driver does)."""

    feed_period_s = 0.1

    def __init__(self, mode: str = "full", pose_source: str = channels.ODOMETRY) -> None:
        from slam.node import SlamNode, SlamNodeParams
        from slam.particle_filter import ParticleFilterParams
        from slam.slam import SlamParams
        params = SlamNodeParams(slam=SlamParams(mode=mode, filter=ParticleFilterParams(num_particles=100)),
                                pose_source=pose_source, start_pose=Pose(0.0, 0.0, 0.0))
        grid = room_grid() if mode == "localization_only" else None
        super().__init__(SlamNode(params, grid=grid))
        self.name = f"slam {mode}" + ("" if pose_source == channels.ODOMETRY else f" from {pose_source}")
        self.drive = SquareLoops()
        self.poses = self.collect(channels.SLAM_POSE, pose_xyt_t)
        self.t0_us = self.now()
        self._scan_rng = np.random.default_rng(0)

    def _t(self) -> float:
        return (self.now() - self.t0_us) / 1e6

    def feed(self) -> None:
        for _ in range(5):
            t = self._t()
            self.publish(channels.ODOMETRY, pose_to_msg(odometry_at(self.drive, t, self.t0_us), odometry_t))
            self.publish(channels.TRUE_POSE, pose_to_msg(true_pose_at(self.drive, t, self.t0_us)))
            if self.node.params.pose_source == channels.SLAM_POSE:  # another SLAM's poses: the truth here
                self.publish(channels.SLAM_POSE, pose_to_msg(true_pose_at(self.drive, t, self.t0_us)))
            if abs(t % 0.1 - 0.06) < 1e-6:
                self.publish(channels.LIDAR, self.scan(t - 0.005))
            self.sim.run_for(0.02)

    def scan(self, t_end_s: float, beams: int = 180, period_s: float = 0.1):
        """One rotation ending at `t_end_s`, each beam cast from the pose at its time (interpolated between
        the rotation's ends: boxworld's exact per-beam poses cost more than the SLAM under test)."""
        a, b = self.drive.pose_at(t_end_s - period_s), self.drive.pose_at(t_end_s)
        f = (np.arange(beams) + 1) / beams
        turn = math.remainder(b.theta - a.theta, 2 * math.pi)
        thetas = np.linspace(0.0, 2 * np.pi, beams, endpoint=False)
        ranges = cast(ROOM, a.x + f * (b.x - a.x), a.y + f * (b.y - a.y), a.theta + f * turn - thetas)
        ranges = np.where(np.isfinite(ranges), ranges + self._scan_rng.normal(0.0, 0.005, beams), 0.0)
        times = self.t0_us + np.round((t_end_s - period_s + f * period_s) * 1e6).astype(np.int64)
        return scan_to_msg(LidarScan(int(times[-1]), ranges.astype(np.float32), thetas.astype(np.float32), times,
                                     np.full(beams, 47.0, np.float32)))

    def template(self, channel: str) -> Template | None:
        if channel == channels.LIDAR:
            return lambda rng: self.scan(self._t() - 0.005)
        msg_type = odometry_t if channel == channels.ODOMETRY else pose_xyt_t
        at = odometry_at if channel == channels.ODOMETRY else true_pose_at
        return lambda rng: pose_to_msg(at(self.drive, self._t() + rng.uniform(-0.05, 0.0), self.t0_us), msg_type)

    def check_healthy(self) -> None:
        """A scan after the fuzz gets its pose, at its own time, close to the truth (the map-frame truth
        for every mode: SLAM starts at the true start pose)."""
        first = len(self.poses)
        for _ in range(10):
            self.feed()
        new = self.poses[first:]
        assert len(new) >= 8, f"{len(new)} SLAM poses for 10 scans"
        first_pose, last = new[0], new[-1]
        truth = true_pose_at(self.drive, (last.utime - self.t0_us) / 1e6, self.t0_us)
        assert abs(self.now() - last.utime) < 200_000
        if self.node.params.slam.mode == "action_only":  # dead reckoning drifts: it must follow the motion
            truth0 = true_pose_at(self.drive, (first_pose.utime - self.t0_us) / 1e6, self.t0_us)
            moved, moved_truly = Pose(first_pose.x, first_pose.y, 0).distance_to(last), truth0.distance_to(truth)
            assert abs(moved - moved_truly) < 0.05, (moved, moved_truly)
        else:
            assert math.hypot(last.x - truth.x, last.y - truth.y) < 0.3, (last.x, last.y, truth)

    def retained(self) -> dict[str, tuple[int, int]]:
        node = self.node
        track = node.odometry.params
        most_poses = self.per_second(50, track.horizon_s) + 64 + 8  # trimmed in batches of 64, the last 8 kept
        sizes = {"pending scans": (len(node.sync), node.sync._order.restart_after),
                 "odometry track": (len(node.odometry), most_poses),
                 "true pose track": (len(node.true_pose), most_poses),
                 "slam pose track": (len(node.slam_pose_in), most_poses),
                 "trajectory": (len(node.record.trajectory), 0), "truth": (len(node.record.truth), 0)}
        if node.slam is not None and node.slam.grid is not None:
            mapping = node.params.slam.mapping
            sizes["map cells"] = (node.slam.grid.cells.size, round(mapping.max_side_m / mapping.meters_per_cell) ** 2)
        return sizes


# ---- the planner ----------------------------------------------------------------------------------------

class PlannerRig(Rig):
    """The planner with the room's map every second, the robot's pose at 10 Hz and a new goal every 2 s."""

    name = "planner"

    def __init__(self) -> None:
        from planner.node import PlannerNode
        super().__init__(PlannerNode())
        self.grid = room_grid()
        self.paths = self.collect(channels.CONTROLLER_PATH, robot_path_t)
        self._round = 0

    def feed(self) -> None:
        self._round += 1
        now = self.now()
        if self._round % 10 == 1:
            self.publish(channels.SLAM_MAP, grid_to_msg(self.grid, now))
        self.publish(channels.SLAM_POSE, pose_to_msg(Pose(0.0, 0.0, 0.0), utime=now))
        if self._round % 20 == 5:
            self.publish(channels.PLANNER_GOAL, goal_to_msg(Pose(2.0, 1.5, 0.0), now))
        self.sim.run_for(self.feed_period_s)

    def template(self, channel: str) -> Template | None:
        if channel == channels.SLAM_MAP:
            return lambda rng: grid_to_msg(self.grid, self.now())
        if channel == channels.PLANNER_GOAL:
            return lambda rng: goal_to_msg(Pose(rng.uniform(-1, 3), rng.uniform(-1, 2), rng.uniform(-3, 3)), self.now())
        return lambda rng: pose_to_msg(Pose(rng.uniform(-1, 3), rng.uniform(-1, 2), rng.uniform(-3, 3)),
                                       utime=self.now())

    def check_healthy(self) -> None:
        sim = self.sim
        sim.publish(channels.SLAM_MAP, grid_to_msg(self.grid, sim.now_us()))
        sim.publish(channels.SLAM_POSE, pose_to_msg(Pose(0.0, 0.0, 0.0), utime=sim.now_us()))
        sim.run_for(0.1)
        first = len(self.paths)
        sim.publish(channels.PLANNER_GOAL, goal_to_msg(Pose(2.5, 1.5, 0.0), sim.now_us()))
        sim.run_for(0.1)
        assert len(self.paths) == first + 1, "one answer to one goal"
        path = path_from_msg(self.paths[-1])
        assert len(path) > 1 and (path[0].x, path[0].y) == (0.0, 0.0)
        assert math.hypot(path[-1].x - 2.5, path[-1].y - 1.5) < 0.01

    def retained(self) -> dict[str, tuple[int, int]]:
        node = self.node
        most_cells = max(self.grid.cells.size, self.largest(channels.SLAM_MAP))
        return {"path poses": (len(node.path or []), most_cells),
                "map cells": (0 if node.grid is None else node.grid.cells.size, most_cells)}


# ---- the viewer -----------------------------------------------------------------------------------------

class ViewerRig(Rig):
    """The viewer's node fed everything the stack publishes; healthy means its state shows the latest
    valid message of each channel, and the renderer draws that state."""

    name = "botgui"

    def __init__(self, draw_every: int = 0) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from botgui.node import ViewerNode
        from botgui.render import RenderParams
        from botgui.state import ViewerParams, ViewerState
        from botgui.viewer import Viewer
        self.state = ViewerState(ViewerParams(trail_max_points=300))  # full within the fuzz: growth shows
        super().__init__(ViewerNode(self.state))
        params = RenderParams()
        figure = Figure(figsize=params.figure_size_in, dpi=params.dpi)
        self.canvas = FigureCanvasAgg(figure)
        self.viewer = Viewer(figure, self.node, ".", params)
        self.draw_every = draw_every
        self.grid = room_grid()
        self._round = 0

    def valid(self, channel: str, now: int):
        t = (now - T0_US) / 1e6
        pose = Pose(0.5 + 0.3 * math.cos(t), 0.5 + 0.3 * math.sin(t), t % 3.0)
        if channel == channels.SLAM_MAP:
            return grid_to_msg(self.grid, now)
        if channel in (channels.SLAM_POSE, channels.TRUE_POSE):
            return pose_to_msg(pose, utime=now)
        if channel == channels.ODOMETRY:
            return pose_to_msg(pose, odometry_t, now)
        if channel == channels.LIDAR:
            return room_scan_msg(now, pose)
        if channel == channels.SLAM_PARTICLES:
            poses = np.array([(pose.x, pose.y, pose.theta)] * 50) + np.linspace(-0.05, 0.05, 50)[:, None]
            return particles_to_msg(poses, np.full(50, 0.02), now)
        if channel == channels.CONTROLLER_PATH:
            return path_to_msg([pose, Pose(2.0, 1.0, 0.0)], now)
        if channel == channels.EXPLORATION_STATUS:
            msg = exploration_status_t()
            msg.utime, msg.state, msg.status = now, exploration_status_t.STATE_EXPLORING_MAP, 0
            return msg
        if channel == channels.SLAM_STATUS:
            from mbot.messages import slam_status_to_msg
            from mbot.slam_status import TRACKING, SlamStatus
            return slam_status_to_msg(SlamStatus(now, TRACKING, True, 0.05, 0.02, 300))
        raise KeyError(channel)

    def feed(self) -> None:
        """The viewer shows what the fuzz left in its state (artists updated, every `draw_every` rounds
        drawn), then valid traffic comes."""
        self._round += 1
        self.sim.run_for(0.001)
        self.viewer.update(self.now())
        if self.draw_every and self._round % self.draw_every == 0:
            self.canvas.draw()
        now = self.now()
        for sub in self.node.subscriptions():
            if sub.channel != channels.SLAM_MAP or self._round % 10 == 1:
                self.publish(sub.channel, self.valid(sub.channel, now))
        self.sim.run_for(self.feed_period_s - 0.001)

    def template(self, channel: str) -> Template | None:
        return lambda rng: self.valid(channel, self.now())

    def max_elements(self, channel: str) -> int:
        return 40 if channel == channels.SLAM_PARTICLES else 400  # particles decode slowly in Python

    def check_healthy(self) -> None:
        self.sim.run_for(1.0)
        self.feed()
        now, state = self.now(), self.state
        for channel in (channels.SLAM_POSE, channels.TRUE_POSE, channels.ODOMETRY):
            expected = self.valid(channel, now - round((self.feed_period_s - 0.001) * 1e6))
            assert math.dist((state.poses[channel].x, state.poses[channel].y), (expected.x, expected.y)) <= 1e-6
            assert not state.is_stale(channel, now)
        assert np.array_equal(state.grid.cells, self.grid.cells)
        assert len(state.scan) == 180 and len(state.particles) == 50 and len(state.path) == 2
        assert state.exploration == ("EXPLORING_MAP", "IN_PROGRESS")
        self.viewer.update(now)
        self.canvas.draw()

    def retained(self) -> dict[str, tuple[int, int]]:
        state = self.state
        window_s = state.params.rate_window_s
        sizes = {f"trail {c}": (len(t), state.params.trail_max_points) for c, t in state.trails.items()}
        sizes.update({f"rate window {c}": (len(r), self.per_second(10, window_s))
                      for c, r in state.activity._recent.items()})
        sizes["particles"] = (len(state.particles), self.largest(channels.SLAM_PARTICLES))
        sizes["path"] = (len(state.path), self.largest(channels.CONTROLLER_PATH))
        return sizes


# ---- mbot drive-square's recorder ----------------------------------------------------------------------

class SquareRunRig(Rig):
    """`mbot drive-square`'s node: it sends the square on the first odometry and records the run until the
    motion controller reports the end. (A recorder of one run: its trace grows with the run by design.)"""

    name = "drive-square"

    def __init__(self) -> None:
        from mbot.tools.drive_square import SquareRun
        super().__init__(SquareRun(1.0, 1))
        self.paths = self.collect(channels.CONTROLLER_PATH, robot_path_t)

    def feed(self) -> None:
        now = self.now()
        self.publish(channels.ODOMETRY, pose_to_msg(Pose(0.1, 0.0, 0.0), odometry_t, now))
        self.publish(channels.TRUE_POSE, pose_to_msg(Pose(1.1, 1.0, 0.0), utime=now))
        self.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(0.2, 0.0, now))
        self.publish(channels.CONTROLLER_STATUS, self.status(controller_status_t.STATE_FOLLOWING, now))
        self.sim.run_for(self.feed_period_s)

    def status(self, state: int, now: int):
        msg = controller_status_t()
        msg.utime, msg.state, msg.detail = now, state, "following"
        msg.path_utime = self.node._sent_us or 0
        return msg

    def template(self, channel: str) -> Template | None:
        if channel == channels.CONTROLLER_STATUS:
            states = [controller_status_t.STATE_FOLLOWING] * 5 + [0, 2, 3]
            return lambda rng: self.status(rng.choice(states), self.now())
        if channel == channels.MBOT_MOTOR_COMMAND:
            return lambda rng: motor_command_to_msg(rng.uniform(-0.3, 0.3), rng.uniform(-1, 1), self.now())
        msg_type = odometry_t if channel == channels.ODOMETRY else pose_xyt_t
        return lambda rng: pose_to_msg(Pose(rng.uniform(-1, 1), rng.uniform(-1, 1), 0.0), msg_type, self.now())

    def check_healthy(self) -> None:
        node = self.node
        assert node.trace is not None and len(node.trace.path) > 4   # the square it sent, once
        assert len(self.paths) <= 1
        if not node.done:  # the fuzz may have ended the run with a valid-looking status; else end it now
            self.feed()
            assert node.trace.odometry[-1][1:3] == (0.1, 0.0) and math.isclose(node.trace.commands[-1][1], 0.2, rel_tol=1e-6)
            self.publish(channels.CONTROLLER_STATUS, self.status(controller_status_t.STATE_REACHED, self.now()))
            self.sim.run_for(0.1)
            assert node.done and node.trace.reached


# ---- exploration (explore/, fuzzed here; its code is its helper's) --------------------------------------

def half_known_room() -> OccupancyGrid:
    """The room's map with its right half still unknown: frontiers to explore."""
    grid = room_grid()
    grid.cells[:, grid.width // 2:] = 0
    return grid


class ExplorationRig(Rig):
    """The explorer with SLAM_POSE at 10 Hz, a half-known map and SLAM_STATUS every second, and a motion
    controller that acknowledges each path it sends."""

    name = "explore"

    def __init__(self) -> None:
        from explore.node import ExplorationNode
        super().__init__(ExplorationNode())
        self.grid = half_known_room()
        self.paths = self.collect(channels.CONTROLLER_PATH, robot_path_t)
        self.status = self.collect(channels.EXPLORATION_STATUS, exploration_status_t)
        self._round = 0
        self._acknowledged = 0

    def slam_status(self, localized: bool = True):
        from mbot.messages import slam_status_to_msg
        from mbot.slam_status import MAPPING, SlamStatus
        return slam_status_to_msg(SlamStatus(self.now(), MAPPING, localized, 0.02, 0.01, 100))

    def feed(self) -> None:
        self._round += 1
        now = self.now()
        self.publish(channels.SLAM_POSE, pose_to_msg(Pose(0.0, 0.0, 0.0), utime=now))
        if self._round % 10 == 1:
            self.publish(channels.SLAM_MAP, grid_to_msg(self.grid, now))
            self.publish(channels.SLAM_STATUS, self.slam_status())
        for path in self.paths[self._acknowledged:]:
            ack = message_received_t()
            ack.utime, ack.creation_time, ack.channel = now, path.utime, channels.CONTROLLER_PATH
            self.publish(channels.MSG_CONFIRM, ack)
        self._acknowledged = len(self.paths)
        self.sim.run_for(self.feed_period_s)

    def template(self, channel: str) -> Template | None:
        if channel == channels.SLAM_MAP:
            return lambda rng: grid_to_msg(self.grid, self.now())
        if channel == channels.SLAM_STATUS:
            return lambda rng: self.slam_status(rng.random() < 0.8)
        if channel == channels.MSG_CONFIRM:
            def confirm(rng):
                msg = message_received_t()
                msg.utime, msg.channel = self.now(), channels.CONTROLLER_PATH
                msg.creation_time = self.paths[-1].utime if self.paths else self.now()
                return msg
            return confirm
        if channel == channels.CONTROLLER_STATUS:
            def status(rng):
                msg = controller_status_t()
                msg.utime, msg.state, msg.detail = self.now(), controller_status_t.STATE_FOLLOWING, "following"
                msg.path_utime = self.paths[-1].utime if self.paths else 0
                return msg
            return status
        return lambda rng: pose_to_msg(Pose(rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), 0.0), utime=self.now())

    def check_healthy(self) -> None:
        from explore.explorer import State
        before, paths_before = len(self.status), len(self.paths)
        for _ in range(30):
            self.feed()
        assert len(self.status) - before >= 3, "exploration status about once a second"
        state = State(self.status[-1].state)
        if state in (State.INITIALIZING, State.EXPLORING_MAP, State.RETURNING_HOME):
            assert len(self.paths) > paths_before or self.node.explorer.state is not State.EXPLORING_MAP or \
                self.paths, "an exploring robot is sent somewhere"


class LocalizeDriveRig(Rig):
    """`mbot localize`'s driver while SLAM says it is not localized: odometry at 50 Hz, a scan of the room
    every 0.1 s, SLAM_STATUS every 0.5 s."""

    name = "localize"
    feed_period_s = 0.1

    def __init__(self) -> None:
        from explore.localize import LocalizeDriveNode
        super().__init__(LocalizeDriveNode())
        self.grid = room_grid()
        self.commands = self.collect(channels.MBOT_MOTOR_COMMAND, mbot_motor_command_t)
        self._round = 0

    def slam_status(self, localized: bool):
        from mbot.messages import slam_status_to_msg
        from mbot.slam_status import GLOBAL, TRACKING, SlamStatus
        return slam_status_to_msg(SlamStatus(self.now(), TRACKING if localized else GLOBAL, localized, 1.0, 1.0, 500))

    def feed(self, localized: bool = False) -> None:
        self._round += 1
        now = self.now()
        for k in range(5):
            self.publish(channels.ODOMETRY, pose_to_msg(Pose(0.0, 0.0, 0.0), odometry_t, now + 20_000 * k))
            if k == 0:
                self.publish(channels.LIDAR, room_scan_msg(now))
            self.sim.run_for(0.02)
        if self._round % 5 == 0:
            self.publish(channels.SLAM_STATUS, self.slam_status(localized))
            self.publish(channels.SLAM_POSE, pose_to_msg(Pose(0.0, 0.0, 0.0), utime=now))
        if self._round % 10 == 0:
            self.publish(channels.SLAM_MAP, grid_to_msg(self.grid, now))

    def template(self, channel: str) -> Template | None:
        if channel == channels.SLAM_STATUS:
            return lambda rng: self.slam_status(rng.random() < 0.2)
        if channel == channels.LIDAR:
            return lambda rng: room_scan_msg(self.now())
        if channel == channels.SLAM_MAP:
            return lambda rng: grid_to_msg(self.grid, self.now())
        msg_type = odometry_t if channel == channels.ODOMETRY else pose_xyt_t
        return lambda rng: pose_to_msg(Pose(rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), 0.0), msg_type, self.now())

    def check_healthy(self) -> None:
        first = len(self.commands)
        for _ in range(30):   # 3 s not localized: it turns or drives
            self.feed()
        assert any(c.trans_v != 0.0 or c.angular_v != 0.0 for c in self.commands[first:]), "the driver moves"
        for _ in range(10):   # localized: it stops and falls silent
            self.feed(localized=True)
        assert self.commands[-1].trans_v == 0.0 and self.commands[-1].angular_v == 0.0

    def retained(self) -> dict[str, tuple[int, int]]:
        node = self.node
        return {"visited leg ends": (len(node._visited), node.params.visited_memory),
                "legs": (len(node.legs), node.params.legs_kept)}


# Every rig by name, with the payloads per channel the tests send (deterministic seeds): enough runtime time
# that an unbounded buffer outgrows its bound. The benchmark sends more.
RIGS: dict[str, tuple[Callable[[], Rig], int]] = {
    "firmware": (FirmwareRig, 200),
    "motion": (MotionRig, 200),
    "motion without slam": (lambda: MotionRig(use_slam=False), 100),
    "slam full": (SlamRig, 150),
    "slam mapping-only from TRUE_POSE": (lambda: SlamRig("mapping_only", channels.TRUE_POSE), 100),
    "slam mapping-only from SLAM_POSE": (lambda: SlamRig("mapping_only", channels.SLAM_POSE), 100),
    "slam localization-only": (lambda: SlamRig("localization_only"), 100),
    "slam action-only": (lambda: SlamRig("action_only"), 100),
    "planner": (PlannerRig, 200),
    "botgui": (ViewerRig, 150),
    "drive-square": (SquareRunRig, 150),
    "explore": (ExplorationRig, 100),
    "localize": (LocalizeDriveRig, 100),
}
