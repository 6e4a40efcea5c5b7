"""Simulated RPLidar A1 (SPEC sections 3-4): a spinning range finder sampled at a steady rate, each beam cast
from the robot's true pose at the moment it was measured."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mbot.scan import RPLIDAR_MAX_RANGE_M, LidarScan
from mbot.robot.sim.world import World

PosesAt = Callable[[np.ndarray], np.ndarray]   # times (us) -> (n, 3) x, y, theta


@dataclass(frozen=True)
class LidarParams:
    """An RPLidar A1 in its standard scan mode.

    At 115200 baud the standard mode carries at most ~2300 five-byte samples a second, so 2200 samples/s at
    7 rotations/s gives ~314 beams a rotation (SPEC: 5-10 Hz, 290-400 beams).
    """

    rotation_hz: float = 7.0
    rotation_jitter: float = 0.01           # relative sd of each rotation's speed (the motor is not servoed)
    sample_rate_hz: float = 2200.0
    sample_jitter: float = 0.05             # relative sd of each sample interval (irregular beam angles)
    min_range_m: float = 0.15               # at or closer than this the A1 reports no return
    max_range_m: float = RPLIDAR_MAX_RANGE_M
    range_noise_m: float = 0.002            # range noise sd = range_noise_m + range_noise_fraction * range
    range_noise_fraction: float = 0.004
    dropout_probability: float = 0.01       # a beam with no return although something was in range
    quality: int = 47                       # the A1's 6-bit quality of a good return
    mount_x_m: float = 0.0                  # lidar centre in the robot frame (x forward, y left)
    mount_y_m: float = 0.0

    def __post_init__(self) -> None:
        if not (0 < self.rotation_hz < self.sample_rate_hz / 8):
            raise ValueError(f"rotation_hz {self.rotation_hz} must be positive and give at least 8 beams a turn")
        if not 0 < self.min_range_m < self.max_range_m:
            raise ValueError("need 0 < min_range_m < max_range_m")
        if not 0 <= self.quality < 64:
            raise ValueError(f"quality {self.quality} is not a 6-bit value")


@dataclass(frozen=True)
class LidarSamples:
    """Consecutive measurements: angles clockwise in [0, 2 pi) from the lidar's forward, range 0 = no return,
    `starts` marks the first sample of each new rotation (the protocol's S flag)."""

    times_us: np.ndarray      # int64
    angles_rad: np.ndarray    # float64
    ranges_m: np.ndarray      # float64
    qualities: np.ndarray     # uint8, 0 with no return
    starts: np.ndarray        # bool

    def __len__(self) -> int:
        return int(self.times_us.shape[0])


@dataclass(frozen=True)
class _Rotation:
    """The samples of one rotation, planned when it starts: their times, angles and random draws."""

    times_us: np.ndarray
    angles_rad: np.ndarray
    noise: np.ndarray          # standard normal per sample
    uniform: np.ndarray        # uniform [0, 1) per sample, for dropouts
    end_us: float              # when the next rotation starts


class LidarSimulator:
    """Produces the lidar's samples as time goes on; the first call to `samples_until` switches it on.

    Each rotation's sample times, angles and noise are drawn when it starts; the beams are cast when asked
    for, from the robot's pose history, so asking often (a streaming device) or once per rotation (the
    in-process node) gives the same samples.
    """

    def __init__(self, world: World, params: LidarParams = LidarParams(), seed: int = 0) -> None:
        self.world = world
        self.params = params
        self._rng = np.random.default_rng(seed)
        self._rotation: _Rotation | None = None
        self._next_index = 0
        self._next_first_sample_us = 0.0

    @property
    def rotation_end_us(self) -> float | None:
        """When the current rotation ends (None before the lidar is switched on)."""
        return None if self._rotation is None else self._rotation.end_us

    def _plan(self, start_us: float, first_sample_us: float) -> _Rotation:
        p, rng = self.params, self._rng
        period = 1e6 / (p.rotation_hz * max(0.5, 1.0 + p.rotation_jitter * rng.standard_normal()))
        interval = 1e6 / p.sample_rate_hz
        m = math.ceil(1.6 * period / interval) + 2
        steps = interval * np.clip(1.0 + p.sample_jitter * rng.standard_normal(m), 0.5, 1.5)
        times = first_sample_us + np.concatenate([[0.0], np.cumsum(steps[:-1])])
        times = times[times < start_us + period]
        n = times.size
        self._next_first_sample_us = float(times[-1] + steps[n - 1]) if n else first_sample_us
        return _Rotation(np.round(times).astype(np.int64), 2 * math.pi * (times - start_us) / period,
                         rng.standard_normal(n), rng.random(n), start_us + period)

    def samples_until(self, end_us: int, poses_at: PosesAt) -> LidarSamples:
        """Every sample measured after the previous call, up to and including `end_us`."""
        pieces = self._advance(end_us, poses_at)
        if not pieces:
            return _no_samples()
        return pieces[0] if len(pieces) == 1 else _concat(pieces)

    def skip_until(self, end_us: int) -> None:
        """Let the head turn up to `end_us` without measuring (nobody listens, or the motor spins up)."""
        self._advance(end_us, None)

    def _advance(self, end_us: int, poses_at: PosesAt | None) -> list[LidarSamples]:
        if self._rotation is None:
            self._rotation = self._plan(float(end_us), float(end_us))
        pieces = []
        while True:
            rot = self._rotation
            k = int(np.searchsorted(rot.times_us, end_us, side="right"))
            if k > self._next_index:
                if poses_at is not None:
                    pieces.append(self._measure(rot, self._next_index, k, poses_at))
                self._next_index = k
            if k < rot.times_us.size or self._next_first_sample_us > end_us:
                return pieces
            self._rotation = self._plan(rot.end_us, self._next_first_sample_us)
            self._next_index = 0

    def _measure(self, rot: _Rotation, a: int, b: int, poses_at: PosesAt) -> LidarSamples:
        p = self.params
        times, angles = rot.times_us[a:b], rot.angles_rad[a:b]
        poses = poses_at(times)
        theta = poses[:, 2]
        c, s = np.cos(theta), np.sin(theta)
        xs = poses[:, 0] + c * p.mount_x_m - s * p.mount_y_m
        ys = poses[:, 1] + s * p.mount_x_m + c * p.mount_y_m
        true_ranges = self.world.raycast(xs, ys, theta - angles, p.max_range_m)
        returned = (true_ranges > p.min_range_m) & (true_ranges <= p.max_range_m) & (rot.uniform[a:b] >= p.dropout_probability)
        in_range = np.minimum(true_ranges, p.max_range_m)
        noisy = in_range + (p.range_noise_m + p.range_noise_fraction * in_range) * rot.noise[a:b]
        ranges = np.where(returned, np.maximum(noisy, 0.0), 0.0)
        qualities = np.where(returned, p.quality, 0).astype(np.uint8)
        starts = np.zeros(b - a, bool)
        starts[:1] = a == 0
        return LidarSamples(times, angles, ranges, qualities, starts)


_FIELDS = ("times_us", "angles_rad", "ranges_m", "qualities", "starts")


def _no_samples() -> LidarSamples:
    return LidarSamples(np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.zeros(0, np.uint8), np.zeros(0, bool))


def _concat(pieces: list[LidarSamples]) -> LidarSamples:
    return LidarSamples(*(np.concatenate([getattr(piece, name) for piece in pieces]) for name in _FIELDS))


def _slice(samples: LidarSamples, a: int, b: int) -> LidarSamples:
    return LidarSamples(*(getattr(samples, name)[a:b] for name in _FIELDS))


class RotationAssembler:
    """Groups a stream of samples into one LidarScan per complete rotation (utime = its last beam's time)."""

    def __init__(self) -> None:
        self._parts: list[LidarSamples] = []

    def add(self, samples: LidarSamples) -> list[LidarScan]:
        scans = []
        cuts = np.flatnonzero(samples.starts)
        begin = 0
        for cut in cuts:
            if cut > begin:
                self._parts.append(_slice(samples, begin, cut))
            if self._parts:
                scans.append(_to_scan(self._parts))
            self._parts = []
            begin = cut
        if begin < len(samples):
            self._parts.append(_slice(samples, begin, len(samples)))
        return scans


def _to_scan(parts: list[LidarSamples]) -> LidarScan:
    rotation = _concat(parts)
    return LidarScan(int(rotation.times_us[-1]), rotation.ranges_m.astype(np.float32),
                     rotation.angles_rad.astype(np.float32), rotation.times_us.astype(np.int64),
                     rotation.qualities.astype(np.float32))
