"""Numba kernels of the simulator: ray casting, disc-against-walls tests and flood fill on a wall grid.

Every kernel takes the wall grid as a 2-D uint8 array (row = y index, nonzero = wall), its origin and its
cell size in metres. Cells outside the grid count as walls for the robot's body (the world ends there) and
as empty space for the lidar (nothing to reflect a beam).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _axis_start(g, cell, d):
    """Along one axis from grid coordinate g in `cell`, direction component d: (cell step, distance to the
    first cell boundary, distance between boundaries), in cells."""
    if d > 0.0:
        return 1, (cell + 1 - g) / d, 1.0 / d
    if d < 0.0:
        return -1, (g - cell) / -d, -1.0 / d
    return 0, np.inf, np.inf


@njit(cache=True)
def _cast_one(walls, origin_x, origin_y, cell_m, x0, y0, angle, max_range):
    """Distance from (x0, y0) along `angle` to the first wall cell, or inf when none within max_range."""
    height, width = walls.shape
    gx = (x0 - origin_x) / cell_m
    gy = (y0 - origin_y) / cell_m
    i = int(math.floor(gx))
    j = int(math.floor(gy))
    if 0 <= i < width and 0 <= j < height and walls[j, i] != 0:
        return 0.0
    # Amanatides-Woo traversal in cell units: t is the distance travelled, in cells.
    step_i, t_max_x, t_delta_x = _axis_start(gx, i, math.cos(angle))
    step_j, t_max_y, t_delta_y = _axis_start(gy, j, math.sin(angle))
    limit = max_range / cell_m
    while True:
        if t_max_x < t_max_y:
            t = t_max_x
            t_max_x += t_delta_x
            i += step_i
        else:
            t = t_max_y
            t_max_y += t_delta_y
            j += step_j
        if t > limit:
            return np.inf
        inside = 0 <= i < width and 0 <= j < height
        if inside:
            if walls[j, i] != 0:
                return t * cell_m
        else:
            # Outside the grid nothing reflects; stop once the ray moves away from it for good.
            if (i < 0 and step_i <= 0) or (i >= width and step_i >= 0) or \
               (j < 0 and step_j <= 0) or (j >= height and step_j >= 0):
                return np.inf


@njit(cache=True)
def raycast(walls, origin_x, origin_y, cell_m, xs, ys, angles, max_range, out):
    """Fill out[k] with the distance from (xs[k], ys[k]) along angles[k] to the first wall (inf if none)."""
    for k in range(xs.shape[0]):
        out[k] = _cast_one(walls, origin_x, origin_y, cell_m, xs[k], ys[k], angles[k], max_range)


@njit(cache=True)
def disc_hits_wall(walls, origin_x, origin_y, cell_m, x, y, radius):
    """True when the open disc of `radius` at (x, y) overlaps a wall cell or leaves the grid."""
    height, width = walls.shape
    i_lo = int(math.floor((x - radius - origin_x) / cell_m))
    i_hi = int(math.floor((x + radius - origin_x) / cell_m))
    j_lo = int(math.floor((y - radius - origin_y) / cell_m))
    j_hi = int(math.floor((y + radius - origin_y) / cell_m))
    r2 = radius * radius
    for j in range(j_lo, j_hi + 1):
        cy0 = origin_y + j * cell_m
        ny = min(max(y, cy0), cy0 + cell_m)
        for i in range(i_lo, i_hi + 1):
            if 0 <= i < width and 0 <= j < height and walls[j, i] == 0:
                continue
            cx0 = origin_x + i * cell_m
            nx = min(max(x, cx0), cx0 + cell_m)
            if (nx - x) ** 2 + (ny - y) ** 2 < r2:
                return True
    return False


@njit(cache=True)
def clearance_mask(walls, origin_x, origin_y, cell_m, radius, out):
    """out[j, i] = 1 where a disc of `radius` centred on cell (i, j) touches no wall (configuration space)."""
    height, width = walls.shape
    for j in range(height):
        y = origin_y + (j + 0.5) * cell_m
        for i in range(width):
            x = origin_x + (i + 0.5) * cell_m
            out[j, i] = 0 if disc_hits_wall(walls, origin_x, origin_y, cell_m, x, y, radius) else 1


@njit(cache=True)
def flood_fill(mask, start_i, start_j, out):
    """out[j, i] = 1 for every nonzero cell of `mask` 4-connected to (start_i, start_j)."""
    height, width = mask.shape
    out[:, :] = 0
    if not (0 <= start_i < width and 0 <= start_j < height) or mask[start_j, start_i] == 0:
        return
    stack = np.empty(height * width, np.int64)
    top = 0
    stack[top] = start_j * width + start_i
    top += 1
    out[start_j, start_i] = 1
    while top > 0:
        top -= 1
        cell = stack[top]
        j = cell // width
        i = cell - j * width
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            ni = i + di
            nj = j + dj
            if 0 <= ni < width and 0 <= nj < height and mask[nj, ni] != 0 and out[nj, ni] == 0:
                out[nj, ni] = 1
                stack[top] = nj * width + ni
                top += 1


# ---- robot physics ----------------------------------------------------------------------------------------
# The robot's state vector (float64), updated in place by `integrate_motion`:
X, Y, THETA, SPEED_L, SPEED_R, ANGLE_L, ANGLE_R, BODY_V, BODY_W, ACCEL, DRIVING_S, IN_CONTACT, COLLISIONS, \
    DUTY_L, DUTY_R = range(15)
STATE_SIZE = 15
# One row per wheel of `wheels`: steady-state duty = SLOPE * speed + INTERCEPT, lag TAU (s), effective rolling
# DIAMETER (m), SLIP_FACTOR.
SLOPE, INTERCEPT, TAU, DIAMETER, SLIP_FACTOR = range(5)
# `body`: nominal wheel diameter (what the encoders assume), true wheel base, disc radius (m), battery sag
# per second of driving, sag at full load, lowest battery gain.
NOMINAL_DIAMETER, WHEEL_BASE, RADIUS, SAG_PER_S, LOAD_SAG, MIN_GAIN = range(6)
# `slip`: slip per m/s^2 of wheel acceleration, slip at the reference turn rate, that rate (rad/s), maximum.
ACCEL_SLIP, TURN_SLIP, TURN_REF, MAX_SLIP = range(4)
# A surface row: motor gain, constant slip fraction, scale of the dynamic slip. Patches prepend their
# rectangle x_min, y_min, x_max, y_max (m).
GAIN, SLIP_FRACTION, SLIP_SCALE = range(3)


@njit(cache=True)
def motor_steady_speed(duty, slope, intercept, gain):
    """Steady-state rim speed (m/s) for a duty cycle clipped to [-1, 1]; zero inside the dead band."""
    magnitude = min(abs(duty), 1.0) - intercept
    if magnitude <= 0.0:
        return 0.0
    return math.copysign(gain * magnitude / slope, duty)


@njit(cache=True)
def _surface_under(patches, base, x, y):
    """Index of the last patch holding (x, y) in `patches`, or -1 for the base surface."""
    for k in range(patches.shape[0] - 1, -1, -1):
        if patches[k, 0] <= x < patches[k, 2] and patches[k, 1] <= y < patches[k, 3]:
            return k
    return -1


@njit(cache=True)
def _wheel_slip(slip, surface, factor, accel, turn_rate):
    dynamic = slip[ACCEL_SLIP] * abs(accel) + slip[TURN_SLIP] * (turn_rate / slip[TURN_REF]) ** 2
    s = factor * (surface[SLIP_FRACTION] + surface[SLIP_SCALE] * dynamic)
    return min(max(s, 0.0), slip[MAX_SLIP])


@njit(cache=True)
def integrate_motion(state, wheels, body, slip, patches, base_surface, walls, origin_x, origin_y, cell_m, dts, poses):
    """Advance the robot by one substep per entry of `dts` (s), writing x, y, unwrapped theta after each to
    `poses`. Motors: exact first-order lag toward the steady speed. Slip: a share of each wheel's rolled
    distance is lost. Kinematics: an exact arc per substep. Walls: the move stops where the disc touches."""
    nominal = body[NOMINAL_DIAMETER]
    base = body[WHEEL_BASE]
    radius = body[RADIUS]
    to_angle = 2.0 / nominal
    ground = np.empty(2)
    accel = np.empty(2)
    for k in range(dts.shape[0]):
        dt = dts[k]
        x, y, theta = state[X], state[Y], state[THETA]
        duty_l, duty_r = state[DUTY_L], state[DUTY_R]
        gain = 1.0
        if body[SAG_PER_S] > 0.0 or body[LOAD_SAG] > 0.0:
            gain = max(body[MIN_GAIN], (1.0 - body[SAG_PER_S] * state[DRIVING_S])
                       * (1.0 - body[LOAD_SAG] * 0.5 * (abs(duty_l) + abs(duty_r))))
        if duty_l != 0.0 or duty_r != 0.0:
            state[DRIVING_S] += dt
        c, s = math.cos(theta), math.sin(theta)
        # the floor under each wheel's contact point (the left wheel is on the robot's +y side)
        k_l = _surface_under(patches, base_surface, x - 0.5 * s * base, y + 0.5 * c * base)
        k_r = _surface_under(patches, base_surface, x + 0.5 * s * base, y - 0.5 * c * base)
        surface_l = base_surface if k_l < 0 else patches[k_l, 4:]
        surface_r = base_surface if k_r < 0 else patches[k_r, 4:]

        for w in range(2):
            surface = surface_l if w == 0 else surface_r
            duty = duty_l if w == 0 else duty_r
            speed = state[SPEED_L + w]
            target = motor_steady_speed(duty, wheels[w, SLOPE], wheels[w, INTERCEPT], surface[GAIN] * gain)
            decay = math.exp(-dt / wheels[w, TAU])
            new_speed = target + (speed - target) * decay
            rolled = target * dt + (speed - target) * wheels[w, TAU] * (1.0 - decay)
            accel[w] = (new_speed - speed) / dt
            state[SPEED_L + w] = new_speed
            state[ANGLE_L + w] += rolled * to_angle
            ground[w] = rolled * wheels[w, DIAMETER] / nominal
        turn_rate = (ground[1] - ground[0]) / (base * dt)
        ground[0] *= 1.0 - _wheel_slip(slip, surface_l, wheels[0, SLIP_FACTOR], accel[0], turn_rate)
        ground[1] *= 1.0 - _wheel_slip(slip, surface_r, wheels[1, SLIP_FACTOR], accel[1], turn_rate)

        distance = 0.5 * (ground[0] + ground[1])
        dtheta = (ground[1] - ground[0]) / base
        half = 0.5 * dtheta
        chord = distance * (math.sin(half) / half if abs(half) > 1e-9 else 1.0 - half * half / 6.0)
        nx = x + chord * math.cos(theta + half)
        ny = y + chord * math.sin(theta + half)
        share = 1.0
        if disc_hits_wall(walls, origin_x, origin_y, cell_m, nx, ny, radius):
            if state[IN_CONTACT] == 0.0:
                state[COLLISIONS] += 1.0
            state[IN_CONTACT] = 1.0
            lo, hi = 0.0, 1.0 / 32.0          # pushing against the wall: usually not even 1/32 of the move fits
            if not disc_hits_wall(walls, origin_x, origin_y, cell_m, x + hi * (nx - x), y + hi * (ny - y), radius):
                lo, hi = hi, 1.0
                for _ in range(8):            # bisect the largest free share of the move
                    mid = 0.5 * (lo + hi)
                    if disc_hits_wall(walls, origin_x, origin_y, cell_m, x + mid * (nx - x), y + mid * (ny - y),
                                      radius):
                        hi = mid
                    else:
                        lo = mid
            share = lo
        else:
            state[IN_CONTACT] = 0.0
        state[X] = x + share * (nx - x)
        state[Y] = y + share * (ny - y)
        speed_now = share * distance / dt
        state[ACCEL] = (speed_now - state[BODY_V]) / dt
        state[BODY_V] = speed_now
        state[BODY_W] = dtheta / dt
        state[THETA] = theta + dtheta
        poses[k, 0] = state[X]
        poses[k, 1] = state[Y]
        poses[k, 2] = state[THETA]
