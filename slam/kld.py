"""KLD sampling (Fox 2003, as in AMCL): how many particles the next set needs, from how many pose bins it covers."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slam import _kernels


@dataclass(frozen=True)
class KldParams:
    """The adaptive particle count. Defaults as AMCL's: `pf_err` 0.01, `pf_z` 0.99, its histogram's bins of
    0.5 m x 0.5 m x 10 degrees (its pf_kdtree) and nav2's counts, 500 to 2000 (with at least 500 the final
    error of global localization stays as with the fixed 1000: at 150, one of 40 held-out starts ended 5.1 cm
    off, docs/BENCHMARKS.md).

    `pf_z` is used as AMCL uses it, as the upper standard normal quantile itself (AMCL's 0.99 stands for a
    1 - delta of about 0.84, not 0.99).
    """

    pf_err: float = 0.01              # the largest K-L divergence allowed between the sample and the posterior
    pf_z: float = 0.99                # the standard normal quantile of the bound
    bin_xy_m: float = 0.5
    bin_theta_rad: float = math.radians(10.0)
    min_particles: int = 500
    max_particles: int = 2000

    def __post_init__(self) -> None:
        if not (self.pf_err > 0 and self.pf_z > 0 and self.bin_xy_m > 0 and self.bin_theta_rad > 0):
            raise ValueError("pf_err, pf_z and the bin sizes must be positive")
        if not 1 <= self.min_particles <= self.max_particles:
            raise ValueError(f"need 1 <= min_particles <= max_particles, got {self.min_particles} and "
                             f"{self.max_particles}")


def kld_bound(bins: np.ndarray | int, pf_err: float, pf_z: float) -> np.ndarray:
    """Fox's bound: the particles needed so that, with k bins occupied, the K-L divergence between the sample
    and the true posterior stays below pf_err (Wilson-Hilferty approximation of the chi-square quantile);
    0 for k <= 1 (one bin is the whole posterior; AMCL answers its largest count there instead)."""
    k = np.asarray(bins, np.float64)
    dof = np.maximum(k - 1.0, 1.0)
    x = 1.0 - 2.0 / (9.0 * dof) + np.sqrt(2.0 / (9.0 * dof)) * pf_z
    return np.where(k > 1, np.ceil((k - 1.0) / (2.0 * pf_err) * x ** 3), 0.0)


class KldSampler:
    """Draws the weighted particle set by weight, one particle at a time, until the count reaches the bound for
    the bins drawn so far (at least `min_particles`, at most `max_particles`); that count sizes the next set."""

    def __init__(self, params: KldParams) -> None:
        self.params = params
        self._limits: dict[int, np.ndarray] = {}   # per largest count: the count needed for 0..max bins

    def limits(self, max_particles: int) -> np.ndarray:
        if max_particles not in self._limits:
            p = self.params
            bound = kld_bound(np.arange(max_particles + 1), p.pf_err, p.pf_z)
            self._limits[max_particles] = np.clip(bound, min(p.min_particles, max_particles),
                                                  max_particles).astype(np.int64)
        return self._limits[max_particles]

    def count(self, poses: np.ndarray, weights: np.ndarray, rng: np.random.Generator,
              max_particles: int | None = None) -> int:
        """The particle count for resampling `poses` ((n, 3)) with `weights` ((n,), summing to 1); draws from
        `rng`. `max_particles` overrides the parameters' largest count."""
        p = self.params
        if poses.ndim != 2 or poses.shape[1] != 3 or weights.shape != (poses.shape[0],) or poses.shape[0] < 1:
            raise ValueError(f"need poses (n, 3) and weights (n,) with n >= 1, got {poses.shape} and {weights.shape}")
        limits = self.limits(p.max_particles if max_particles is None else max_particles)
        return int(_kernels.kld_sample_count(np.ascontiguousarray(poses, np.float64),
                                             np.ascontiguousarray(weights, np.float64), p.bin_xy_m, p.bin_theta_rad,
                                             limits, rng))
