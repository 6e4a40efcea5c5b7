"""The simulator's numba kernels against slow, obvious Python references on random and edge inputs."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest

from mbot.robot.sim import _kernels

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


def _reference_disc_hits(walls, x, y, r, origin=ORIGIN, cell=CELL):
    h, w = walls.shape
    if x - origin[0] < r or y - origin[1] < r or origin[0] + w * cell - x < r or origin[1] + h * cell - y < r:
        return True                               # the disc pokes out of the grid (the world's edge)
    for j, i in zip(*np.nonzero(walls)):
        lo_x, lo_y = origin[0] + i * cell, origin[1] + j * cell
        nx, ny = min(max(x, lo_x), lo_x + cell), min(max(y, lo_y), lo_y + cell)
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


def _reference_integrate(state, wheels, body, slip, patches, base_surface, walls, origin, cell, dts):
    """The robot physics of `integrate_motion`, written out plainly, one substep at a time."""
    k = _kernels
    s = [float(v) for v in state]
    poses = []
    for dt in dts:
        x, y, theta = s[k.X], s[k.Y], s[k.THETA]
        gain = 1.0
        if body[k.SAG_PER_S] > 0 or body[k.LOAD_SAG] > 0:
            gain = max(body[k.MIN_GAIN], (1 - body[k.SAG_PER_S] * s[k.DRIVING_S])
                       * (1 - body[k.LOAD_SAG] * (abs(s[k.DUTY_L]) + abs(s[k.DUTY_R])) / 2))
        if s[k.DUTY_L] or s[k.DUTY_R]:
            s[k.DRIVING_S] += dt
        half_base = body[k.WHEEL_BASE] / 2
        contacts = [(x - math.sin(theta) * half_base, y + math.cos(theta) * half_base),
                    (x + math.sin(theta) * half_base, y - math.cos(theta) * half_base)]
        surfaces = []
        for cx, cy in contacts:
            inside = [row for row in patches if row[0] <= cx < row[2] and row[1] <= cy < row[3]]
            surfaces.append(inside[-1][4:] if inside else base_surface)
        ground, accel = [], []
        for w in (0, 1):
            slope, intercept, tau, diameter, _ = wheels[w]
            duty = s[k.DUTY_L + w]
            magnitude = min(abs(duty), 1.0) - intercept
            target = math.copysign(surfaces[w][0] * gain * magnitude / slope, duty) if magnitude > 0 else 0.0
            old = s[k.SPEED_L + w]
            new = target + (old - target) * math.exp(-dt / tau)
            rolled = target * dt + (old - target) * tau * (1 - math.exp(-dt / tau))
            s[k.SPEED_L + w] = new
            s[k.ANGLE_L + w] += 2 * rolled / body[k.NOMINAL_DIAMETER]
            ground.append(rolled * diameter / body[k.NOMINAL_DIAMETER])
            accel.append((new - old) / dt)
        turn_rate = (ground[1] - ground[0]) / (body[k.WHEEL_BASE] * dt)
        for w in (0, 1):
            fraction, scale = surfaces[w][1], surfaces[w][2]
            dynamic = slip[k.ACCEL_SLIP] * abs(accel[w]) + slip[k.TURN_SLIP] * (turn_rate / slip[k.TURN_REF]) ** 2
            ground[w] *= 1 - min(max(wheels[w][4] * (fraction + scale * dynamic), 0.0), slip[k.MAX_SLIP])
        distance = (ground[0] + ground[1]) / 2
        dtheta = (ground[1] - ground[0]) / body[k.WHEEL_BASE]
        # exact arc: the chord of length 2 R sin(dtheta / 2) at the mean heading
        chord = distance if dtheta == 0 else 2 * (distance / dtheta) * math.sin(dtheta / 2)
        nx, ny = x + chord * math.cos(theta + dtheta / 2), y + chord * math.sin(theta + dtheta / 2)

        def hits(share):
            return _reference_disc_hits(walls, x + share * (nx - x), y + share * (ny - y), body[k.RADIUS],
                                        origin, cell)

        share = 1.0
        if hits(1.0):
            if not s[k.IN_CONTACT]:
                s[k.COLLISIONS] += 1
            s[k.IN_CONTACT] = 1.0
            lo, hi = 0.0, 1 / 32
            if not hits(hi):
                lo, hi = hi, 1.0
                for _ in range(8):
                    lo, hi = ((lo + hi) / 2, hi) if not hits((lo + hi) / 2) else (lo, (lo + hi) / 2)
            share = lo
        else:
            s[k.IN_CONTACT] = 0.0
        s[k.X], s[k.Y] = x + share * (nx - x), y + share * (ny - y)
        speed = share * distance / dt
        s[k.ACCEL], s[k.BODY_V], s[k.BODY_W] = (speed - s[k.BODY_V]) / dt, speed, dtheta / dt
        s[k.THETA] = theta + dtheta
        poses.append((s[k.X], s[k.Y], s[k.THETA]))
    return np.array(s), np.array(poses)


@pytest.mark.parametrize("seed", range(3))
def test_robot_physics_kernel_matches_the_plain_reference(seed):
    rng = np.random.default_rng(seed)
    k = _kernels
    walls = np.zeros((30, 40), np.uint8)
    walls[0, :] = walls[-1, :] = walls[:, 0] = walls[:, -1] = 1
    walls[10:14, 18:21] = 1                                        # a pillar to bump into
    origin, cell = (-1.0, -0.75), 0.05
    wheels = np.array([[0.95 + 0.05 * rng.standard_normal(), 0.05, 0.08, 0.084, 1.1],
                       [0.93, 0.045 + 0.01 * rng.random(), 0.075, 0.0838, 0.9]])
    body = np.array([0.084, 0.157, 0.1, 0.002 * seed, 0.05 * seed, 0.6])
    slip = np.array([0.004, 0.07, math.pi, 0.6])
    patches = np.array([[-1.0, -0.75, 0.0, 0.75, 0.9, 0.02, 1.5], [-0.2, -0.2, 0.3, 0.3, 1.02, 0.005, 2.0]])
    base_surface = np.array([1.0, 0.0, 1.0])
    state = np.zeros(k.STATE_SIZE)
    state[[k.X, k.Y, k.THETA]] = -0.32, -0.15, rng.uniform(-0.3, 0.3)      # facing the pillar
    expected = state.copy()
    for _ in range(150):
        state[k.DUTY_L], state[k.DUTY_R] = expected[k.DUTY_L], expected[k.DUTY_R] = rng.uniform(-0.4, 1.2, 2)
        dts = rng.choice([0.002, 0.001, 0.0005], size=int(rng.integers(1, 6)))
        poses = np.empty((dts.size, 3))
        k.integrate_motion(state, wheels, body, slip, patches, base_surface, walls, origin[0], origin[1], cell,
                           dts, poses)
        expected, expected_poses = _reference_integrate(expected, wheels, body, slip, patches, base_surface, walls,
                                                        origin, cell, dts)
        assert np.allclose(poses, expected_poses, rtol=0, atol=1e-9)
        assert np.allclose(state, expected, rtol=1e-9, atol=1e-9)
    assert state[k.COLLISIONS] >= 1                      # the drive met the pillar: the wall code was compared
