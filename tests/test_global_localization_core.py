"""Global localization's parts against slow references: free-space sampling, particle spread and estimates,
the fine likelihood field and its kernel, resampling to another count, the scan-fit (kidnapping) monitor."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mbot.grid import OccupancyGrid
from slam import _global_kernels, _kernels
from slam.beams import Beams
from slam.fixed_map_field import FixedMapField
from slam.free_space import FreeSpace
from slam.global_localization import GlobalLocalizationParams, ScanFitMonitor, scan_fit
from slam.particle_stats import densest_cluster, mean_of_best, spread
from slam.sensor_model import SensorModelParams


def room_grid(width=40, height=30, mpc=0.05, box=None) -> OccupancyGrid:
    """Free inside a one-cell wall ring, unknown nowhere; `box` (i0, j0, i1, j1) adds an occupied block."""
    cells = np.full((height, width), -100, np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = 100
    if box:
        i0, j0, i1, j1 = box
        cells[j0:j1, i0:i1] = 100
    return OccupancyGrid(cells, -1.0, -0.5, mpc)


# free space


def test_free_space_keeps_only_free_cells_far_enough_from_walls_and_unknown():
    grid = room_grid(box=(18, 12, 22, 18))
    grid.cells[1:6, 30:39] = 0  # an unknown patch: as good as a wall
    fs = FreeSpace(grid, 0.075)
    rows, cols = np.nonzero(fs.mask)
    blocked = grid.cells >= 0
    for j, i in zip(rows, cols):
        jj, ii = np.nonzero(blocked)
        nearest = np.hypot(ii - i, jj - j).min() * grid.meters_per_cell
        assert nearest >= 0.075 and grid.cells[j, i] < 0
    # every free cell that far from everything blocked is kept
    jj, ii = np.nonzero(blocked)
    for j in range(grid.height):
        for i in range(grid.width):
            far = np.hypot(ii - i, jj - j).min() * grid.meters_per_cell >= 0.075
            assert fs.mask[j, i] == (grid.cells[j, i] < 0 and far)


def test_free_space_samples_are_uniform_over_the_kept_cells_with_uniform_headings():
    grid = room_grid()
    fs = FreeSpace(grid, 0.075)
    poses = fs.sample(200_000, np.random.default_rng(1))
    i = np.floor((poses[:, 0] - grid.origin_x_m) / grid.meters_per_cell).astype(int)
    j = np.floor((poses[:, 1] - grid.origin_y_m) / grid.meters_per_cell).astype(int)
    assert fs.mask[j, i].all()
    counts = np.bincount(j * grid.width + i, minlength=grid.cells.size)[fs.indices]
    expected = poses.shape[0] / len(fs)
    assert abs(counts.mean() - expected) < 1e-9 and counts.std() < 4 * math.sqrt(expected)
    assert poses[:, 2].min() >= -math.pi and poses[:, 2].max() < math.pi
    assert np.histogram(poses[:, 2], bins=8)[0].std() < 0.02 * poses.shape[0] / 8
    assert fs.area_m2 == pytest.approx(len(fs) * 0.0025)


def test_free_space_without_a_standable_cell_refuses_to_sample():
    grid = OccupancyGrid(np.full((10, 10), 100, np.int8), 0.0, 0.0, 0.05)
    with pytest.raises(ValueError, match="no free cell"):
        FreeSpace(grid, 0.075).sample(5, np.random.default_rng(0))


# spread and estimates


def _reference_spread(poses, weights):
    w = weights / weights.sum()
    mx, my = sum(w * poses[:, 0]), sum(w * poses[:, 1])
    position = math.sqrt(sum(wk * ((x - mx) ** 2 + (y - my) ** 2) for wk, (x, y, _) in zip(w, poses)))
    c, s = sum(w * np.cos(poses[:, 2])), sum(w * np.sin(poses[:, 2]))
    return position, math.sqrt(-2 * math.log(max(math.hypot(c, s), 1e-12)))


@given(st.integers(1, 60), st.integers(0, 10_000))
def test_spread_matches_a_reference(n, seed):
    rng = np.random.default_rng(seed)
    poses = np.column_stack((rng.normal(0, 1, n), rng.normal(0, 1, n), rng.uniform(-math.pi, math.pi, n)))
    weights = rng.random(n) + 1e-3
    got = spread(poses, weights)
    position, heading = _reference_spread(poses, weights)
    assert got.position_m == pytest.approx(position, abs=1e-9)
    assert got.heading_rad == pytest.approx(heading, abs=1e-6)


def test_spread_can_leave_out_a_small_share_of_far_outliers():
    rng = np.random.default_rng(2)
    near = np.column_stack((rng.normal(1.0, 0.01, 999), rng.normal(2.0, 0.01, 999), rng.normal(0.5, 0.01, 999)))
    poses = np.vstack((near, [[4.0, -1.0, -2.6]]))
    weights = np.ones(1000)
    plain, trimmed = spread(poses, weights), spread(poses, weights, outlier_share=0.01)
    assert plain.position_m > 0.1 and plain.heading_rad > 0.06
    reference = spread(near, np.ones(999))
    assert trimmed.position_m < reference.position_m and trimmed.heading_rad < reference.heading_rad
    assert trimmed.position_m > 0.01 and trimmed.heading_rad > 0.007
    with pytest.raises(ValueError):
        spread(poses, weights, outlier_share=1.0)


@given(st.integers(2, 40), st.floats(0.01, 0.5), st.integers(0, 10_000))
def test_trimmed_spread_matches_a_reference(n, share, seed):
    rng = np.random.default_rng(seed)
    poses = np.column_stack((rng.normal(0, 1, n), rng.normal(0, 1, n), rng.uniform(-3, 3, n)))
    weights = rng.random(n) + 0.01
    w = weights / weights.sum()
    mx, my = w @ poses[:, 0], w @ poses[:, 1]
    d2 = (poses[:, 0] - mx) ** 2 + (poses[:, 1] - my) ** 2
    kept, total = [], 0.0
    for k in sorted(range(n), key=lambda k: (d2[k], k)):
        if total < 1 - share:
            kept.append(k)
        total += w[k]
    kw = w[kept] / w[kept].sum()
    kx, ky = kw @ poses[kept, 0], kw @ poses[kept, 1]
    rms = math.sqrt(kw @ ((poses[kept, 0] - kx) ** 2 + (poses[kept, 1] - ky) ** 2))
    assert spread(poses, weights, share).position_m == pytest.approx(rms, abs=1e-9)


def test_spread_of_identical_particles_is_zero_and_of_opposite_headings_is_bounded():
    poses = np.tile([1.0, 2.0, 3.0], (5, 1))
    assert spread(np.tile([0.0, 0.0, -2.9], (5, 1)), np.ones(5)).heading_rad == 0.0  # the resultant rounds above 1
    assert spread(poses, np.ones(5)).position_m == pytest.approx(0.0, abs=1e-12)
    assert spread(poses, np.ones(5)).heading_rad == pytest.approx(0.0, abs=1e-6)
    opposite = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, math.pi]])
    assert spread(opposite, np.ones(2)).heading_rad == pytest.approx(math.sqrt(-2 * math.log(1e-12)), rel=1e-3)


@given(st.integers(1, 50), st.floats(0.05, 1.0), st.integers(0, 10_000))
def test_mean_of_best_matches_a_reference(n, fraction, seed):
    rng = np.random.default_rng(seed)
    poses = np.column_stack((rng.normal(0, 1, n), rng.normal(0, 1, n), rng.uniform(-3, 3, n)))
    weights = rng.permutation(np.arange(1, n + 1, dtype=float))  # distinct: the best k are well defined
    k = max(1, math.ceil(fraction * n))
    best = np.argsort(-weights)[:k]
    w = weights[best] / weights[best].sum()
    x, y, theta = mean_of_best(poses, weights, fraction)
    assert x == pytest.approx(float(w @ poses[best, 0])) and y == pytest.approx(float(w @ poses[best, 1]))
    assert theta == pytest.approx(math.atan2(w @ np.sin(poses[best, 2]), w @ np.cos(poses[best, 2])))


def mostly_wrong(seed: int, truth=(1.0, 0.5, 2.0), wrong_share=0.85, n=2000):
    """Particles: `wrong_share` spread over a 6 x 4 m map with random weights, the rest near the truth."""
    rng = np.random.default_rng(seed)
    wrong = int(wrong_share * n)
    poses = np.vstack((np.column_stack((rng.uniform(-3, 3, wrong), rng.uniform(-2, 2, wrong),
                                        rng.uniform(-math.pi, math.pi, wrong))),
                       np.asarray(truth) + rng.normal(0, [0.02, 0.02, 0.02], (n - wrong, 3))))
    weights = np.concatenate((rng.random(wrong) * 2.0, 0.5 + rng.random(n - wrong)))
    return poses, weights


@pytest.mark.parametrize("seed", range(5))
def test_cluster_estimate_finds_the_truth_among_mostly_wrong_particles(seed):
    poses, weights = mostly_wrong(seed)
    (x, y, theta), share = densest_cluster(poses, weights, 0.2, 0.3, 50)
    assert math.hypot(x - 1.0, y - 0.5) < 0.01 and abs(theta - 2.0) < 0.01
    assert 0.05 < share < 0.5
    # the plain weighted mean, and the seed's best 20 %, are pulled far off by the wrong particles
    mx, my, _ = mean_of_best(poses, weights, 1.0)
    bx, by, _ = mean_of_best(poses, weights, 0.2)
    assert math.hypot(mx - 1.0, my - 0.5) > 0.5 and math.hypot(bx - 1.0, by - 0.5) > 0.3


def test_cluster_estimate_takes_the_heavier_of_two_clusters_not_the_point_between():
    rng = np.random.default_rng(3)
    a = np.array([0.0, 0.0, 0.0]) + rng.normal(0, 0.02, (300, 3))
    b = np.array([2.0, 1.0, 3.0]) + rng.normal(0, 0.02, (300, 3))
    poses = np.vstack((a, b))
    weights = np.concatenate((np.full(300, 1.0), np.full(300, 1.5)))
    weights[0] = 50.0  # one very heavy particle in the lighter cluster: the crowd still wins
    (x, y, theta), share = densest_cluster(poses, weights, 0.2, 0.3, 50)
    assert math.hypot(x - 2.0, y - 1.0) < 0.01 and abs(theta - 3.0) < 0.01
    assert share == pytest.approx(450 / (300 + 50 - 1 + 450), abs=0.01)


def test_cluster_estimate_averages_headings_across_the_wrap():
    poses = np.array([[0.0, 0.0, math.pi - 0.01], [0.0, 0.0, -math.pi + 0.01]])
    (_, _, theta), share = densest_cluster(poses, np.ones(2), 0.2, 0.3, 5)
    assert abs(abs(theta) - math.pi) < 1e-9 and share == pytest.approx(1.0)


# resampling to another count


def _reference_systematic(weights, n, u0):
    out, cumulative, i = [], weights[0], 0
    for m in range(n):
        u = (u0 + m) / n
        while u > cumulative and i < len(weights) - 1:
            i += 1
            cumulative += weights[i]
        out.append(i)
    return out


def _resampled(weights, n, u0):
    out = np.empty(n, np.int64)
    _kernels.low_variance_resample(weights, u0, out)
    return out


@given(st.integers(1, 40), st.integers(1, 80), st.floats(0.0, 0.999), st.integers(0, 10_000))
def test_low_variance_resampling_to_another_count_matches_a_reference(m, n, u0, seed):
    rng = np.random.default_rng(seed)
    weights = rng.random(m) ** 3
    weights[rng.random(m) < 0.3] = 0.0
    weights = weights / weights.sum() if weights.sum() > 0 else np.full(m, 1.0 / m)
    assert _resampled(weights, n, u0).tolist() == _reference_systematic(weights, n, u0)


def test_low_variance_resampling_never_picks_a_zero_weight_particle_or_leaves_the_range():
    weights = np.array([0.0, 0.5, 0.0, 0.5 - 1e-16, 0.0])
    assert set(_resampled(weights, 1000, 0.999).tolist()) <= {1, 3}


# the fine likelihood field


def _reference_score(poses, ends, table, ox, oy, cell, outside):
    out = []
    for x, y, t in poses:
        total = 0.0
        for ex, ey in ends:
            wx, wy = x + math.cos(t) * ex - math.sin(t) * ey, y + math.sin(t) * ex + math.cos(t) * ey
            u, v = (wx - ox) / cell, (wy - oy) / cell
            inside = 0 <= u < table.shape[1] and 0 <= v < table.shape[0]
            total += float(table[int(v), int(u)]) if inside else outside
        out.append(total)
    return out


@given(st.integers(1, 20), st.integers(0, 30), st.integers(0, 10_000))
def test_fine_table_kernel_matches_a_reference(n, m, seed):
    rng = np.random.default_rng(seed)
    table = rng.normal(size=(17, 23)).astype(np.float32)
    poses = np.column_stack((rng.uniform(-0.2, 1.4, n), rng.uniform(-0.2, 1.0, n), rng.uniform(-4, 4, n)))
    ends = rng.uniform(-0.8, 0.8, (m, 2))
    out = np.empty(n)
    _global_kernels.score_fine_table(poses, ends / 0.05, table, 0.1, 0.05, 0.05, -7.0, out)
    assert out == pytest.approx(_reference_score(poses, ends, table, 0.1, 0.05, 0.05, -7.0), abs=1e-4)


def beams_at(points_robot: np.ndarray) -> Beams:
    n = points_robot.shape[0]
    return Beams(np.zeros((n, 2)), points_robot, np.ones(n, bool), np.hypot(*points_robot.T))


def test_fine_field_scores_a_beam_on_a_wall_face_as_a_hit_and_misfits_by_distance_to_the_face():
    # wall: the occupied column i = 20 covers x in [0.0, 0.05); its face toward the robot is x = 0.0
    cells = np.full((20, 40), -100, np.int8)
    cells[:, 20] = 100
    grid = OccupancyGrid(cells, -1.0, -0.5, 0.05)
    params = SensorModelParams(sigma_hit_m=0.05, max_distance_m=0.3)
    field = FixedMapField(grid, params)
    assert field.split == 5 and field.cell_m == pytest.approx(0.01)
    robot = np.array([[-0.5, 0.0, 0.0]])
    for gap in (0.0, 0.025, 0.105, 0.5):  # on the face, then at fine-cell centres in front of it
        score = field.log_weights(robot, beams_at(np.array([[0.5 - gap, 0.0]])))[0]
        d = min(gap, 0.3)
        assert score == pytest.approx(math.log(0.9 * math.exp(-d * d / (2 * 0.05 ** 2)) + 0.1), abs=1e-5), gap
    # a beam off the map scores the far value
    assert field.log_weights(robot, beams_at(np.array([[5.0, 0.0]])))[0] == pytest.approx(field.far_log_likelihood())


def test_fine_field_splits_less_to_stay_under_its_cell_limit():
    grid = room_grid()
    assert FixedMapField(grid, max_cells=grid.cells.size * 4).split == 2
    with pytest.raises(ValueError):
        FixedMapField(grid, max_cells=grid.cells.size - 1)


# scan fit and the kidnapping monitor


@given(st.lists(st.floats(-300, 0), min_size=1, max_size=50), st.integers(1, 120))
def test_scan_fit_is_the_log_mean_likelihood_per_beam(log_likelihoods, beams):
    values = np.array(log_likelihoods)
    reference = math.log(sum(math.exp(v - max(values)) for v in values) / len(values)) + max(values)
    assert scan_fit(values, beams) == pytest.approx(reference / beams, abs=1e-9)


def monitor() -> ScanFitMonitor:
    g = GlobalLocalizationParams()
    return ScanFitMonitor(g.fit_short_rate, g.fit_long_rate, g.kidnap_drop, g.kidnap_updates)


def test_monitor_ignores_noise_and_a_short_dip_but_reports_a_lasting_collapse():
    m = monitor()
    rng = np.random.default_rng(0)
    assert not any(m.add(-0.2 + 0.05 * rng.standard_normal()) for _ in range(300))
    assert not any(m.add(-1.5) for _ in range(3)) and not any(m.add(-0.2) for _ in range(20))
    detections = [m.add(-1.5) for _ in range(12)]
    first = detections.index(True)
    assert 4 <= first <= 8 and all(detections[first:])
    assert m.short < m.long - GlobalLocalizationParams().kidnap_drop


def test_monitor_starts_from_its_first_fit_and_restarts_on_reset():
    m = monitor()
    assert m.short is None and not m.add(-0.3)
    assert m.short == m.long == -0.3
    m.reset(-1.0)
    assert m.short == m.long == -1.0 and m.low_updates == 0
    assert not any(m.add(-1.0) for _ in range(50))


def test_params_refuse_inconsistent_settings():
    for bad in (dict(estimator="median"), dict(global_particles=0), dict(fit_long_rate=0.5, fit_short_rate=0.1),
                dict(log_weight_scale=0.0), dict(resample_below_ess=1.5), dict(min_travel_m=-1.0),
                dict(converged_position_m=0.0), dict(best_fraction=0.0)):
        with pytest.raises(ValueError):
            GlobalLocalizationParams(**bad)
