"""Monte Carlo localization: particles moved by the action model, weighted by the sensor model, resampled."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mbot.geometry import Pose
from slam import _kernels
from slam.action_model import ActionModel
from slam.beams import Beams
from slam.kld import KldParams, KldSampler
from slam.mapping import Mapper
from slam.particle_stats import mean_of_best
from slam.sensor_model import SensorModel


@dataclass(frozen=True)
class ParticleFilterParams:
    """Particle count, the start spread, the motion that triggers an update, and the pose estimator.

    `num_particles` None (the default, for every use): the count adapts by KLD sampling between `kld`'s
    min_particles and max_particles (a Gaussian start takes max_particles); a number: that many, always.
    """

    num_particles: int | None = None
    kld: KldParams = KldParams()
    initial_std_xy_m: float = 0.02
    initial_std_theta_rad: float = 0.02
    min_motion_m: float = 0.02            # update when the odometry moved this far ...
    min_rotation_rad: float = 0.02        # ... or turned this much since the last update
    estimate_top_fraction: float = 1.0    # weighted mean over this best fraction of the particles

    def __post_init__(self) -> None:
        if self.num_particles is not None and self.num_particles < 1:
            raise ValueError(f"num_particles must be at least 1, got {self.num_particles}")
        if not 0 < self.estimate_top_fraction <= 1:
            raise ValueError(f"estimate_top_fraction must lie in (0, 1], got {self.estimate_top_fraction}")
        if min(self.initial_std_xy_m, self.initial_std_theta_rad, self.min_motion_m, self.min_rotation_rad) < 0:
            raise ValueError("particle filter spreads and motion thresholds must be non-negative")

    @property
    def adaptive(self) -> bool:
        return self.num_particles is None

    @property
    def start_particles(self) -> int:
        """The count of a fresh start: the fixed count, else the adaptive count's largest."""
        return self.kld.max_particles if self.num_particles is None else self.num_particles


class ParticleFilter:
    """The particle set: `poses` (n, 3) x, y, theta in the map frame and normalised `weights` (n,).

    Each update follows the seed's loop: resample the posterior (low variance, to the fixed count or to KLD
    sampling's for the present set: `next_count`), move every particle by the
    action model, weight it by the sensor model against the map, and estimate the pose. `initialize`
    accepts any particle set, so other initialisations (uniform over free space) build on this class.
    """

    def __init__(self, params: ParticleFilterParams, action_model: ActionModel, sensor_model: SensorModel,
                 rng: np.random.Generator) -> None:
        self.params = params
        self.action_model = action_model
        self.sensor_model = sensor_model
        self.rng = rng
        self.kld = KldSampler(params.kld)
        n = params.start_particles
        self.poses = np.zeros((n, 3), np.float64)
        self.weights = np.full(n, 1.0 / n)
        self.odometry: Pose | None = None   # the odometry pose at the last update
        self.updates = 0

    def initialize(self, poses: np.ndarray, odometry: Pose, weights: np.ndarray | None = None) -> None:
        """Take `poses` ((n, 3)) as the particles, at odometry pose `odometry`; weights default to uniform."""
        poses = np.ascontiguousarray(poses, np.float64)
        if poses.ndim != 2 or poses.shape[1] != 3 or poses.shape[0] < 1:
            raise ValueError(f"poses must be (n, 3) with n >= 1, got {poses.shape}")
        n = poses.shape[0]
        self.poses = poses.copy()
        self.poses[:, 2] = np.remainder(self.poses[:, 2] + np.pi, 2 * np.pi) - np.pi
        if weights is None:
            self.weights = np.full(n, 1.0 / n)
        else:
            self.weights = np.empty(n, np.float64)
            _kernels.normalize_log_weights(np.log(np.asarray(weights, np.float64)), self.weights)
        self.odometry = odometry

    def initialize_gaussian(self, pose: Pose, odometry: Pose) -> None:
        """Particles drawn around `pose` with the configured spread."""
        p = self.params
        noise = self.rng.standard_normal((p.start_particles, 3))
        noise[:, :2] *= p.initial_std_xy_m
        noise[:, 2] *= p.initial_std_theta_rad
        self.initialize(noise + np.array([pose.x, pose.y, pose.theta]), odometry)

    def has_moved(self, odometry: Pose) -> bool:
        """Whether the odometry moved or turned enough since the last update to update again."""
        if self.odometry is None:
            return False
        motion = self.action_model.motion(self.odometry, odometry)
        return (abs(motion.trans) >= self.params.min_motion_m
                or abs(motion.rot1) + abs(motion.rot2) >= self.params.min_rotation_rad)

    def next_count(self, max_particles: int | None = None) -> int:
        """The particle count of the next resampling: the fixed count, or KLD sampling's for the present set
        (at most `max_particles` when given, else the parameters' largest)."""
        if self.params.num_particles is not None:
            return self.params.num_particles
        return self.kld.count(self.poses, self.weights, self.rng, max_particles)

    def resample(self) -> None:
        self.resample_to(self.next_count())

    def resample_to(self, n: int) -> None:
        """Low-variance resampling to `n` equally weighted particles."""
        indices = np.empty(n, np.int64)
        _kernels.low_variance_resample(self.weights, float(self.rng.random()), indices)
        self.poses = np.take(self.poses, indices, axis=0)  # a third of the time of self.poses[indices]
        self.weights = np.full(n, 1.0 / n)

    def predict(self, odometry: Pose) -> None:
        """Move every particle by the odometry change since the last update (no resampling, no weighting)."""
        assert self.odometry is not None, "initialize the filter first"
        self.action_model.apply(self.poses, self.action_model.motion(self.odometry, odometry), self.rng)
        self.odometry = odometry

    def weigh(self, beams: Beams, world_map: Mapper) -> None:
        log_weights = self.sensor_model.log_weights(self.poses, beams, world_map)
        _kernels.normalize_log_weights(log_weights + np.log(self.weights), self.weights)

    def update(self, odometry: Pose, beams: Beams, world_map: Mapper) -> Pose:
        """One full filter step on the mapper's map; returns the pose estimate at the time of `odometry`."""
        self.resample()
        self.predict(odometry)
        self.weigh(beams, world_map)
        self.updates += 1
        return self.estimate(odometry.utime)

    def estimate(self, utime: int = 0) -> Pose:
        """Weighted mean position and circular mean heading of the best `estimate_top_fraction` particles."""
        x, y, theta = mean_of_best(self.poses, self.weights, self.params.estimate_top_fraction)
        return Pose(x, y, theta, int(utime))
