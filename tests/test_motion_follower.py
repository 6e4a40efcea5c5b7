"""Path following maths: eq 15 gain check, polar errors, legs, and the follower on an ideal unicycle."""

from __future__ import annotations

import math

import pytest

from mbot.errors import UserError
from mbot.geometry import Pose, wrap_angle
from mbot.motion.follower import MotionParams, PathFollower, Phase
from mbot.motion.path import split_legs
from mbot.motion.smooth import FAST_GAINS, SLOW_GAINS, PoseFeedbackGains, polar_error

SQUARE = [Pose(0, 0, 0), Pose(1, 0, math.pi / 2), Pose(1, 1, math.pi), Pose(0, 1, -math.pi / 2), Pose(0, 0, 0)]


def test_table_x_gains_satisfy_eq_15():
    assert SLOW_GAINS.stability_margin() == pytest.approx(2.40 - 1.0 - 2 / math.pi * 1.67)
    SLOW_GAINS.check()
    FAST_GAINS.check()


@pytest.mark.parametrize("gains, words", [
    (PoseFeedbackGains(0.0, 2.4, -0.6), "k_rho = 0.0 must be > 0"),
    (PoseFeedbackGains(1.67, 2.4, 0.1), "k_beta = 0.1 must be < 0"),
    (PoseFeedbackGains(4.0, 2.0, -0.6), "must be > 0 (eq 15"),
    (PoseFeedbackGains(math.nan, 2.0, -0.6), "must be finite"),
])
def test_unstable_gains_are_refused_in_one_line(gains, words):
    with pytest.raises(UserError, match=r".*") as err:
        gains.check()
    assert words in str(err.value) and "\n" not in str(err.value)


def test_polar_error_of_a_goal_to_the_left():
    rho, alpha, beta = polar_error(Pose(0, 0, 0), 0.0, 1.0, 0.0)
    assert rho == pytest.approx(1.0)
    assert alpha == pytest.approx(math.pi / 2)
    assert beta == pytest.approx(-math.pi / 2)  # goal heading minus line of sight


def test_square_splits_at_its_corners_and_keeps_the_final_heading():
    legs = split_legs(SQUARE, corner_stop_rad=1.0, interval_m=0.01)
    assert len(legs) == 4
    assert [round(leg.length_m, 6) for leg in legs] == [1.0, 1.0, 1.0, 1.0]
    assert len(legs[0].xy) == 101  # 1 cm interval, seed Table X
    assert legs[0].end_heading_rad == pytest.approx(math.pi / 2)
    assert legs[-1].end_heading_rad == 0.0


def test_gentle_bends_stay_in_one_leg_and_repeated_points_vanish():
    path = [Pose(0, 0, 0), Pose(0.5, 0, 0), Pose(0.5, 0, 0), Pose(1.0, 0.2, 0), Pose(1.5, 0.2, 0)]
    assert len(split_legs(path, corner_stop_rad=1.0, interval_m=0.01)) == 1
    assert len(split_legs(path, corner_stop_rad=0.05, interval_m=0.01)) == 3


def _drive(follower, pose=Pose(0, 0, 0), dt=0.04, max_s=60.0, tau_s=0.08):
    """An ideal unicycle whose speeds lag the command by a first-order tau; returns the trace."""
    x, y, th = pose.x, pose.y, pose.theta
    v_act = w_act = 0.0
    trace = []
    for _ in range(round(max_s / dt)):
        if follower.phase is Phase.REACHED:
            break
        v, w = follower.update(Pose(x, y, th), dt)
        trace.append((x, y, th, v, w))
        for _ in range(4):
            v_act += (v - v_act) * (dt / 4 / tau_s)
            w_act += (w - w_act) * (dt / 4 / tau_s)
            x += v_act * math.cos(th) * dt / 4
            y += v_act * math.sin(th) * dt / 4
            th = wrap_angle(th + w_act * dt / 4)
    return (x, y, th), trace


def _cross_track(x, y):
    return min(abs(y), abs(x - 1), abs(y - 1), abs(x))


@pytest.mark.parametrize("params", [MotionParams(), MotionParams(mode="rtr"), MotionParams.fast(),
                                    MotionParams.fast(mode="rtr")], ids=["smooth", "rtr", "smooth-fast", "rtr-fast"])
def test_square_is_driven_closely_and_ends_at_the_start(params):
    follower = PathFollower(params)
    follower.set_path(SQUARE)
    (x, y, th), trace = _drive(follower)
    assert follower.phase is Phase.REACHED
    assert math.hypot(x, y) < 0.03 and abs(th) < 0.05
    assert max(_cross_track(*t[:2]) for t in trace) < 0.04
    assert max(t[3] for t in trace) == pytest.approx(params.max_speed_mps, abs=0.01)


def test_reached_goal_stays_reached_without_oscillating():
    follower = PathFollower(MotionParams())
    follower.set_path([Pose(0, 0, 0), Pose(0.5, 0, math.pi / 2)])
    (x, y, th), _ = _drive(follower)
    assert follower.phase is Phase.REACHED
    # nudged off its goal (odometry noise), the robot does not start again
    for k in range(50):
        assert follower.update(Pose(x + 0.01 * (-1) ** k, y, th + 0.01), 0.04) == (0.0, 0.0)


def test_goal_behind_turns_in_place_first():
    follower = PathFollower(MotionParams())
    follower.set_path([Pose(0, 0, math.pi), Pose(-1, 0, math.pi)])
    v, w = follower.update(Pose(0, 0, 0), 0.04)
    assert v == 0.0 and w != 0.0 and follower.phase is Phase.TURN
    (x, y, _), trace = _drive(follower)
    assert math.hypot(x + 1, y) < 0.03
    assert min(t[3] for t in trace) >= 0.0  # never reverses
