"""`mbot drive-square`: drive a square through the motion controller and report how well it closes (final
position error, RMS cross-track error), with plots like seed Figs 10-11. Simulated by default, or live."""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lcmtypes import controller_status_t, mbot_motor_command_t, odometry_t, pose_xyt_t
from mbot import channels
from mbot.cli import output_file, positive_float, positive_int
from mbot.robot.firmware.calibration import RobotCalibration
from mbot.robot.firmware.controllers import DEFAULT_CONTROLLER
from mbot.geometry import Pose, compose, inverse
from mbot.messages import path_to_msg, pose_from_msg
from mbot.motion.follower import MODES, MotionParams
from mbot.runtime import Node, Subscription, Timer
from mbot.tools.scenario import square_path


@dataclass
class SquareTrace:
    """What happened: poses (t s, x, y, theta) and commands (t s, v, w), times from the path's sending."""

    path: list[Pose]
    odometry: list[tuple[float, float, float, float]] = field(default_factory=list)
    truth: list[tuple[float, float, float, float]] = field(default_factory=list)
    commands: list[tuple[float, float, float]] = field(default_factory=list)
    reached: bool = False


class SquareRun(Node):
    """Sends the square (relative to the robot's odometry pose when the first ODOMETRY arrives) and records
    until the motion controller reports it reached, or stopped."""

    name = "drive_square"

    def __init__(self, side_m: float, loops: int) -> None:
        super().__init__()
        self.side_m, self.loops = side_m, loops
        self.trace: SquareTrace | None = None
        self.done = False
        self._sent_us: int | None = None
        self._odometry_start: Pose | None = None
        self._true_start: Pose | None = None

    def subscriptions(self) -> Iterable[Subscription]:
        return (Subscription(channels.ODOMETRY, odometry_t, self.on_odometry),
                Subscription(channels.TRUE_POSE, pose_xyt_t, self.on_true_pose),
                Subscription(channels.MBOT_MOTOR_COMMAND, mbot_motor_command_t, self.on_command),
                Subscription(channels.CONTROLLER_STATUS, controller_status_t, self.on_status))

    def timers(self) -> Iterable[Timer]:
        return (Timer(0.5, self._send_when_ready),)

    def _t(self) -> float:
        return (self.now_us() - (self._sent_us or 0)) / 1e6

    def _send_when_ready(self) -> None:
        if self._sent_us is not None or self._odometry_start is None:
            return
        origin = self._odometry_start
        path = [compose(origin, p) for p in square_path(self.side_m, self.loops)]
        self.trace = SquareTrace(path)
        self._sent_us = self.now_us()
        self.publish(channels.CONTROLLER_PATH, path_to_msg(path, self._sent_us))

    def on_odometry(self, msg: odometry_t) -> None:
        pose = pose_from_msg(msg)
        if self._odometry_start is None:
            self._odometry_start = pose
        if self.trace is not None and not self.done:
            self.trace.odometry.append((self._t(), pose.x, pose.y, pose.theta))

    def on_true_pose(self, msg: pose_xyt_t) -> None:
        pose = pose_from_msg(msg)
        if self.trace is None:
            self._true_start = pose
        elif not self.done:
            self.trace.truth.append((self._t(), pose.x, pose.y, pose.theta))

    def on_command(self, msg: mbot_motor_command_t) -> None:
        if self.trace is not None and not self.done:
            self.trace.commands.append((self._t(), float(msg.trans_v), float(msg.angular_v)))

    def on_status(self, msg: controller_status_t) -> None:
        if self._sent_us is None or msg.path_utime != self._sent_us or self.done:
            return
        if msg.state in (controller_status_t.STATE_REACHED, controller_status_t.STATE_STOPPED):
            self.done = True
            self.trace.reached = msg.state == controller_status_t.STATE_REACHED

    @property
    def true_start(self) -> Pose | None:
        return self._true_start


