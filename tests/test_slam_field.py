"""The likelihood field refreshed only in the tiles near the cells a scan changed: the very same arrays as the
refresh over the whole changed window, scan by scan on random worlds; the cells the mapper names as taking a
return; the field's tile kernels against slow references."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mbot.geometry import Pose
from mbot.grid_distance import update_nearest_obstacles
from mbot.testkit.boxworld import cast, room
from slam import _field_kernels as F
from slam import _kernels as K
from slam.beams import Beams
from slam.mapping import Mapper, MappingParams
from slam.sensor_model import LikelihoodField, SensorModelParams


class WindowRefreshField(LikelihoodField):
    """The reference: every cell of the changed window compared with the obstacle mask, and redone (its
    points grown by one cell, its table by the field's reach), whatever changed inside it."""

    def _flip(self, world_map, window, hit_cells):
        r0, r1, c0, c1 = window
        reach = self._reach_cells(world_map.grid.meters_per_cell)
        rows = np.empty((r1 - r0) * (c1 - c0), np.int64)
        cols = np.empty_like(rows)
        count = K.flip_obstacles(world_map.grid.cells, self.params.occupied_above_log_odds, self._obstacle,
                                 r0, r1, c0, c1, rows, cols)
        if count * (2 * math.ceil(reach) + 1) ** 2 > world_map.grid.cells.size:
            return None
        if count:
            update_nearest_obstacles(self._obstacle, rows[:count], cols[:count], *self._transform, reach)
        return rows[:count], cols[:count]

    def _redo(self, world_map, window, hit_cells, flipped):
        r0, r1, c0, c1 = window
        reach = self._reach_cells(world_map.grid.meters_per_cell)
        K.surface_points(self._obstacle, world_map.hit_offsets, world_map.hit_counts, self.params.merge_radius_cells,
                         r0 - 1, r1 + 1, c0 - 1, c1 + 1, self._surface)
        grow = math.ceil(reach) + 1
        K.nearest_point_table(*self._transform, self._surface, reach ** 2, r0 - grow, r1 + grow, c0 - grow,
                              c1 + grow, self._points)


def random_world(rng) -> list:
    boxes = room(float(rng.uniform(4, 9)), float(rng.uniform(4, 9)))
    for _ in range(int(rng.integers(0, 8))):
        x, y = rng.uniform(0.3, 4.0, 2)
        boxes.append((x, y, x + float(rng.uniform(0.05, 1.0)), y + float(rng.uniform(0.05, 1.0))))
    return boxes


def random_beams(rng, boxes, pose: Pose, count: int, max_range_m: float) -> Beams:
    """A scan of the box world from `pose` (noisy ranges, some without a return, a few wild), in the robot
    frame."""
    angles = np.sort(rng.uniform(-np.pi, np.pi, count))
    ranges = cast(boxes, pose.x, pose.y, angles + pose.theta) + rng.normal(0, 0.02, count)
    wild = rng.random(count) < 0.05
    ranges[wild] = rng.uniform(0.2, 1.5 * max_range_m, wild.sum())
    hits = (ranges < max_range_m) & (rng.random(count) > 0.05)
    ranges = np.clip(np.where(hits, ranges, max_range_m), 0.16, max_range_m)
    ends = np.stack((ranges * np.cos(angles), ranges * np.sin(angles)), axis=1)
    return Beams(np.zeros_like(ends), ends, hits, ranges)


def assert_same_field(field: LikelihoodField, reference: LikelihoodField) -> None:
    np.testing.assert_array_equal(field._obstacle, reference._obstacle)
    for mine, theirs in zip(field._transform, reference._transform):
        np.testing.assert_array_equal(mine, theirs)
    np.testing.assert_array_equal(field._surface[field._obstacle], reference._surface[reference._obstacle])
    np.testing.assert_array_equal(field._points, reference._points)   # NaN where NaN, the same floats elsewhere
    tile = field._TILE_CELLS
    h, w = field._obstacle.shape
    counts = [[field._obstacle[t:t + tile, u:u + tile].sum() for u in range(0, w, tile)] for t in range(0, h, tile)]
    np.testing.assert_array_equal(field._tile_obstacles, counts)


@pytest.mark.parametrize("seed", range(6))
def test_the_tiled_refresh_gives_the_arrays_of_the_whole_window_refresh(seed):
    rng = np.random.default_rng(seed)
    boxes = random_world(rng)
    rule = "seed" if seed % 3 == 0 else "probabilistic"
    mapper = Mapper(MappingParams(rule=rule, width_m=3, height_m=3, meters_per_cell=float(rng.choice([0.05, 0.1]))))
    params = SensorModelParams(max_distance_m=float(rng.choice([0.1, 0.3, 0.5])))
    field, reference = LikelihoodField(params), WindowRefreshField(params)
    pose = Pose(1.0, 1.0, 0.0)
    refreshed = 0
    for k in range(60):
        # a drift with a jump now and then (a pose off by decimetres wears walls away), a few scans between
        # two refreshes at times
        pose = Pose(float(np.clip(pose.x + rng.normal(0, 0.15), 0.3, 4.0)),
                    float(np.clip(pose.y + rng.normal(0, 0.15), 0.3, 4.0)), float(pose.theta + rng.normal(0, 0.3)))
        mapped = pose if rng.random() > 0.2 else Pose(pose.x + rng.normal(0, 0.1), pose.y, pose.theta)
        mapper.update(random_beams(rng, boxes, pose, int(rng.integers(1, 400)), float(rng.choice([3.0, 6.0]))),
                      mapped)
        if rng.random() < 0.3:
            continue
        np.testing.assert_array_equal(field.nearest_points(mapper), reference.nearest_points(mapper))
        assert_same_field(field, reference)
        refreshed += 1
    assert refreshed > 20


def test_the_hit_cells_hold_every_cell_whose_odds_rose_or_whose_returns_moved():
    rng = np.random.default_rng(7)
    boxes = random_world(rng)
    mapper = Mapper(MappingParams(width_m=12, height_m=12, origin_x_m=-2, origin_y_m=-2))
    pose = Pose(1.5, 1.5, 0.0)
    mapper.update(random_beams(rng, boxes, pose, 300, 6.0), pose)
    version = mapper.version
    cells, offsets, counts = mapper.grid.cells.copy(), mapper.hit_offsets.copy(), mapper.hit_counts.copy()
    for k in range(4):
        pose = Pose(1.5 + 0.3 * k, 1.5 + 0.1 * k, 0.4 * k)
        mapper.update(random_beams(rng, boxes, pose, 300, 6.0), pose)
    rows, cols = mapper.hit_cells_since(version)
    named = np.zeros(cells.shape, bool)
    named[rows, cols] = True
    moved = (mapper.grid.cells > cells) | (mapper.hit_counts != counts) | np.any(mapper.hit_offsets != offsets, axis=2)
    assert moved.any() and not (moved & ~named).any()
    assert rows.size <= 4 * 300
    empty_rows, empty_cols = mapper.hit_cells_since(mapper.version)
    assert empty_rows.size == empty_cols.size == 0
    assert mapper.hit_cells_since(0) is None     # from before the grid was made


# --- the kernels against references ------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(4))
def test_end_cells_match_reference(seed):
    rng = np.random.default_rng(seed)
    n, h, w = 200, 30, 40
    ends = rng.uniform(-1.0, 3.0, (n, 2))
    ends[:5] = [[1e12, 0.0], [-1e12, 1.0], [0.0, 0.0], [0.05 * 40, 0.5], [0.5, 0.05 * 30 - 1e-12]]
    hits = rng.random(n) < 0.7
    rows, cols = np.empty(n, np.int64), np.empty(n, np.int64)
    count = F.end_cells(ends, hits, -0.3, -0.2, 0.05, h, w, rows, cols)
    inv = 1.0 / 0.05
    expected = [(math.floor((y + 0.2) * inv), math.floor((x + 0.3) * inv)) for (x, y), hit in zip(ends, hits) if hit]
    expected = [(j, i) for j, i in expected if 0 <= j < h and 0 <= i < w]
    assert list(zip(rows[:count].tolist(), cols[:count].tolist())) == expected


@pytest.mark.parametrize("seed", range(4))
def test_mark_tiles_matches_reference(seed):
    rng = np.random.default_rng(seed)
    h, w, tile = int(rng.integers(1, 50)), int(rng.integers(1, 50)), int(rng.integers(1, 9))
    margin = int(rng.integers(0, 12))
    rows, cols = rng.integers(0, h, 20), rng.integers(0, w, 20)
    dirty = np.zeros((-(-h // tile), -(-w // tile)), bool)
    F.mark_tiles(rows, cols, margin, tile, dirty)
    expected = np.zeros_like(dirty)
    for j, i in zip(rows, cols):
        for t in range(dirty.shape[0]):
            for u in range(dirty.shape[1]):
                if t * tile <= j + margin and j - margin < (t + 1) * tile \
                        and u * tile <= i + margin and i - margin < (u + 1) * tile:
                    expected[t, u] = True
    np.testing.assert_array_equal(dirty, expected)


@pytest.mark.parametrize("seed", range(4))
def test_refresh_tiles_redoes_exactly_the_marked_tiles(seed):
    rng = np.random.default_rng(seed)
    h, w, tile = int(rng.integers(5, 40)), int(rng.integers(5, 40)), int(rng.integers(1, 9))
    obstacle = rng.random((h, w)) < 0.2
    offsets = rng.random((h, w, 2)).astype(np.float32)
    counts = rng.integers(0, 50, (h, w)).astype(np.uint8)
    squared = rng.integers(0, 30, (h, w)).astype(np.float64)
    near_col, near_row = rng.integers(0, w, (h, w)).astype(np.int32), rng.integers(0, h, (h, w)).astype(np.int32)
    shape = (-(-h // tile), -(-w // tile))
    surface_tiles, table_tiles = rng.random(shape) < 0.4, rng.random(shape) < 0.4
    surface = np.full((h, w, 2), -1.0, np.float32)
    points = np.full((h, w, 2), -1.0, np.float32)
    F.refresh_tiles(surface_tiles, table_tiles, tile, obstacle, offsets, counts, 0.75, squared, near_col, near_row,
                    20.0, surface, points)
    full_surface = np.full((h, w, 2), -1.0, np.float32)
    K.surface_points(obstacle, offsets, counts, 0.75, 0, h, 0, w, full_surface)
    full_points = np.empty((h, w, 2), np.float32)
    K.nearest_point_table(squared, near_col, near_row, surface, 20.0, 0, h, 0, w, full_points)
    in_surface = np.kron(surface_tiles, np.ones((tile, tile), bool))[:h, :w]
    in_table = np.kron(table_tiles, np.ones((tile, tile), bool))[:h, :w]
    np.testing.assert_array_equal(surface[in_surface], full_surface[in_surface])
    assert np.all(surface[~in_surface] == -1.0)
    np.testing.assert_array_equal(points[in_table], full_points[in_table])
    assert np.all(points[~in_table] == -1.0)


@pytest.mark.parametrize("seed", range(6))
def test_flip_obstacles_near_finds_the_flips_of_a_window_scan(seed):
    rng = np.random.default_rng(seed)
    h, w, tile = int(rng.integers(2, 40)), int(rng.integers(2, 40)), int(rng.integers(1, 9))
    cells = rng.integers(-20, 20, (h, w)).astype(np.int8)
    obstacle = cells > 0
    tiles = np.zeros((-(-h // tile), -(-w // tile)), np.int32)
    for j, i in zip(*np.nonzero(obstacle)):
        tiles[j // tile, i // tile] += 1
    r0, c0 = int(rng.integers(0, h)), int(rng.integers(0, w))
    r1, c1 = int(rng.integers(r0, h + 1)), int(rng.integers(c0, w + 1))
    # inside the window cells lose log-odds anywhere and gain them only where a return landed
    hit_rows, hit_cols = rng.integers(r0, max(r1, r0 + 1), 15), rng.integers(c0, max(c1, c0 + 1), 15)
    keep = (hit_rows < r1) & (hit_cols < c1)
    hit_rows, hit_cols = hit_rows[keep], hit_cols[keep]
    new = cells.astype(int)
    new[r0:r1, c0:c1] -= rng.integers(0, 15, (r1 - r0, c1 - c0))
    np.add.at(new, (hit_rows, hit_cols), 12)
    cells = np.clip(new, -128, 127).astype(np.int8)
    reference = obstacle.copy()
    rows, cols = np.empty(h * w, np.int64), np.empty(h * w, np.int64)
    expected = K.flip_obstacles(cells, 0, reference, r0, r1, c0, c1, rows, cols)
    expected_cells = sorted(zip(rows[:expected].tolist(), cols[:expected].tolist()))
    count = F.flip_obstacles_near(cells, 0, obstacle, tiles, tile, r0, r1, c0, c1, hit_rows, hit_cols, rows, cols)
    assert sorted(zip(rows[:count].tolist(), cols[:count].tolist())) == expected_cells
    np.testing.assert_array_equal(obstacle, reference)
    for t in range(tiles.shape[0]):
        for u in range(tiles.shape[1]):
            assert tiles[t, u] == obstacle[t * tile:(t + 1) * tile, u * tile:(u + 1) * tile].sum()
