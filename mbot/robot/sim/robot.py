"""The simulated MBot: differential-drive physics from motor duty cycles, with encoders, an IMU, slip and
collisions, and the ground-truth pose history the lidar simulator casts its beams from."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mbot.geometry import Pose, wrap_angle
from mbot.robot.params import RobotParams
from mbot.robot.sim import _kernels
from mbot.robot.sim.encoders import EncoderParams, ticks
from mbot.robot.sim.imu import ImuParams, ImuSample, SimImu
from mbot.robot.sim.motors import MotorParams, MotorTruth, draw_motors
from mbot.robot.sim.slip import SlipParams
from mbot.robot.sim.world import Surface, World


@dataclass(frozen=True)
class SimRobotParams:
    """Everything that makes one simulated robot; the per-robot variations are drawn from the seed."""

    robot: RobotParams = RobotParams()
    motors: MotorParams = MotorParams()
    encoders: EncoderParams = EncoderParams()
    slip: SlipParams = SlipParams()
    imu: ImuParams = ImuParams()
    wheel_diameter_bias: float = 0.008     # relative sd of the robot's effective rolling diameter (both wheels:
                                           # tyres under load, worn treads), what odometry distances err by
    wheel_diameter_spread: float = 0.001   # relative sd of the difference between its two wheels (what veers)
    wheel_base_spread: float = 0.005       # relative sd of the effective wheel base (contact patch width)
    max_substep_s: float = 0.002           # physics integration step; `step` splits longer intervals
    pose_history_len: int = 8192           # poses kept for the lidar (one per substep: 16 s at 2 ms)


@dataclass(frozen=True)
class WheelTruth:
    """What a perfect measurement of one wheel would find."""

    motor: MotorTruth
    diameter_m: float        # effective rolling diameter
    slip_factor: float       # this wheel's multiplier on slip


class SimRobot:
    """A two-wheel differential-drive robot (a disc of `robot_radius_m`) moving in a World.

    Call `set_duty` and `step(dt_s)`; read `pose` (ground truth), `encoder_ticks`, `imu_sample()`,
    `collisions`. Time is integer microseconds since `start_time_us`. The physics runs in a numba kernel
    (`_kernels.integrate_motion`) on a state vector; this class holds the robot's truths and its history.
    """

    def __init__(self, world: World, params: SimRobotParams = SimRobotParams(), start_pose: Pose = Pose(0.0, 0.0, 0.0),
                 seed: int = 0, start_time_us: int = 0) -> None:
        geometry = params.robot
        world.check_start(start_pose, geometry.robot_radius_m)
        if params.max_substep_s <= 0 or params.pose_history_len < 2:
            raise ValueError("max_substep_s must be positive and pose_history_len at least 2")
        self.world = world
        self.params = params
        body_seed, imu_seed = np.random.SeedSequence(seed).spawn(2)
        rng = np.random.default_rng(body_seed)
        motor_left, motor_right = draw_motors(params.motors, rng)
        common = 1.0 + params.wheel_diameter_bias * rng.standard_normal()
        diameters = geometry.wheel_diameter_m * common * (1.0 + params.wheel_diameter_spread * rng.standard_normal(2))
        slip_factors = np.clip(rng.normal(1.0, params.slip.wheel_spread, 2), 0.3, 2.0)
        self.left = WheelTruth(motor_left, float(diameters[0]), float(slip_factors[0]))
        self.right = WheelTruth(motor_right, float(diameters[1]), float(slip_factors[1]))
        self.wheel_base_m = geometry.wheel_base_m * float(1.0 + params.wheel_base_spread * rng.standard_normal())
        self.imu = SimImu(params.imu, np.random.default_rng(imu_seed))

        # the kernel's inputs, as plain arrays
        self._wheels = np.array([[w.motor.slope_duty_per_mps, w.motor.intercept_duty, w.motor.time_constant_s,
                                  w.diameter_m, w.slip_factor] for w in (self.left, self.right)])
        m = params.motors
        self._body = np.array([geometry.wheel_diameter_m, self.wheel_base_m, geometry.robot_radius_m,
                               m.battery_sag_per_s, m.battery_load_sag, m.min_battery_gain])
        sp = params.slip
        self._slip = np.array([sp.accel_slip_per_mps2, sp.turn_slip_at_ref, sp.turn_ref_radps, sp.max_slip])
        self._patches = np.array([[p.x_min_m, p.y_min_m, p.x_max_m, p.y_max_m, *_surface_row(p.surface)]
                                  for p in world.patches]).reshape(-1, 7)
        self._base_surface = np.array(_surface_row(world.base_surface))
        self._state = np.zeros(_kernels.STATE_SIZE)
        self._state[[_kernels.X, _kernels.Y, _kernels.THETA]] = start_pose.x, start_pose.y, start_pose.theta
        self._start_theta = float(start_pose.theta)
        self._time_us = int(start_time_us)
        self.stepped = False
        self._one_substep, self._one_pose = np.zeros(1), np.zeros((1, 3))
        # Pose history in a linear buffer of twice the kept length, compacted when full: rows are time (us),
        # x, y and unwrapped theta; columns [_history_start, _history_end) are in time order.
        self._history = np.zeros((4, 2 * params.pose_history_len))
        self._history_start = self._history_end = 0
        self._record(np.array([float(self._time_us)]), self._state[None, [_kernels.X, _kernels.Y, _kernels.THETA]])

    # ---- state -------------------------------------------------------------------------------------------
    @property
    def time_us(self) -> int:
        return self._time_us

    @property
    def pose(self) -> Pose:
        """The true pose, theta wrapped to (-pi, pi], stamped with the robot's time."""
        s = self._state
        return Pose(float(s[_kernels.X]), float(s[_kernels.Y]), wrap_angle(float(s[_kernels.THETA])), self._time_us)

    @property
    def heading_change_rad(self) -> float:
        """True rotation since power-up, unwrapped (what a perfect gyro would integrate)."""
        return float(self._state[_kernels.THETA]) - self._start_theta

    @property
    def duty(self) -> tuple[float, float]:
        return float(self._state[_kernels.DUTY_L]), float(self._state[_kernels.DUTY_R])

    @property
    def wheel_speeds_mps(self) -> tuple[float, float]:
        """(left, right) rim speeds at the nominal wheel radius, as the encoders see them."""
        return float(self._state[_kernels.SPEED_L]), float(self._state[_kernels.SPEED_R])

    @property
    def body_velocity(self) -> tuple[float, float]:
        """True (forward m/s, counter-clockwise rad/s) over the floor, slip and walls included."""
        return float(self._state[_kernels.BODY_V]), float(self._state[_kernels.BODY_W])

    @property
    def collisions(self) -> int:
        """Contacts with a wall so far (pushing against one for a while counts once)."""
        return int(self._state[_kernels.COLLISIONS])

    @property
    def in_contact(self) -> bool:
        """Whether the last substep's move was stopped by a wall."""
        return bool(self._state[_kernels.IN_CONTACT])

    @property
    def encoder_ticks(self) -> tuple[int, int]:
        """(left, right) cumulative integer ticks, positive when that wheel drives the robot forward."""
        enc = self.params.encoders
        return ticks(enc, float(self._state[_kernels.ANGLE_L])), ticks(enc, float(self._state[_kernels.ANGLE_R]))

    def true_calibration(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """((slope, intercept) left, (slope, intercept) right) that a perfect duty-speed calibration finds
        when it converts ticks to speed with RobotParams (so a wrong tick count shows up in the slope)."""
        scale = self.params.robot.ticks_per_wheel_rev / self.params.encoders.ticks_per_wheel_rev
        return tuple((w.motor.slope_duty_per_mps * scale, w.motor.intercept_duty)  # type: ignore[return-value]
                     for w in (self.left, self.right))

    def imu_sample(self) -> ImuSample:
        """A reading of the IMU now."""
        s = self._state
        v, w = float(s[_kernels.BODY_V]), float(s[_kernels.BODY_W])
        return self.imu.sample(self._time_us, self.heading_change_rad, w, float(s[_kernels.THETA]),
                               float(s[_kernels.ACCEL]), v * w)

    # ---- commands ----------------------------------------------------------------------------------------
    def set_duty(self, left: float, right: float) -> None:
        """Motor duty cycles, clipped to [-1, 1]; a non-finite duty counts as 0 (the board would refuse it)."""
        def clean(d: float) -> float:
            d = float(d)
            return min(1.0, max(-1.0, d)) if math.isfinite(d) else 0.0
        self._state[_kernels.DUTY_L] = clean(left)
        self._state[_kernels.DUTY_R] = clean(right)

    def step(self, dt_s: float) -> None:
        """Advance the physics by dt_s seconds (rounded to whole microseconds) in equal substeps."""
        dt_us = round(dt_s * 1e6)
        if dt_us <= 0:
            return
        self.stepped = True
        max_us = max(1, round(self.params.max_substep_s * 1e6))
        n = -(-dt_us // max_us)
        if n == 1:                                    # the usual case: reuse the buffers
            sub_s, poses = self._one_substep, self._one_pose
            sub_s[0] = dt_us * 1e-6
        else:
            base, extra = divmod(dt_us, n)
            sub_s = np.full(n, base * 1e-6)
            sub_s[:extra] += 1e-6
            poses = np.empty((n, 3))
        world = self.world
        _kernels.integrate_motion(self._state, self._wheels, self._body, self._slip, self._patches,
                                  self._base_surface, world.walls, world.origin_x_m, world.origin_y_m,
                                  world.meters_per_cell, sub_s, poses)
        if n == 1:
            self._time_us += dt_us
            self._record_one(poses[0])
        else:
            base, extra = divmod(dt_us, n)
            ends = self._time_us + base * np.arange(1, n + 1) + np.minimum(np.arange(1, n + 1), extra)
            self._record(ends.astype(np.float64), poses)
            self._time_us += dt_us

    def restart_clock(self, time_us: int) -> None:
        """Set the robot's clock before its first step (so its times match the runner hosting it)."""
        if self.stepped:
            raise RuntimeError("the robot's clock can only be set before its first step")
        self._time_us = int(time_us)
        self._history_start = self._history_end = 0
        self._record(np.array([float(self._time_us)]), self._state[None, [_kernels.X, _kernels.Y, _kernels.THETA]])

    # ---- pose history ------------------------------------------------------------------------------------
    def poses_at(self, times_us: np.ndarray) -> np.ndarray:
        """(n, 3) true x, y, unwrapped theta at the given times, interpolated between physics substeps;
        times before the kept history get its oldest pose, times after it the current pose."""
        h = self._history[:, self._history_start:self._history_end]
        t = np.asarray(times_us, np.float64)
        if t.size == 0:
            return np.zeros((0, 3))
        lo = max(0, int(np.searchsorted(h[0], t.min(), side="right")) - 1)   # only the window that matters
        hi = int(np.searchsorted(h[0], t.max(), side="left")) + 1
        window = h[:, lo:hi]
        return np.stack([np.interp(t, window[0], window[k]) for k in (1, 2, 3)], axis=1)

    def _record_one(self, pose: np.ndarray) -> None:
        """Append the pose at the current time (the common one-substep step, without array slicing)."""
        h = self._history
        if self._history_end == h.shape[1]:
            self._record(np.array([float(self._time_us)]), pose[None, :])
            return
        end = self._history_end
        h[0, end] = self._time_us
        h[1, end] = pose[0]
        h[2, end] = pose[1]
        h[3, end] = pose[2]
        self._history_end = end + 1
        if end + 1 - self._history_start > self.params.pose_history_len:
            self._history_start += 1

    def _record(self, times_us: np.ndarray, poses: np.ndarray) -> None:
        h, keep = self._history, self.params.pose_history_len
        n = min(len(times_us), keep)
        times_us, poses = times_us[-n:], poses[-n:]
        if self._history_end + n > h.shape[1]:
            kept = min(keep - n, self._history_end - self._history_start)
            h[:, :kept] = h[:, self._history_end - kept:self._history_end]
            self._history_start, self._history_end = 0, kept
        end = self._history_end
        h[0, end:end + n] = times_us
        h[1:, end:end + n] = poses.T
        self._history_end = end + n
        self._history_start = max(self._history_start, self._history_end - keep)


def _surface_row(surface: Surface) -> tuple[float, float, float]:
    return surface.motor_gain, surface.slip_fraction, surface.slip_scale
