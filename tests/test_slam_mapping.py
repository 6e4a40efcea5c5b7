"""Mapping rules (seed +3/-1, probabilistic with a guard and a clamp), geometric growth, changed windows, and
the likelihood field refreshed in those windows only."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mbot.geometry import Pose
from mbot.testkit.boxworld import Drive, room, scan_at
from slam.beams import prepare_beams
from slam.mapping import Mapper, MappingParams
from slam.sensor_model import LikelihoodField

T0 = 1_700_000_000_000_000
CORRIDOR = room(30.0, 2.0, x0=-1.0, y0=-1.0)   # a long corridor: its walls are seen at grazing angles


def corridor_beams(pose: Pose, beams: int = 360, noise: float = 0.01, seed: int = 0):
    scan = scan_at(CORRIDOR, Drive(pose, [(0.0, 0.0, 1.0)]), 0.5, T0, beams=beams, noise_m=noise,
                   rng=np.random.default_rng(seed))
    return prepare_beams(scan, None, pose, None, 0.15, 12.0)


def drive_the_corridor(params: MappingParams, steps: int = 100) -> Mapper:
    """Scans every 10 cm along the corridor, 2 cm range noise, mapped from poses a centimetre off (as real
    poses are)."""
    mapper = Mapper(params)
    for k in range(steps):
        pose = Pose(0.1 * k, 0.1 * math.sin(k), 0.2 * math.sin(0.7 * k))
        off = Pose(pose.x + 0.01 * math.sin(3 * k), pose.y + 0.01 * math.cos(5 * k),
                   pose.theta + 0.005 * math.sin(7 * k))
        mapper.update(corridor_beams(pose, seed=k, noise=0.02), off)
    return mapper


def test_the_rules_as_kernel_arguments():
    assert MappingParams(rule="seed").ray_update() == (3, 1, 0.0, -128, 127)
    assert MappingParams().ray_update() == (7, 2, 0.1, -40, 120)  # 8 logit(0.7), 8 logit(0.55), rounded
    with pytest.raises(ValueError):
        MappingParams(rule="other")
    with pytest.raises(ValueError):
        MappingParams(clamp_log_odds=(-10, -5))


def test_walls_hit_again_and_again_stay_occupied():
    seed = drive_the_corridor(MappingParams(rule="seed", width_m=4, height_m=4))
    probabilistic = drive_the_corridor(MappingParams(width_m=4, height_m=4))
    seed_share, seed_cells = seed.often_hit_free_share(20)
    share, cells = probabilistic.often_hit_free_share(20)
    assert seed_cells > 100 and cells > 100
    assert seed_share > 0.1       # grazing beams wear the seed's walls away
    assert share <= 0.02
    # the corridor's inside is free, its walls occupied, in the new rule's map too
    grid = probabilistic.grid
    i, j = grid.cell_of(5.0, 0.0)
    assert grid.cells[j, i] < 0
    i, j = grid.cell_of(5.0, 1.0 + 0.01)
    assert grid.cells[j - 1:j + 2, i].max() > 0


def test_often_hit_share_needs_counts_that_reach_it():
    mapper = Mapper(MappingParams(hit_mean_window=10))
    with pytest.raises(ValueError):
        mapper.often_hit_free_share(20)
    assert math.isnan(mapper.often_hit_free_share(5)[0])


def test_the_map_grows_geometrically():
    mapper = Mapper(MappingParams(width_m=2, height_m=2, grow_margin_m=0.5))
    for k in range(60):  # 60 m along a corridor, a few metres at a time
        pose = Pose(1.0 * k - 20.0, 0.0, 0.0)
        beams = corridor_beams(Pose(min(pose.x, 28.0), 0.0, 0.0), beams=90)
        mapper.update(beams, Pose(pose.x, 0.0, 0.0))
    assert mapper.grid.contains_point(-20.0, 0.0) and mapper.grid.contains_point(39.0, 0.0)
    assert mapper.times_grown <= 8   # each growth adds half the side: O(log length) copies


def test_changed_windows_hold_every_changed_cell():
    mapper = Mapper(MappingParams(width_m=40, height_m=6, origin_x_m=-5, origin_y_m=-3))
    pose = Pose(2.0, 0.0, 0.0)
    mapper.update(corridor_beams(pose), pose)
    version = mapper.version
    before = mapper.grid.cells.copy()
    for k in range(3):
        pose = Pose(2.0 + 0.5 * k, 0.0, 0.1 * k)
        mapper.update(corridor_beams(pose, beams=60, seed=k), pose)
    r0, r1, c0, c1 = mapper.changed_since(version)
    rows, cols = np.nonzero(mapper.grid.cells != before)
    assert rows.size and rows.min() >= r0 and rows.max() < r1 and cols.min() >= c0 and cols.max() < c1
    assert (r1 - r0) * (c1 - c0) < mapper.grid.cells.size / 2
    assert mapper.changed_since(mapper.version) == (0, 0, 0, 0)
    assert mapper.changed_since(0) is None       # from before the grid was made


@pytest.mark.parametrize("rule", ["probabilistic", "seed"])
def test_the_field_refreshed_in_windows_equals_one_built_from_scratch(rule):
    mapper = Mapper(MappingParams(rule=rule, width_m=3, height_m=3))
    field = LikelihoodField()
    rng = np.random.default_rng(1)
    for k in range(25):
        pose = Pose(0.5 * k + rng.normal(0, 0.05), rng.normal(0, 0.1), rng.normal(0, 0.2))
        mapper.update(corridor_beams(pose, beams=120, seed=k), pose)
        incremental = field.nearest_points(mapper).copy()
        scratch = LikelihoodField()
        fresh = scratch.nearest_points(mapper)
        # the obstacle mask and the obstacle cells' points are kept exactly as a rebuild makes them
        np.testing.assert_array_equal(field._obstacle, scratch._obstacle)
        np.testing.assert_array_equal(field._surface[scratch._obstacle], scratch._surface[scratch._obstacle])
        np.testing.assert_array_equal(np.isnan(incremental), np.isnan(fresh))
        known = ~np.isnan(fresh[..., 0])
        same = np.all(np.abs(incremental - fresh) < 1e-4, axis=-1)[known]
        # equally near obstacle cells (ties) may be picked either way: their points lie a cell or so apart
        centres = np.stack(np.meshgrid(np.arange(fresh.shape[1]), np.arange(fresh.shape[0])), axis=-1) + 0.5
        gap = np.abs(np.linalg.norm(incremental - centres, axis=-1) - np.linalg.norm(fresh - centres, axis=-1))
        assert same.mean() > 0.95 and gap[known].max() < 1.5
    assert mapper.times_grown >= 2  # refreshed across growth too
