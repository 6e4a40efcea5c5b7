"""Localization trials on the simulated robot: from an unknown start, and after a kidnapping (seed II.C.2.b).

A trial puts the headless robot (physics, firmware, lidar, motion controller) in a generated world with
localization-only SLAM on the world's surveyed map (`mbot.robot.sim.survey`) and the `mbot localize` driver, runs
it on the simulated clock and measures what SLAM reports against the truth:

- global: SLAM starts anywhere (`unknown_start`); the robot wanders by the driver until SLAM is localized.
- kidnapping: SLAM starts at the true pose and the robot turns slowly in place; at `kidnap_at_s` the
  particles are moved to a random wrong pose (to the filter the same as carrying the robot away, and
  possible without teleporting the simulated robot); the turning stops once SLAM says it is lost, and the
  driver takes over until SLAM is localized again.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from lcmtypes import pose_xyt_t, slam_status_t
from mbot import channels
from mbot.geometry import Pose, wrap_angle
from mbot.stack.headless import HeadlessParams, HeadlessRobot
from mbot.messages import motor_command_to_msg, pose_from_msg, slam_status_from_msg
from mbot.robot.params import RobotParams
from mbot.runtime import Node, Subscription, Timer
from mbot.robot.sim.robot import SimRobot
from mbot.robot.sim.survey import surveyed_map
from mbot.robot.sim.world import World
from mbot.robot.sim.worlds import make_world
from mbot.stack.nodes import slam_node
from mbot.stack.processes import SlamOptions
from explore.localize import LocalizeDriveNode, LocalizeDriveParams
from slam.global_localization import GlobalLocalizationParams
from slam.node import SlamNode, SlamNodeParams
from slam.particle_filter import ParticleFilterParams
from slam.slam import LOCALIZATION_ONLY, SlamParams


@dataclass(frozen=True)
class TrialParams:
    """One trial. `kidnap_at_s` None: global localization from an unknown start; else a kidnapping then.

    Success: SLAM localized at the end of the trial (which lasts `duration_s` after the start or the
    kidnapping) with the pose within `max_error_m` and `max_error_rad` of the truth.
    """

    world: str = "boxes"
    world_seed: int = 0
    seed: int = 0                           # start pose, robot, lidar, filter and driver draws
    duration_s: float = 30.0
    kidnap_at_s: float | None = None
    min_kidnap_distance_m: float = 1.0      # the wrong pose is at least this far from the truth
    turn_rate_radps: float = 0.5            # turning in place before a kidnapping is noticed
    max_error_m: float = 0.05
    max_error_rad: float = 0.05
    localization: GlobalLocalizationParams = GlobalLocalizationParams()
    filter: ParticleFilterParams = ParticleFilterParams()
    drive: LocalizeDriveParams = LocalizeDriveParams()
    snapshot_times_s: tuple[float, ...] = ()  # keep the particles at these times (since the start or kidnapping)


@dataclass(frozen=True)
class Snapshot:
    """The filter at one moment of a trial: its particles, its estimate and the truth."""

    t_s: float
    poses: np.ndarray
    weights: np.ndarray
    estimate: Pose
    truth: Pose
    mode: str


@dataclass
class TrialResult:
    params: TrialParams
    start: Pose
    localized: bool = False
    localized_after_s: float | None = None  # since the start (or kidnapping): when the final localized spell began
    estimate_right_after_s: float | None = None  # ... when the estimate came within bounds for good
    detected_after_s: float | None = None   # kidnapping: when SLAM reported itself lost
    error_m: float = math.inf
    error_rad: float = math.inf
    recoveries: int = 0
    false_alarms: int = 0                   # kidnappings detected before the real one
    legs: int = 0
    collisions: int = 0
    sim_s: float = 0.0
    wall_s: float = 0.0
    errors: list[tuple[float, float, float]] = field(default_factory=list)  # (t s, m, rad) per SLAM_POSE
    snapshots: list[Snapshot] = field(default_factory=list)
    counts: list[tuple[float, int, bool]] = field(default_factory=list)  # (t s since the start, particles, localized)
    world: World | None = None
    processes: tuple[str, ...] = ()   # the stack's processes it ran (`mbot.stack`)

    @property
    def success(self) -> bool:
        p = self.params
        return self.localized and self.error_m <= p.max_error_m and self.error_rad <= p.max_error_rad

    @property
    def wrongly_localized(self) -> bool:
        """Localized at the end, but not where the robot is: the worst outcome."""
        return self.localized and not self.success


class _Observer(Node):
    """Records SLAM's status changes, the error of every SLAM_POSE against the robot's true pose, and the
    particles at the snapshot times (seconds after `t0_us`, checked every 50 ms)."""

    name = "trial_observer"

    def __init__(self, robot: SimRobot, slam: SlamNode, snapshot_times_s: tuple[float, ...], t0_us: int) -> None:
        super().__init__()
        self.robot, self.slam = robot, slam
        self.t0_us = t0_us
        self.localized: bool | None = None
        self.localized_since_us: int | None = None
        self.lost_at_us: list[int] = []     # when SLAM went from localized to not
        self.counts: list[tuple[int, int, bool]] = []   # per SLAM_STATUS: utime, particles, localized
        self.errors: list[tuple[int, float, float]] = []
        self.due_s = sorted(snapshot_times_s)
        self.snapshots: list[Snapshot] = []

    def subscriptions(self):
        return [Subscription(channels.SLAM_STATUS, slam_status_t, self.on_status),
                Subscription(channels.SLAM_POSE, pose_xyt_t, self.on_pose)]

    def timers(self):
        return [Timer(0.05, self.snapshot)] if self.due_s else []

    def snapshot(self) -> None:
        t_s = (self.now_us() - self.t0_us) / 1e6
        slam = self.slam.slam
        while self.due_s and t_s >= self.due_s[0] and slam is not None and slam.pose is not None:
            self.due_s.pop(0)
            pf = slam.filter
            self.snapshots.append(Snapshot(t_s, pf.poses.copy(), pf.weights.copy(), slam.pose, self.robot.pose,
                                           slam.status(0).mode))

    def on_status(self, msg: slam_status_t) -> None:
        status = slam_status_from_msg(msg)
        if status.localized and not self.localized:
            self.localized_since_us = status.utime
        if not status.localized and self.localized:
            self.lost_at_us.append(status.utime)
        self.localized = status.localized
        self.counts.append((status.utime, status.num_particles, status.localized))

    def on_pose(self, msg: pose_xyt_t) -> None:
        pose = pose_from_msg(msg)
        x, y, theta = self.robot.poses_at(np.array([pose.utime]))[0]
        self.errors.append((pose.utime, math.hypot(pose.x - x, pose.y - y), abs(wrap_angle(pose.theta - theta))))


class _Turner(Node):
    """Turns the robot in place on motor commands while `active`."""

    name = "trial_turner"

    def __init__(self, rate_radps: float) -> None:
        super().__init__()
        self.rate_radps = rate_radps
        self.active = True

    def timers(self):
        return [Timer(0.05, self.tick)]

    def tick(self) -> None:
        if self.active:
            self.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(0.0, self.rate_radps, self.now_us()))


def random_start(world: World, home: Pose, rng: np.random.Generator, margin_m: float = 0.02) -> Pose:
    """A pose the robot can drive to from `home`, uniform over the reachable cell centres, any heading."""
    reach = world.reachable(home, RobotParams().robot_radius_m + margin_m)
    rows, cols = np.nonzero(reach)
    k = int(rng.integers(rows.shape[0]))
    return Pose(world.origin_x_m + (cols[k] + 0.5) * world.meters_per_cell,
                world.origin_y_m + (rows[k] + 0.5) * world.meters_per_cell, float(rng.uniform(-math.pi, math.pi)))


def run_trial(params: TrialParams) -> TrialResult:
    """Run one trial (see the module docstring) and measure it."""
    wall0 = time.perf_counter()
    world, home = make_world(params.world, params.world_seed)
    rng = np.random.default_rng(params.seed)
    start = random_start(world, home, rng)
    kidnap = params.kidnap_at_s is not None
    # `mbot slam --map M [--global]` on the world's surveyed map, with the trial's filter settings
    base = SlamNodeParams(slam=SlamParams(mode=LOCALIZATION_ONLY, filter=params.filter,
                                          global_localization=params.localization),
                          start_pose=start if kidnap else None, particles_published=0)
    slam = slam_node(SlamOptions(global_start=not kidnap, seed=params.seed), base, grid=surveyed_map(world))
    driver = LocalizeDriveNode(replace(params.drive, seed=params.seed))
    result = TrialResult(params, start, world=world)
    with HeadlessRobot(world, start, HeadlessParams(seed=params.seed)) as bot:
        bot.add_process("slam", slam)
        bot.add_process("localize", driver)
        bot.check_needs()
        result.processes = tuple(bot.processes)
        runner = bot.runner
        begin_us = t0 = runner.now_us()
        kidnap_us = t0 + round((params.kidnap_at_s or 0.0) * 1e6)   # snapshot times count from there
        observer = bot.add(_Observer(bot.robot, slam, params.snapshot_times_s, kidnap_us))
        if kidnap:
            assert params.kidnap_at_s is not None
            turner = bot.add(_Turner(params.turn_rate_radps))
            bot.run_for(params.kidnap_at_s)
            result.false_alarms = len(observer.lost_at_us)
            assert slam.slam is not None
            truth = bot.true_pose
            pf = slam.slam.filter
            wrong = next(q for q in (pf.free_space.sample(1, rng)[0] for _ in range(1000))  # type: ignore[attr-defined]
                         if math.hypot(q[0] - truth.x, q[1] - truth.y) >= params.min_kidnap_distance_m)
            pf.initialize_gaussian(Pose(*wrong), pf.odometry)
            t0 = observer.t0_us = runner.now_us()
            runner.run_while(lambda: len(observer.lost_at_us) == result.false_alarms, params.duration_s, step_s=0.05)
            turner.active = False
            if len(observer.lost_at_us) > result.false_alarms:
                result.detected_after_s = (observer.lost_at_us[-1] - t0) / 1e6
        runner.run_until_us(t0 + round(params.duration_s * 1e6))
        result.sim_s = (runner.now_us() - begin_us) / 1e6
        result.collisions = bot.robot.collisions
    status = slam.slam.status(0) if slam.slam is not None else None
    result.localized = bool(status and status.localized)
    result.recoveries = status.recoveries if status else 0
    if result.localized and observer.localized_since_us is not None:
        result.localized_after_s = max(0.0, (observer.localized_since_us - t0) / 1e6)
    result.errors = [((t - t0) / 1e6, e, h) for t, e, h in observer.errors if t >= t0]
    if result.errors:
        _, result.error_m, result.error_rad = result.errors[-1]
        wrong_at = [t for t, e, h in result.errors if e > params.max_error_m or h > params.max_error_rad]
        if not wrong_at:
            result.estimate_right_after_s = 0.0
        elif wrong_at[-1] < result.errors[-1][0]:
            result.estimate_right_after_s = next(t for t, _, _ in result.errors if t > wrong_at[-1])
    result.legs = driver.legs_chosen
    result.counts = [((u - begin_us) / 1e6, n, localized) for u, n, localized in observer.counts]
    result.snapshots = observer.snapshots
    result.wall_s = time.perf_counter() - wall0
    return result
