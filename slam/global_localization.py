"""Localization on a given map from an unknown start (seed II.C.2.b), and recovery from a kidnapped robot.

`RelocalizingFilter` is the particle filter of localization-only SLAM. It is in one of two states:

- global (not localized): particles spread over the map's free space. The first scan scores many more
  uniform candidates than are kept and the best survive; the scan likelihoods are tempered (scaled down)
  so that the particle set narrows over several scans instead of collapsing onto the first good-looking
  place; after each resampling the particles are jittered a little (roughening) so that a cluster near the
  truth can settle onto it; the estimate is that of the heaviest cluster (or, as in the seed, the mean of
  the best fifth). When the spread of the weighted particle set stays under the thresholds for a few
  updates, the filter is localized: fewer particles, full likelihoods, the plain filter's estimate.
- tracking (localized): the ordinary particle filter, plus a kidnapping detector. The scan fit (log of the
  mean particle likelihood, per beam) is averaged over a short and a long horizon (AMCL's w_fast and
  w_slow, here on logarithms); when the short average stays well below the long one for several updates,
  the robot is not where the particles are: they are spread over the map again (global state).
  Or (`recovery="augmented"`) the augmented MCL of Probabilistic Robotics (Table 8.3) as AMCL has it: the
  per-beam mean likelihood exp(fit) is averaged with rates alpha_slow and alpha_fast, and each resampling
  draws a share max(0, 1 - w_fast / w_slow) of the particles uniformly over the free space instead (both
  averages restart after an injection, as in AMCL); the filter stays in the tracking state.

With an adaptive particle count (`ParticleFilterParams.num_particles` None), KLD sampling sizes every
resampling: between `kld.min_particles` and `kld.max_particles` while tracking, up to `global_particles`
while global.

With no given map (full SLAM) a kidnapped robot cannot be recovered in general: the map is built from the
very poses that went wrong. So only localization-only SLAM uses this filter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.slam_status import GLOBAL, TRACKING, SlamStatus
from slam.action_model import ActionModel
from slam.beams import Beams
from slam.free_space import FreeSpace
from slam.particle_filter import ParticleFilter, ParticleFilterParams
from slam.particle_stats import Spread, densest_cluster, mean_of_best, spread
from slam.sensor_model import SensorModel, SensorModelParams

ESTIMATORS = ("cluster", "best_fraction")
DETECTOR = "detector"      # kidnapping: a lasting collapse of the scan fit re-spreads the particles (global state)
AUGMENTED = "augmented"    # kidnapping: random particles injected as the short-term fit falls below the long-term
RECOVERIES = (DETECTOR, AUGMENTED)


@dataclass(frozen=True)
class GlobalLocalizationParams:
    """Global localization and kidnapping recovery (localization-only SLAM).

    `unknown_start`: spread the particles over the map at the first scan (`mbot slam --map F --global`).
    The seed judged convergence by a particle variance below 0.1; here the position and heading spreads
    (see `particle_stats.Spread`) must stay below their thresholds for `converged_updates` updates.
    """

    unknown_start: bool = False
    recover_kidnapping: bool = True
    global_particles: int = 5000             # particles while global (tracking uses ParticleFilterParams')
    candidates_per_particle: int = 10        # a spread scores this many uniform candidates per particle kept
    min_clearance_m: float = 0.075           # particles only where the robot's centre could be (FreeSpace)
    sigma_hit_m: float = 0.1                 # the likelihood field while global: wider than when tracking ...
    max_distance_m: float = 0.5
    log_weight_scale: float = 0.1            # ... and its log-likelihoods multiplied by this
    min_motion_m: float = 0.1                # while global, update after this much motion (as AMCL's defaults
    min_rotation_rad: float = 0.3            # do): scans from one spot repeat their evidence, not add to it
    resample_below_ess: float = 0.5          # while global, resample only below this effective sample size
    roughen_xy_m: float = 0.01               # jitter after each resampling while global
    roughen_theta_rad: float = 0.01
    spread_outlier_share: float = 0.01       # the spread leaves out the farthest particles holding this weight
    converged_position_m: float = 0.05
    converged_heading_rad: float = 0.05
    converged_updates: int = 3
    min_travel_m: float = 0.5                # ... and the robot must have driven this far while global: a
                                             # turn in place shows no new view, and look-alike places fool it
    estimator: str = "cluster"               # or "best_fraction", the seed's mean of the best particles
    best_fraction: float = 0.2
    cluster_radius_m: float = 0.2
    cluster_radius_rad: float = 0.3
    cluster_candidates: int = 50
    fit_short_rate: float = 0.3              # weight of each new scan fit in the short-term average
    fit_long_rate: float = 0.02              # ... and in the long-term one
    kidnap_drop: float = 0.5                 # short average this far (log-likelihood per beam) below the long
    kidnap_updates: int = 5                  # ... for this many updates in a row: kidnapped
    recovery: str = DETECTOR                 # or AUGMENTED (see the module docstring)
    alpha_slow: float = 0.001                # augmented MCL's averaging rates (AMCL's recommended values)
    alpha_fast: float = 0.1

    def __post_init__(self) -> None:
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"estimator must be one of {', '.join(ESTIMATORS)}, got '{self.estimator}'")
        if self.recovery not in RECOVERIES:
            raise ValueError(f"recovery must be one of {', '.join(RECOVERIES)}, got '{self.recovery}'")
        if not 0 < self.alpha_slow < self.alpha_fast <= 1:
            raise ValueError("need 0 < alpha_slow < alpha_fast <= 1")
        if self.global_particles < 1 or self.candidates_per_particle < 1:
            raise ValueError("global_particles and candidates_per_particle must be at least 1")
        if not 0 < self.best_fraction <= 1:
            raise ValueError(f"best_fraction must lie in (0, 1], got {self.best_fraction}")
        if not (0 < self.fit_long_rate <= self.fit_short_rate <= 1):
            raise ValueError("need 0 < fit_long_rate <= fit_short_rate <= 1")
        if not 0 <= self.spread_outlier_share < 1:
            raise ValueError(f"spread_outlier_share must lie in [0, 1), got {self.spread_outlier_share}")
        if not 0 < self.resample_below_ess <= 1:
            raise ValueError(f"resample_below_ess must lie in (0, 1], got {self.resample_below_ess}")
        if not 0 < self.log_weight_scale <= 1:
            raise ValueError(f"log_weight_scale must lie in (0, 1], got {self.log_weight_scale}")
        if min(self.converged_updates, self.kidnap_updates, self.cluster_candidates) < 1:
            raise ValueError("converged_updates, kidnap_updates and cluster_candidates must be at least 1")
        if min(self.min_clearance_m, self.roughen_xy_m, self.roughen_theta_rad, self.kidnap_drop,
               self.min_travel_m) < 0:
            raise ValueError("clearance, roughening, kidnap_drop and min_travel_m must be non-negative")
        if not (self.converged_position_m > 0 and self.converged_heading_rad > 0
                and self.cluster_radius_m > 0 and self.cluster_radius_rad > 0):
            raise ValueError("convergence thresholds and cluster radii must be positive")


def global_sensor_params(tracking: SensorModelParams, params: GlobalLocalizationParams) -> SensorModelParams:
    """The sensor model while global: the tracking one with the wider likelihood field.

    Wider, so that candidates a few centimetres off the truth still score well (the first scan need not
    land a candidate exactly), and so that the half-cell offset between a wall face and the centres of the
    cells that hold it, which the narrow field scores as a misfit, cannot outweigh real differences
    between similar-looking places.
    """
    return replace(tracking, sigma_hit_m=params.sigma_hit_m, max_distance_m=params.max_distance_m)


class ScanFitMonitor:
    """Short- and long-term averages of the scan fit; says when the short one has collapsed below the long.

    AMCL keeps w_fast and w_slow, averages of the mean particle likelihood, and injects random particles in
    proportion to 1 - w_fast / w_slow. Here the averages are of its logarithm per beam (so a scan with few
    returns counts like one with many), and a collapse that lasts is answered at once by a full re-spread.
    """

    def __init__(self, short_rate: float, long_rate: float, drop: float, updates: int) -> None:
        self.short_rate, self.long_rate, self.drop, self.updates = short_rate, long_rate, drop, updates
        self.short: float | None = None
        self.long: float | None = None
        self.low_updates = 0

    def reset(self, fit: float | None = None) -> None:
        self.short = self.long = fit
        self.low_updates = 0

    def add(self, fit: float) -> bool:
        """Take one update's fit; True when the short average has been collapsed for long enough."""
        if self.short is None or self.long is None:
            self.reset(fit)
            return False
        self.short += self.short_rate * (fit - self.short)
        self.long += self.long_rate * (fit - self.long)
        self.low_updates = self.low_updates + 1 if self.short < self.long - self.drop else 0
        return self.low_updates >= self.updates


