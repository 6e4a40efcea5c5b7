"""The simulated MBot: differential-drive physics from motor duty cycles, with encoders, an IMU, slip and
collisions, and the ground-truth pose history the lidar simulator casts its beams from."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mbot.geometry import Pose, wrap_angle
from mbot.robot import RobotParams
from mbot.sim import _kernels
from mbot.sim.encoders import EncoderParams, ticks
from mbot.sim.imu import ImuParams, ImuSample, SimImu
from mbot.sim.motors import MotorParams, MotorTruth, battery_gain, draw_motors
from mbot.sim.slip import SlipParams, slip_fraction
from mbot.sim.world import World


@dataclass(frozen=True)
class SimRobotParams:
    """Everything that makes one simulated robot; the per-robot variations are drawn from the seed."""

    robot: RobotParams = RobotParams()
    motors: MotorParams = MotorParams()
    encoders: EncoderParams = EncoderParams()
    slip: SlipParams = SlipParams()
    imu: ImuParams = ImuParams()
    wheel_diameter_spread: float = 0.003   # relative sd of each wheel's effective rolling diameter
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
    `collisions`. Time is integer microseconds since `start_time_us`.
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
        diameters = geometry.wheel_diameter_m * (1.0 + params.wheel_diameter_spread * rng.standard_normal(2))
        slip_factors = np.clip(rng.normal(1.0, params.slip.wheel_spread, 2), 0.3, 2.0)
        self.left = WheelTruth(motor_left, float(diameters[0]), float(slip_factors[0]))
        self.right = WheelTruth(motor_right, float(diameters[1]), float(slip_factors[1]))
        self.wheel_base_m = geometry.wheel_base_m * float(1.0 + params.wheel_base_spread * rng.standard_normal())
        self.imu = SimImu(params.imu, np.random.default_rng(imu_seed))

        self._x, self._y = float(start_pose.x), float(start_pose.y)
        self._theta = float(start_pose.theta)          # unwrapped
        self._start_theta = self._theta
        self._time_us = int(start_time_us)
        self._duty = (0.0, 0.0)
        self._rim_speed = [0.0, 0.0]                   # m/s at the nominal radius, left and right
        self._wheel_angle = [0.0, 0.0]                 # rad since power-up
        self._body_speed = (0.0, 0.0)                  # true (forward m/s, yaw rad/s) over the last substep
        self._forward_accel = 0.0
        self._driving_s = 0.0
        self.collisions = 0
        self.in_contact = False
        self.stepped = False
        self._radius_m = geometry.robot_radius_m
        self._battery_sags = params.motors.battery_sag_per_s > 0 or params.motors.battery_load_sag > 0
        # Pose history in a linear buffer of twice the kept length, compacted when full: rows are time (us),
        # x, y and unwrapped theta; columns [_history_start, _history_end) are in time order.
        self._history = np.zeros((4, 2 * params.pose_history_len))
        self._history_start = self._history_end = 0
        self._record()

    # ---- state -------------------------------------------------------------------------------------------
    @property
    def time_us(self) -> int:
        return self._time_us

    @property
    def pose(self) -> Pose:
        """The true pose, theta wrapped to (-pi, pi], stamped with the robot's time."""
        return Pose(self._x, self._y, wrap_angle(self._theta), self._time_us)

    @property
    def heading_change_rad(self) -> float:
        """True rotation since power-up, unwrapped (what a perfect gyro would integrate)."""
        return self._theta - self._start_theta

    @property
    def duty(self) -> tuple[float, float]:
        return self._duty

    @property
    def wheel_speeds_mps(self) -> tuple[float, float]:
        """(left, right) rim speeds at the nominal wheel radius, as the encoders see them."""
        return self._rim_speed[0], self._rim_speed[1]

    @property
    def body_velocity(self) -> tuple[float, float]:
        """True (forward m/s, counter-clockwise rad/s) over the floor, slip and walls included."""
        return self._body_speed

    @property
    def encoder_ticks(self) -> tuple[int, int]:
        """(left, right) cumulative integer ticks, positive when that wheel drives the robot forward."""
        enc = self.params.encoders
        return ticks(enc, self._wheel_angle[0]), ticks(enc, self._wheel_angle[1])

    def true_calibration(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """((slope, intercept) left, (slope, intercept) right) that a perfect duty-speed calibration finds
        when it converts ticks to speed with RobotParams (so a wrong tick count shows up in the slope)."""
        scale = self.params.robot.ticks_per_wheel_rev / self.params.encoders.ticks_per_wheel_rev
        return tuple((w.motor.slope_duty_per_mps * scale, w.motor.intercept_duty)  # type: ignore[return-value]
                     for w in (self.left, self.right))

    def imu_sample(self) -> ImuSample:
        """A reading of the IMU now."""
        v, w = self._body_speed
        return self.imu.sample(self._time_us, self.heading_change_rad, w, self._theta, self._forward_accel, v * w)

    # ---- commands ----------------------------------------------------------------------------------------
    def set_duty(self, left: float, right: float) -> None:
        """Motor duty cycles, clipped to [-1, 1]; a non-finite duty counts as 0 (the board would refuse it)."""
        def clean(d: float) -> float:
            d = float(d)
            return min(1.0, max(-1.0, d)) if math.isfinite(d) else 0.0
        self._duty = (clean(left), clean(right))

    def step(self, dt_s: float) -> None:
        """Advance the physics by dt_s seconds (rounded to whole microseconds) in substeps."""
        dt_us = round(dt_s * 1e6)
        if dt_us <= 0:
            return
        self.stepped = True
        max_us = max(1, round(self.params.max_substep_s * 1e6))
        n = -(-dt_us // max_us)
        base, extra = divmod(dt_us, n)
        for k in range(n):
            sub_us = base + (1 if k < extra else 0)
            self._substep(sub_us * 1e-6)
            self._time_us += sub_us
            self._record()

    def restart_clock(self, time_us: int) -> None:
        """Set the robot's clock before its first step (so its times match the runner hosting it)."""
        if self.stepped:
            raise RuntimeError("the robot's clock can only be set before its first step")
        self._time_us = int(time_us)
        self._history_start = self._history_end = 0
        self._record()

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

    def _record(self) -> None:
        h = self._history
        if self._history_end == h.shape[1]:
            keep = self.params.pose_history_len - 1
            h[:, :keep] = h[:, self._history_end - keep:self._history_end]
            self._history_start, self._history_end = 0, keep
        i = self._history_end
        h[0, i] = self._time_us
        h[1, i] = self._x
        h[2, i] = self._y
        h[3, i] = self._theta
        self._history_end = i + 1
        if self._history_end - self._history_start > self.params.pose_history_len:
            self._history_start += 1

    # ---- physics -----------------------------------------------------------------------------------------
    def _substep(self, dt: float) -> None:
        params, world = self.params, self.world
        x, y, theta = self._x, self._y, self._theta
        base = self.wheel_base_m
        duty_l, duty_r = self._duty
        gain = 1.0
        if self._battery_sags:
            gain = battery_gain(params.motors, self._driving_s, 0.5 * (abs(duty_l) + abs(duty_r)))
        if duty_l or duty_r:
            self._driving_s += dt
        if world.patches:   # the floor under each wheel's contact point (left wheel on the robot's +y side)
            c, s = math.cos(theta), math.sin(theta)
            surface_l = world.surface_at(x - 0.5 * s * base, y + 0.5 * c * base)
            surface_r = world.surface_at(x + 0.5 * s * base, y - 0.5 * c * base)
        else:
            surface_l = surface_r = world.base_surface

        left, right, speed = self.left, self.right, self._rim_speed
        new_l, rolled_l = left.motor.advance(speed[0], duty_l, surface_l.motor_gain * gain, dt)
        new_r, rolled_r = right.motor.advance(speed[1], duty_r, surface_r.motor_gain * gain, dt)
        accel_l, accel_r = (new_l - speed[0]) / dt, (new_r - speed[1]) / dt
        speed[0], speed[1] = new_l, new_r
        to_angle = 2.0 / params.robot.wheel_diameter_m
        self._wheel_angle[0] += rolled_l * to_angle
        self._wheel_angle[1] += rolled_r * to_angle
        ground_l = rolled_l * left.diameter_m * to_angle * 0.5
        ground_r = rolled_r * right.diameter_m * to_angle * 0.5
        turn_rate = (ground_r - ground_l) / (base * dt)
        ground_l *= 1.0 - slip_fraction(params.slip, surface_l, left.slip_factor, accel_l, turn_rate)
        ground_r *= 1.0 - slip_fraction(params.slip, surface_r, right.slip_factor, accel_r, turn_rate)

        distance = 0.5 * (ground_l + ground_r)
        dtheta = (ground_r - ground_l) / base
        half = 0.5 * dtheta
        chord = distance * (math.sin(half) / half if abs(half) > 1e-9 else 1.0 - half * half / 6.0)
        moved = self._move_to(x + chord * math.cos(theta + half), y + chord * math.sin(theta + half))
        speed_now = (moved if distance >= 0 else -moved) / dt
        self._forward_accel = (speed_now - self._body_speed[0]) / dt
        self._body_speed = (speed_now, dtheta / dt)
        self._theta = theta + dtheta

    def _move_to(self, nx: float, ny: float) -> float:
        """Translate toward (nx, ny), stopping at the first wall in the way; returns the distance moved."""
        x, y = self._x, self._y
        if self._disc_is_free(nx, ny):
            self._x, self._y = nx, ny
            self.in_contact = False
            return math.hypot(nx - x, ny - y)
        if not self.in_contact:
            self.collisions += 1
            self.in_contact = True
        lo, hi = 0.0, 1.0 / 32                # pushing against the wall: usually not even 1/32 of the move fits
        if self._disc_is_free(x + hi * (nx - x), y + hi * (ny - y)):
            lo, hi = hi, 1.0
            for _ in range(8):                # bisect the largest free share of the move
                mid = 0.5 * (lo + hi)
                if self._disc_is_free(x + mid * (nx - x), y + mid * (ny - y)):
                    lo = mid
                else:
                    hi = mid
        self._x, self._y = x + lo * (nx - x), y + lo * (ny - y)
        return lo * math.hypot(nx - x, ny - y)

    def _disc_is_free(self, x: float, y: float) -> bool:
        world = self.world
        return not _kernels.disc_hits_wall(world.walls, world.origin_x_m, world.origin_y_m, world.meters_per_cell,
                                           x, y, self._radius_m)