def distance_to_polyline(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Distance from each (n, 2) point to the nearest segment of the polyline through `vertices`."""
    a, b = vertices[:-1], vertices[1:]
    ab = b - a
    length2 = np.maximum((ab ** 2).sum(1), 1e-12)
    t = np.clip(((points[:, None, :] - a[None]) * ab[None]).sum(2) / length2[None], 0.0, 1.0)
    nearest = a[None] + t[..., None] * ab[None]
    return np.sqrt(((points[:, None, :] - nearest) ** 2).sum(2)).min(1)


@dataclass(frozen=True)
class SquareMetrics:
    final_error_m: float          # distance from the start at the end
    final_heading_error_rad: float
    rms_cross_track_m: float
    max_cross_track_m: float
    duration_s: float


def metrics(poses: Sequence[tuple[float, float, float, float]], path: Sequence[Pose], start: Pose) -> SquareMetrics:
    """Errors of a pose track against the square `path` (given in the frame whose origin was `start`)."""
    p = np.asarray(poses, float)
    vertices = np.array([[q.x, q.y] for q in path])
    d = distance_to_polyline(p[:, 1:3], vertices)
    end = p[-1]
    return SquareMetrics(float(math.hypot(end[1] - start.x, end[2] - start.y)),
                         float(abs(math.remainder(end[3] - start.theta, 2 * math.pi))),
                         float(np.sqrt((d ** 2).mean())), float(d.max()), float(end[0]))


def in_odometry_frame(truth: Sequence[tuple[float, float, float, float]], true_start: Pose,
                      odometry_start: Pose) -> list[tuple[float, float, float, float]]:
    """True poses re-expressed so that the true start coincides with the odometry start (both frames then
    share the square)."""
    shift = compose(odometry_start, inverse(true_start))
    out = []
    for t, x, y, th in truth:
        q = compose(shift, Pose(x, y, th))
        out.append((t, q.x, q.y, q.theta))
    return out


@dataclass
class SquareResult:
    trace: SquareTrace
    odometry: SquareMetrics
    truth: SquareMetrics | None
    truth_track: list[tuple[float, float, float, float]]


def evaluate(run: SquareRun) -> SquareResult:
    trace = run.trace
    start = trace.path[0]
    odo = metrics(trace.odometry, trace.path, start)
    truth, track = None, []
    if trace.truth and run.true_start is not None:
        track = in_odometry_frame(trace.truth, run.true_start, start)
        truth = metrics(track, trace.path, start)
    return SquareResult(trace, odo, truth, track)


def drive_simulated(side_m: float, loops: int, params: MotionParams, seed: int = 0, controller: str = DEFAULT_CONTROLLER,
                    calibration: RobotCalibration | None = None) -> SquareResult:
    """The square in a convex room, on the simulated clock; `calibration` as in `HeadlessParams`."""
    from mbot.stack.headless import HeadlessParams, HeadlessRobot
    from mbot.motion.node import MotionNodeParams
    from mbot.robot.sim.worlds import make_world
    from mbot.tools.scenario import centred_world

    world, start = make_world("convex", seed)
    world, start = centred_world(world, Pose(start.x - side_m / 2, start.y - side_m / 2, 0.0))
    hp = HeadlessParams(seed=seed, controller=controller, calibration=calibration,
                        motion=MotionNodeParams(follower=params), lidar=None)
    with HeadlessRobot(world, start, hp) as robot:
        run = robot.add(SquareRun(side_m, loops))
        robot.runner.run_while(lambda: not run.done, max_seconds=60.0 + 40.0 * loops * side_m)
    if run.trace is None or not run.done:
        raise RuntimeError("the simulated square did not finish")
    return evaluate(run)


def drive_live(side_m: float, loops: int, lcm_url: str | None, channel_prefix: str, timeout_s: float) -> SquareResult:
    """The square through a running motion controller and firmware on LCM."""
    from mbot.errors import UserError
    from mbot.runtime import LiveRunner

    run = SquareRun(side_m, loops)

    class Stopper(Node):
        name = "stopper"

        def timers(self):
            return (Timer(0.1, self.check),)

        def check(self):
            if run.done:
                runner.request_stop()

    runner = LiveRunner([run, Stopper()], lcm_url, channel_prefix)
    runner.run(duration_s=timeout_s)
    if run.trace is None:
        raise UserError("no ODOMETRY arrived: is `mbot firmware` running?")
    if not run.done:
        raise UserError(f"the square was not finished within {timeout_s:.0f} s (is `mbot motion` running?)")
    return evaluate(run)


def plot(result: SquareResult, path: str | Path, title: str) -> None:
    """Trajectory (Fig. 10) and commanded/measured velocities (Fig. 11)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = result.trace
    odo = np.asarray(tr.odometry)
    cmd = np.asarray(tr.commands)
    fig, (ax, axv) = plt.subplots(1, 2, figsize=(13, 5.5), gridspec_kw={"width_ratios": [1, 1.3]})
    square = np.array([[p.x, p.y] for p in tr.path])
    ax.plot(square[:, 0], square[:, 1], "k:", lw=1, label="commanded square")
    ax.plot(odo[:, 1], odo[:, 2], "-", label="odometry")
    if result.truth_track:
        truth = np.asarray(result.truth_track)
        ax.plot(truth[:, 1], truth[:, 2], "-", alpha=0.8, label="true pose")
    ax.plot(square[0, 0], square[0, 1], "ko")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Path (cf. seed Fig. 10)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    t = odo[:, 0]
    dt = np.maximum(np.diff(t), 1e-6)
    v = np.hypot(np.diff(odo[:, 1]), np.diff(odo[:, 2])) / dt
    w = np.diff(np.unwrap(odo[:, 3])) / dt
    axv.plot(cmd[:, 0], cmd[:, 1], "-", lw=1, label="commanded v (m/s)")
    axv.plot(t[1:], v, "-", lw=0.8, alpha=0.7, label="odometry v (m/s)")
    axv.plot(cmd[:, 0], cmd[:, 2], "-", lw=1, label="commanded w (rad/s)")
    axv.plot(t[1:], w, "-", lw=0.8, alpha=0.7, label="odometry w (rad/s)")
    axv.set_xlabel("time (s)")
    axv.set_title("Linear and rotational velocity (cf. seed Fig. 11)")
    axv.grid(True, alpha=0.3)
    axv.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def report(result: SquareResult) -> str:
    lines = ["track      final error  heading error  RMS cross-track  max cross-track  time"]
    for name, m in (("odometry", result.odometry), ("true pose", result.truth)):
        if m is not None:
            lines.append(f"{name:<10} {m.final_error_m:>9.3f} m  {m.final_heading_error_rad:>9.3f} rad  "
                         f"{m.rms_cross_track_m:>13.3f} m  {m.max_cross_track_m:>13.3f} m  {m.duration_s:.1f} s")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", choices=("slow", "fast"), default="slow",
                        help="seed Table X column: slow = 0.25 m/s (default), fast = 0.8 m/s")
    parser.add_argument("--mode", choices=MODES, default="smooth", help="motion controller mode (simulated run)")
    parser.add_argument("--side", type=positive_float, default=1.0, help="side in m (default 1)")
    parser.add_argument("--loops", type=positive_int, default=1, help="times round (seed Fig. 10: 4)")
    parser.add_argument("--seed", type=int, default=0, help="simulated robot and room (default 0)")
    parser.add_argument("--calibration", help="simulated robot's calibration file from `mbot calibrate --seed` "
                                              "(default: true motor lines, nominal odometry)")
    parser.add_argument("--live", action="store_true",
                        help="drive the live robot through `mbot motion` on LCM instead of simulating")
    parser.add_argument("--timeout", type=positive_float, default=120.0, help="live: give up after (s)")
    parser.add_argument("--png", type=output_file(".png"), help="save the plots to this PNG")
    from mbot.cli import add_lcm_arguments
    add_lcm_arguments(parser)


def run(args: argparse.Namespace) -> int:
    params = MotionParams.fast(mode=args.mode) if args.preset == "fast" else MotionParams(mode=args.mode)
    if args.live:
        result = drive_live(args.side, args.loops, args.lcm_url, args.channel_prefix, args.timeout)
    else:
        calibration = RobotCalibration.load(args.calibration) if args.calibration else None
        result = drive_simulated(args.side, args.loops, params, args.seed, calibration=calibration)
    print(report(result))
    if args.png:
        speed = f"{params.max_speed_mps:.2f} m/s" if not args.live else "live"
        plot(result, args.png, f"{args.side:g} m square x{args.loops}, {args.mode}, {speed}")
        print(f"wrote {args.png}")
    return 0 if result.trace.reached else 1
