"""Simulated MPU-9250-like IMU: a gyro with bias, bias drift and white noise, the integrated heading its
motion processor reports in `tb_angles[2]`, and plausible accelerometer, magnetometer and temperature."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mbot.geometry import wrap_angle

GRAVITY_MPS2 = 9.80665


@dataclass(frozen=True)
class ImuParams:
    """Noise and bias of the IMU; the bias is what remains after the board's start-up gyro calibration."""

    gyro_bias_sd_radps: float = 0.001            # per-axis bias drawn at power-up (~0.06 deg/s)
    gyro_bias_walk_radps_per_sqrt_s: float = 2e-5  # bias random walk (drift)
    gyro_noise_sd_radps: float = 0.003           # white noise on each gyro sample
    heading_walk_rad_per_sqrt_s: float = 2e-4    # angle random walk of the integrated heading
    accel_noise_sd_mps2: float = 0.03
    mag_field_ut: tuple[float, float, float] = (22.0, 0.0, -45.0)  # Earth's field in the world frame, uT
    mag_noise_sd_ut: float = 0.6
    temp_c: float = 31.0
    temp_noise_sd_c: float = 0.05


@dataclass(frozen=True)
class ImuSample:
    """One IMU reading in the body frame (x forward, y left, z up)."""

    gyro_radps: tuple[float, float, float]
    accel_mps2: tuple[float, float, float]
    mag_ut: tuple[float, float, float]
    tb_angles_rad: tuple[float, float, float]
    temp_c: float


class SimImu:
    """Integrates the true heading change plus the gyro's bias and noise, as the IMU's processor does.

    `sample` is called with the robot's true motion; everything between two samples is integrated exactly
    (the bias is held over the interval, then random-walks), so the reading rate does not change the drift.
    """

    def __init__(self, params: ImuParams, rng: np.random.Generator) -> None:
        self.params = params
        self._rng = rng
        self.bias_radps: tuple[float, float, float] = tuple(rng.normal(0.0, params.gyro_bias_sd_radps, 3).tolist())
        self._heading_error_rad = 0.0
        self._last_us: int | None = None

    def sample(self, time_us: int, heading_change_rad: float, yaw_rate_radps: float, heading_rad: float,
               forward_accel_mps2: float, lateral_accel_mps2: float) -> ImuSample:
        """A reading at `time_us`; `heading_change_rad` is the true unwrapped rotation since power-up."""
        p = self.params
        z = self._rng.standard_normal(14).tolist()     # one draw for all of this sample's noise
        bias = self.bias_radps
        if self._last_us is not None and time_us > self._last_us:
            dt = (time_us - self._last_us) * 1e-6
            walk = p.gyro_bias_walk_radps_per_sqrt_s * math.sqrt(dt)
            self._heading_error_rad += bias[2] * dt + p.heading_walk_rad_per_sqrt_s * math.sqrt(dt) * z[0]
            bias = self.bias_radps = (bias[0] + walk * z[1], bias[1] + walk * z[2], bias[2] + walk * z[3])
        if self._last_us is None or time_us > self._last_us:
            self._last_us = time_us
        gx, gy, gz = (bias[k] + p.gyro_noise_sd_radps * z[4 + k] for k in range(3))
        ax, ay, az = (p.accel_noise_sd_mps2 * v for v in z[7:10])
        mx, my, mz = (p.mag_noise_sd_ut * v for v in z[10:13])
        bx, by, bz = p.mag_field_ut
        c, s = math.cos(heading_rad), math.sin(heading_rad)
        return ImuSample(
            gyro_radps=(gx, gy, gz + yaw_rate_radps),
            accel_mps2=(ax + forward_accel_mps2, ay + lateral_accel_mps2, az + GRAVITY_MPS2),
            mag_ut=(mx + c * bx + s * by, my - s * bx + c * by, mz + bz),
            tb_angles_rad=(0.0, 0.0, wrap_angle(heading_change_rad + self._heading_error_rad)),
            temp_c=p.temp_c + p.temp_noise_sd_c * z[13],
        )
