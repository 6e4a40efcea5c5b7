"""Plane-pose arithmetic of mbot.geometry: composition with tuple and pose deltas, inverse, interpolation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mbot.geometry import Pose, compose, interpolate, inverse, relative_pose, relative_poses


def _same(a: Pose, b: Pose) -> bool:
    return (a.x, a.y) == pytest.approx((b.x, b.y)) and math.remainder(a.theta - b.theta, 2 * math.pi) == pytest.approx(0)


def test_a_pose_delta_and_its_tuple_compose_alike_and_keep_their_own_times():
    base, delta = Pose(1.0, 2.0, 0.5, 10), Pose(0.3, -0.2, 1.0, 20)
    as_pose, as_tuple = compose(base, delta), compose(base, (delta.x, delta.y, delta.theta))
    assert _same(as_pose, as_tuple)
    assert (as_pose.utime, as_tuple.utime, compose(base, delta, 30).utime) == (20, 10, 30)
    assert _same(as_pose, Pose(1.0 + math.cos(0.5) * 0.3 + math.sin(0.5) * 0.2,
                               2.0 + math.sin(0.5) * 0.3 - math.cos(0.5) * 0.2, 1.5))


def test_inverse_composes_to_the_identity_both_ways():
    a = Pose(-3.0, 0.7, 2.9, 5)
    for pose in (compose(a, inverse(a)), compose(inverse(a), a)):
        assert _same(pose, Pose(0.0, 0.0, 0.0))
    assert inverse(a).utime == 5


def test_relative_pose_is_the_delta_of_compose():
    a, b = Pose(1.0, -2.0, 2.9), Pose(-0.5, 0.7, -2.8)
    assert _same(compose(inverse(a), b), Pose(*relative_pose(a, b)))


def test_interpolate_at_a_shared_time_is_the_first_pose():
    a, b = Pose(0.0, 0.0, 0.0, 100), Pose(1.0, 1.0, 1.0, 100)
    assert _same(interpolate(a, b, 100), a)


def test_relative_poses_is_relative_pose_row_by_row():
    rng = np.random.default_rng(0)
    base = rng.uniform(-5, 5, (50, 3))
    other = rng.uniform(-5, 5, (50, 3))
    base[0, 2], other[0, 2] = 3.1, -3.1            # a turn across the wrap
    expected = np.array([relative_pose(Pose(*b), Pose(*o)) for b, o in zip(base, other)])
    got = relative_poses(base, other)
    np.testing.assert_allclose(got[:, :2], expected[:, :2], atol=1e-12)
    np.testing.assert_allclose(np.remainder(got[:, 2] - expected[:, 2] + np.pi, 2 * np.pi) - np.pi, 0, atol=1e-12)
