"""KLD sampling's particle count, the adaptive particle filter and augmented MCL's random particles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from slam import _kernels
from slam.action_model import ActionModel
from slam.global_localization import AUGMENTED, GlobalLocalizationParams, RelocalizingFilter
from slam.kld import KldParams, KldSampler, kld_bound
from slam.particle_filter import ParticleFilter, ParticleFilterParams
from slam.sensor_model import LikelihoodField


def chi_square_bound(k, err, z):
    """Fox 2003 eq. 8 written out: n = chi2_{k-1, 1-delta} / (2 err), the quantile by Wilson-Hilferty."""
    dof = k - 1
    quantile = dof * (1 - 2 / (9 * dof) + math.sqrt(2 / (9 * dof)) * z) ** 3
    return math.ceil(quantile / (2 * err))


def test_bound_is_fox_s_and_zero_for_one_bin():
    got = kld_bound(np.arange(0, 60), 0.01, 0.99)
    assert got[0] == got[1] == 0
    assert got[2:].tolist() == [chi_square_bound(k, 0.01, 0.99) for k in range(2, 60)]
    assert got[2] == 97 and np.all(np.diff(got[1:]) > 0)


def reference_count(poses, weights, params, limits, rng):
    """The draws one by one, in plain Python, from the same generator."""
    cumulative = np.cumsum(weights)
    seen = set()
    for drawn in range(1, len(limits)):
        i = min(int(np.searchsorted(cumulative, rng.random() * cumulative[-1], side="right")), len(weights) - 1)
        x, y, theta = poses[i]
        theta = math.remainder(theta, 2 * math.pi)
        seen.add((math.floor(x / params.bin_xy_m), math.floor(y / params.bin_xy_m),
                  math.floor(theta / params.bin_theta_rad)))
        if drawn >= limits[len(seen)]:
            return drawn
    return len(limits) - 1


@pytest.mark.parametrize("seed", range(6))
def test_sample_count_kernel_matches_a_reference(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 400))
    spread = [0.01, 0.3, 3.0][seed % 3]
    poses = rng.normal(0, spread, (n, 3))
    weights = rng.random(n) ** 4
    weights /= weights.sum()
    params = KldParams(min_particles=20, max_particles=600)
    sampler = KldSampler(params)
    limits = sampler.limits(params.max_particles)
    got = sampler.count(poses, weights, np.random.default_rng(100 + seed))
    assert got == reference_count(poses, weights, params, limits, np.random.default_rng(100 + seed))
    assert params.min_particles <= got <= params.max_particles


def test_count_is_the_least_in_one_bin_and_the_most_over_a_room():
    sampler = KldSampler(KldParams(min_particles=50, max_particles=2000))
    rng = np.random.default_rng(0)
    tight = np.column_stack((rng.normal(0.25, 0.01, 1000), rng.normal(0.25, 0.01, 1000), rng.normal(0.08, 0.01, 1000)))
    uniform = np.column_stack((rng.uniform(0, 10, 1000), rng.uniform(0, 10, 1000), rng.uniform(-3, 3, 1000)))
    w = np.full(1000, 1e-3)
    assert sampler.count(tight, w, rng) == 50
    assert sampler.count(uniform, w, rng) == 2000
    assert sampler.count(uniform, w, rng, max_particles=700) == 700
    two = tight.copy()
    two[:500, 0] += 3.0   # two places: 2 bins
    assert sampler.count(two, w, rng) == 97
    heavy = np.where(np.arange(1000) < 500, 1.0, 0.0) / 500   # ... one of which holds all the weight
    assert sampler.count(two, heavy, rng) == 50


def test_params_refuse_inconsistent_counts():
    for bad in (dict(min_particles=0), dict(min_particles=500, max_particles=400), dict(pf_err=0.0),
                dict(bin_xy_m=-1.0)):
        with pytest.raises(ValueError):
            KldParams(**bad)
    with pytest.raises(ValueError):
        ParticleFilterParams(num_particles=0)


def room() -> OccupancyGrid:
    cells = np.full((40, 40), -100, np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = 100
    return OccupancyGrid(cells, 0.0, 0.0, 0.05)


def test_adaptive_filter_starts_at_its_largest_count_and_shrinks_on_a_tight_cloud():
    params = ParticleFilterParams(kld=KldParams(min_particles=80, max_particles=900))
    pf = ParticleFilter(params, ActionModel(), LikelihoodField(), np.random.default_rng(0))
    pf.initialize_gaussian(Pose(1.25, 1.25, 0.09), Pose(0.0, 0.0, 0.0))   # in the middle of one bin
    assert pf.poses.shape == (900, 3)
    pf.resample()
    assert pf.poses.shape == (80, 3) and np.allclose(pf.weights, 1 / 80)
    fixed = ParticleFilter(ParticleFilterParams(num_particles=300), ActionModel(), LikelihoodField(),
                           np.random.default_rng(0))
    fixed.initialize_gaussian(Pose(1.0, 1.0, 0.5), Pose(0.0, 0.0, 0.0))
    fixed.resample()
    assert fixed.poses.shape == (300, 3)


def augmented_filter(**kw) -> RelocalizingFilter:
    g = GlobalLocalizationParams(recovery=AUGMENTED, **kw)
    pf = RelocalizingFilter(ParticleFilterParams(num_particles=400), g, ActionModel(), LikelihoodField(),
                            LikelihoodField(), np.random.default_rng(3), room())
    pf.initialize_gaussian(Pose(1.0, 1.0, 0.0), Pose(0.0, 0.0, 0.0))
    return pf


def test_augmented_mcl_injects_the_share_its_averages_ask_for_and_restarts_them():
    pf = augmented_filter()
    pf._average_likelihood(0.8)
    pf.resample()
    assert pf.injected == 0  # both averages at 0.8: nothing to inject
    for _ in range(10):
        pf._average_likelihood(0.2)   # the fit collapses: the fast average follows, the slow one hardly
    share = 1 - pf.w_fast / pf.w_slow
    assert 0.4 < share < 0.6
    pf.resample()
    far = np.hypot(pf.poses[:, 0] - 1.0, pf.poses[:, 1] - 1.0) > 0.2
    assert abs(pf.injected / 400 - share) < 0.1
    assert far.sum() <= pf.injected <= far.sum() + 20   # a few random ones land near the cloud (4 % of the room)
    assert pf.w_slow == pf.w_fast == 0.0          # restarted, as AMCL does
    assert np.all(pf.free_space.grid.cells[(pf.poses[far, 1] / 0.05).astype(int),
                                           (pf.poses[far, 0] / 0.05).astype(int)] < 0)   # on free cells
    pf._average_likelihood(0.2)
    assert pf.w_slow == pf.w_fast == 0.2


def test_augmented_mcl_does_nothing_without_recovery():
    pf = augmented_filter(recover_kidnapping=False)
    pf._average_likelihood(0.8)
    pf._average_likelihood(0.01)
    pf.resample()
    assert pf.injected == 0


def test_low_variance_kernel_resamples_to_fewer_particles_by_weight():
    out = np.empty(4, np.int64)
    _kernels.low_variance_resample(np.array([0.5, 0.0, 0.25, 0.25]), 0.5, out)
    assert out.tolist() == [0, 0, 2, 3]