def scan_fit(log_likelihoods: np.ndarray, beams_scored: int) -> float:
    """Log of the mean particle likelihood of one scan, per scored beam."""
    top = float(np.max(log_likelihoods))
    mean = top + math.log(float(np.mean(np.exp(log_likelihoods - top))))
    return mean / max(1, beams_scored)


class _Scores:
    """The filter's sensor model: the tracking model when localized, else the global one with its
    log-weights scaled by `global_scale`. Keeps the unscaled log-likelihoods of the last call."""

    def __init__(self, tracking: SensorModel, global_model: SensorModel, global_scale: float) -> None:
        self.tracking, self.global_model, self.global_scale = tracking, global_model, global_scale
        self.localized = True
        self.last: np.ndarray | None = None

    @property
    def model(self) -> SensorModel:
        return self.tracking if self.localized else self.global_model

    def log_weights(self, poses: np.ndarray, beams: Beams, *map_args) -> np.ndarray:
        self.last = self.model.log_weights(poses, beams, *map_args)
        return self.last if self.localized else self.last * self.global_scale


class RelocalizingFilter(ParticleFilter):
    """The particle filter of localization-only SLAM on the fixed map `grid` (see the module docstring).

    It starts localized (tracking a Gaussian start, as `ParticleFilter`) unless `start_global` is called.
    """

    def __init__(self, params: ParticleFilterParams, global_params: GlobalLocalizationParams,
                 action_model: ActionModel, sensor_model: SensorModel, global_sensor_model: SensorModel,
                 rng: np.random.Generator, grid: OccupancyGrid) -> None:
        self._scores = _Scores(sensor_model, global_sensor_model, global_params.log_weight_scale)
        super().__init__(params, action_model, self._scores, rng)
        self.global_params = global_params
        self.free_space = FreeSpace(grid, global_params.min_clearance_m)
        g = global_params
        self.monitor = ScanFitMonitor(g.fit_short_rate, g.fit_long_rate, g.kidnap_drop, g.kidnap_updates)
        self.localized = True
        self.recoveries = 0
        self.spread = Spread(0.0, 0.0)
        self.cluster_share = 1.0            # weight share of the heaviest cluster (global estimate only)
        self._spread_pending = False        # score uniform candidates against the next scan
        self._converged_updates = 0
        self.travel_m = 0.0                 # odometry distance driven since going global
        self.w_slow = self.w_fast = 0.0     # augmented MCL's averages of the per-beam likelihood (0: restart)
        self.injected = 0                   # random particles augmented MCL has injected since start

    # state changes

    def start_global(self, odometry: Pose) -> None:
        """Spread the particles uniformly over the map now; the next scan picks the best of many candidates."""
        self.initialize(self.free_space.sample(self.global_params.global_particles, self.rng), odometry)
        self._go_global()

    def _go_global(self) -> None:
        self.localized = False
        self._spread_pending = True
        self._converged_updates = 0
        self.travel_m = 0.0
        self._scores.localized = False
        self.monitor.reset()
        self.spread = spread(self.poses, self.weights, self.global_params.spread_outlier_share)

    def _go_tracking(self, fit: float) -> None:
        self.localized = True
        self._scores.localized = True
        self.monitor.reset(fit)

    # the filter steps (ParticleFilter.update calls resample, predict, weigh, estimate)

    def has_moved(self, odometry: Pose) -> bool:
        """A pending spread updates at the next scan, moved or not; while global the motion that triggers an
        update is larger than when tracking."""
        if self.odometry is None:
            return False
        if self.localized:
            return super().has_moved(odometry)
        motion = self.action_model.motion(self.odometry, odometry)
        g = self.global_params
        return (self._spread_pending or abs(motion.trans) >= g.min_motion_m
                or abs(motion.rot1) + abs(motion.rot2) >= g.min_rotation_rad)

    def resample(self) -> None:
        """Low-variance resampling, to the fixed or KLD's count; while tracking, augmented MCL may then swap
        some particles for random ones. While global, only when the weights have become uneven (effective
        sample size below `resample_below_ess` of the count), so that places that fit equally well (a
        symmetric room) keep their share instead of drifting to one at random, and jittered afterwards."""
        g = self.global_params
        if self.localized:
            super().resample()
            self._inject()
            return
        if 1.0 / float(np.sum(self.weights ** 2)) >= g.resample_below_ess * self.poses.shape[0]:
            return
        fixed = self.params.num_particles is not None
        self.resample_to(g.global_particles if fixed else self.next_count(g.global_particles))
        noise = self.rng.standard_normal(self.poses.shape)
        self.poses[:, :2] += g.roughen_xy_m * noise[:, :2]
        self.poses[:, 2] = np.remainder(self.poses[:, 2] + g.roughen_theta_rad * noise[:, 2] + np.pi,
                                        2 * np.pi) - np.pi

    def _inject(self) -> None:
        """Augmented MCL: each particle becomes a uniform one over the free space with probability
        max(0, 1 - w_fast / w_slow); both averages restart after an injection (AMCL does so, lest the
        filter spiral into randomness)."""
        g = self.global_params
        if g.recovery != AUGMENTED or not g.recover_kidnapping or self.w_slow <= 0 or not len(self.free_space):
            return
        share = max(0.0, 1.0 - self.w_fast / self.w_slow)
        count = int(self.rng.binomial(self.poses.shape[0], share)) if share > 0 else 0
        if count:
            self.poses[self.rng.choice(self.poses.shape[0], count, replace=False)] = self.free_space.sample(count,
                                                                                                            self.rng)
            self.w_slow = self.w_fast = 0.0
            self.injected += count

    def predict(self, odometry: Pose) -> None:
        if self.odometry is not None:
            self.travel_m += odometry.distance_to(self.odometry)
        super().predict(odometry)

    def weigh(self, beams: Beams, *map_args) -> None:
        if self._spread_pending:
            self._spread_by_scan(beams, map_args)
        super().weigh(beams, *map_args)
        assert self._scores.last is not None
        fit = scan_fit(self._scores.last, self._beams_scored(beams))
        self.spread = spread(self.poses, self.weights, self.global_params.spread_outlier_share)
        if self.localized:
            self._average_likelihood(math.exp(fit))
            lost = self.monitor.add(fit) and self.global_params.recovery == DETECTOR
            if lost and self.global_params.recover_kidnapping and len(self.free_space):
                self.recoveries += 1
                self._go_global()
                self._spread_by_scan(beams, map_args)
                super().weigh(beams, *map_args)
                self.spread = spread(self.poses, self.weights, self.global_params.spread_outlier_share)
            return
        self.monitor.short = self.monitor.long = fit  # reported while global; the detector restarts when localized
        g = self.global_params
        tight = self.spread.position_m <= g.converged_position_m and self.spread.heading_rad <= g.converged_heading_rad
        self._converged_updates = self._converged_updates + 1 if tight else 0
        if self._converged_updates >= g.converged_updates and self.travel_m >= g.min_travel_m:
            self._go_tracking(fit)

    def _average_likelihood(self, likelihood: float) -> None:
        g = self.global_params
        self.w_slow = likelihood if self.w_slow <= 0 else self.w_slow + g.alpha_slow * (likelihood - self.w_slow)
        self.w_fast = likelihood if self.w_fast <= 0 else self.w_fast + g.alpha_fast * (likelihood - self.w_fast)

    def estimate(self, utime: int = 0) -> Pose:
        g = self.global_params
        if self.localized:
            return super().estimate(utime)
        if g.estimator == "best_fraction":
            x, y, theta = mean_of_best(self.poses, self.weights, g.best_fraction)
        else:
            (x, y, theta), self.cluster_share = densest_cluster(self.poses, self.weights, g.cluster_radius_m,
                                                                g.cluster_radius_rad, g.cluster_candidates)
        return Pose(x, y, theta, int(utime))

    def _spread_by_scan(self, beams: Beams, map_args: tuple) -> None:
        """Replace the particles by the best-fitting of many uniform candidates for this scan."""
        g = self.global_params
        candidates = self.free_space.sample(g.global_particles * g.candidates_per_particle, self.rng)
        scores = self._scores.model.log_weights(candidates, beams, *map_args)
        keep = np.argpartition(-scores, g.global_particles - 1)[:g.global_particles]
        self.poses = np.ascontiguousarray(candidates[keep])
        self.weights = np.full(keep.shape[0], 1.0 / keep.shape[0])
        self._spread_pending = False

    def _beams_scored(self, beams: Beams) -> int:
        return min(int(np.count_nonzero(beams.hits)), self._scores.model.params.max_beams)

    # reporting

    def status(self, utime: int) -> SlamStatus:
        m = self.monitor
        return SlamStatus(int(utime), TRACKING if self.localized else GLOBAL, self.localized,
                          self.spread.position_m, self.spread.heading_rad, int(self.poses.shape[0]),
                          m.short or 0.0, m.long or 0.0, self.recoveries)
