"""The simulator's numba kernels against slow, obvious Python references on random and edge inputs."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest

from mbot.sim import _kernels

CELL = 0.05
ORIGIN = (-0.4, 0.3)


def _random_walls(seed, shape=(23, 31), density=0.12):
    rng = np.random.default_rng(seed)
    return (rng.random(shape) < density).astype(np.uint8)


def _reference_ray(walls, x0, y0, angle, max_range):
    """Smallest distance at which the ray enters any wall cell's square (slab test on every wall cell)."""
    dx, dy = math.cos(angle), math.sin(angle)
    best = math.inf
    for j, i in zip(*np.nonzero(walls)):
        lo_x, lo_y = ORIGIN[0] + i * CELL, ORIGIN[1] + j * CELL
        t_near, t_far = -math.inf, math.inf
        for o, d, lo in ((x0, dx, lo_x), (y0, dy, lo_y)):
            if abs(d) < 1e-15:
                if not lo <= o < lo + CELL:
                    t_near, t_far = math.inf, -math.inf
                continue
            t1, t2 = (lo - o) / d, (lo + CELL - o) / d
            t_near, t_far = max(t_near, min(t1, t2)), min(t_far, max(t1, t2))
        if t_near <= t_far and t_far >= 0:
            best = min(best, max(t_near, 0.0))
    return best if best <= max_range else math.inf


def _reference_disc_hits(walls, x, y, r):
    h, w = walls.shape
    if x - ORIGIN[0] < r or y - ORIGIN[1] < r or ORIGIN[0] + w * CELL - x < r or ORIGIN[1] + h * CELL - y < r:
        return True                               # the disc pokes out of the grid (the world's edge)
    for j, i in zip(*np.nonzero(walls)):
        lo_x, lo_y = ORIGIN[0] + i * CELL, ORIGIN[1] + j * CELL
        nx, ny = min(max(x, lo_x), lo_x + CELL), min(max(y, lo_y), lo_y + CELL)
        if (nx - x) ** 2 + (ny - y) ** 2 < r * r:
            return True
    return False


@pytest.mark.parametrize("seed", range(4))
def test_raycast_matches_the_slab_test_reference(seed):
    walls = _random_walls(seed)
    rng = np.random.default_rng(100 + seed)
    h, w = walls.shape
    n = 150
    xs = ORIGIN[0] + rng.uniform(-0.2, w * CELL + 0.2, n)
    ys = ORIGIN[1] + rng.uniform(-0.2, h * CELL + 0.2, n)
    angles = rng.uniform(-math.pi, math.pi, n)
    angles[:8] = [0, math.pi / 2, math.pi, -math.pi / 2, math.pi / 4, 3 * math.pi / 4, 1e-12, -1e-12]
    out = np.empty(n)
    _kernels.raycast(walls, ORIGIN[0], ORIGIN[1], CELL, xs, ys, angles, 0.9, out)
    for k in range(n):
        expected = _reference_ray(walls, xs[k], ys[k], angles[k], 0.9)
        if math.isinf(expected):
            assert math.isinf(out[k]), (k, out[k])
        else:
            assert out[k] == pytest.approx(expected, abs=1e-9), (k, xs[k], ys[k], angles[k])


def test_raycast_edge_cases():
    walls = np.zeros((10, 10), np.uint8)
    walls[:, 9] = 1
    out = np.empty(4)
    x0, y0 = ORIGIN[0] + 0.025, ORIGIN[1] + 0.2
    xs, ys = np.full(4, x0), np.full(4, y0)
    _kernels.raycast(walls, ORIGIN[0], ORIGIN[1], CELL, xs, ys, np.array([0.0, math.pi, 0.0, math.pi / 2]), 5.0, out)
    assert out[0] == pytest.approx(9 * CELL - 0.025)     # straight at the wall column
    assert math.isinf(out[1]) and math.isinf(out[3])      # off the grid: nothing reflects
    inside_wall = np.array([ORIGIN[0] + 9.5 * CELL])
    one = np.empty(1)
    _kernels.raycast(walls, ORIGIN[0], ORIGIN[1], CELL, inside_wall, np.array([y0]), np.array([1.0]), 5.0, one)
    assert one[0] == 0.0                                  # starting inside a wall
    _kernels.raycast(walls, ORIGIN[0], ORIGIN[1], CELL, np.array([x0]), np.array([y0]), np.array([0.0]), 0.3, one)
    assert math.isinf(one[0])                             # the wall lies beyond max range


@pytest.mark.parametrize("seed", range(3))
def test_disc_hits_wall_matches_reference(seed):
    walls = _random_walls(seed, density=0.05)
    rng = np.random.default_rng(seed)
    h, w = walls.shape
    for _ in range(300):
        x = ORIGIN[0] + rng.uniform(-0.1, w * CELL + 0.1)
        y = ORIGIN[1] + rng.uniform(-0.1, h * CELL + 0.1)
        r = rng.uniform(0.01, 0.2)
        assert _kernels.disc_hits_wall(walls, ORIGIN[0], ORIGIN[1], CELL, x, y, r) == _reference_disc_hits(walls, x, y, r)


def test_disc_hits_a_wall_or_the_grid_edge_only_when_it_overlaps():
    walls = np.zeros((10, 10), np.uint8)
    walls[5, 5] = 1
    wall_left = ORIGIN[0] + 5 * CELL
    y = ORIGIN[1] + 5.5 * CELL
    assert not _kernels.disc_hits_wall(walls, ORIGIN[0], ORIGIN[1], CELL, wall_left - 0.1 - 1e-9, y, 0.1)
    assert _kernels.disc_hits_wall(walls, ORIGIN[0], ORIGIN[1], CELL, wall_left - 0.1 + 1e-9, y, 0.1)
    assert not _kernels.disc_hits_wall(walls, ORIGIN[0], ORIGIN[1], CELL, ORIGIN[0] + 0.1 + 1e-9, y, 0.1)
    assert _kernels.disc_hits_wall(walls, ORIGIN[0], ORIGIN[1], CELL, ORIGIN[0] + 0.1 - 1e-9, y, 0.1)


def _reference_flood(mask, si, sj):
    h, w = mask.shape
    out = np.zeros_like(mask)
    if not (0 <= si < w and 0 <= sj < h) or not mask[sj, si]:
        return out
    queue = deque([(si, sj)])
    out[sj, si] = 1
    while queue:
        i, j = queue.popleft()
        for ni, nj in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            if 0 <= ni < w and 0 <= nj < h and mask[nj, ni] and not out[nj, ni]:
                out[nj, ni] = 1
                queue.append((ni, nj))
    return out


@pytest.mark.parametrize("seed", range(4))
def test_flood_fill_matches_breadth_first_reference(seed):
    mask = 1 - _random_walls(seed, density=0.4)
    out = np.empty_like(mask)
    for si, sj in ((0, 0), (5, 7), (30, 22), (-1, 3), (31, 0)):
        _kernels.flood_fill(mask, si, sj, out)
        assert np.array_equal(out, _reference_flood(mask, si, sj))


def test_clearance_mask_matches_disc_reference():
    walls = _random_walls(7, shape=(12, 14), density=0.08)
    out = np.empty_like(walls)
    _kernels.clearance_mask(walls, ORIGIN[0], ORIGIN[1], CELL, 0.07, out)
    for j in range(walls.shape[0]):
        for i in range(walls.shape[1]):
            x, y = ORIGIN[0] + (i + 0.5) * CELL, ORIGIN[1] + (j + 0.5) * CELL
            assert out[j, i] == (not _reference_disc_hits(walls, x, y, 0.07))
