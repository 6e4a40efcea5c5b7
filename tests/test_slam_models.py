"""SLAM components one by one: beams, action model, mapping, sensor models, particle filter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mbot.geometry import Pose
from mbot.scan import LidarScan
from mbot.testkit.boxworld import Drive, room, scan_at
from slam.action_model import ActionModel, ActionModelParams, Motion, decompose
from slam.beams import prepare_beams, reference_time_us
from slam.mapping import Mapper, MappingParams
from slam.particle_filter import ParticleFilter, ParticleFilterParams
from slam.sensor_model import (LikelihoodField, SensorModelParams, SimplifiedLikelihoodField, make_sensor_model,
                               subsample)

T0 = 1_700_000_000_000_000
ROOM = room(4.0, 3.0, x0=-1.0, y0=-1.0) + [(1.5, 0.5, 1.8, 0.8)]


def scan_of(ranges, thetas=None, times=None, utime=T0):
    ranges = np.asarray(ranges, np.float32)
    n = ranges.size
    thetas = np.linspace(0, 2 * np.pi, n, endpoint=False) if thetas is None else thetas
    times = np.full(n, utime) if times is None else times
    return LidarScan(utime, ranges, np.asarray(thetas, np.float32), np.asarray(times, np.int64),
                     np.zeros(n, np.float32))


def room_scan(pose: Pose, beams=300, noise=0.0, seed=0):
    still = Drive(pose, [(0.0, 0.0, 1.0)])
    return scan_at(ROOM, still, 0.5, T0, beams=beams, noise_m=noise, rng=np.random.default_rng(seed))


# --- beams ------------------------------------------------------------------------------------------------

def test_bad_beams_are_dropped_and_counted_by_reason():
    beams = prepare_beams(scan_of([1.0, np.nan, np.inf, -0.5, 0.0, 0.1, 0.15, 20.0, 2.0]), None, Pose(0, 0, 0),
                          None, 0.15, 12.0)
    c = beams.counts
    assert (c.not_finite, c.negative, c.no_return, c.too_short, c.beyond_max, c.used) == (2, 1, 1, 2, 1, 3)
    assert beams.ranges.tolist() == pytest.approx([1.0, 12.0, 2.0])
    assert beams.hits.tolist() == [True, False, True]  # beyond max range: free up to 12 m, no obstacle


def test_nan_angle_drops_the_beam():
    beams = prepare_beams(scan_of([1.0, 1.0], thetas=[0.0, np.nan]), None, Pose(0, 0, 0), None, 0.15, 12.0)
    assert len(beams) == 1 and beams.counts.not_finite == 1


def test_angles_grow_clockwise():
    beams = prepare_beams(scan_of([1.0, 2.0], thetas=[0.0, np.pi / 2]), None, Pose(0, 0, 0), None, 0.15, 12.0)
    np.testing.assert_allclose(beams.ends, [[1.0, 0.0], [0.0, -2.0]], atol=1e-6)  # 90 deg clockwise = -y


def test_moving_scan_correction_interpolates_each_beam_origin_by_its_time():
    # The robot drove 0.1 m along +x during the scan; beam k was measured at fraction k/4 of the way.
    times = T0 - 100_000 + np.arange(1, 5) * 25_000
    scan = scan_of([1.0] * 4, thetas=[0.0] * 4, times=times, utime=int(times[-1]))
    previous, current = Pose(0.0, 0.0, 0.0, T0 - 100_000), Pose(0.1, 0.0, 0.0, T0)
    beams = prepare_beams(scan, previous, current, T0 - 100_000, 0.15, 12.0)
    np.testing.assert_allclose(beams.starts[:, 0], [-0.075, -0.05, -0.025, 0.0], atol=1e-9)
    np.testing.assert_allclose(beams.ends[:, 0], beams.starts[:, 0] + 1.0)
    # a turn: the first beam left while the robot still faced 90 degrees to the right of its final heading
    turned = prepare_beams(scan, Pose(0, 0, -0.4, T0 - 100_000), Pose(0, 0, 0.0, T0), T0 - 100_000, 0.15, 12.0)
    headings = np.arctan2(turned.ends[:, 1] - turned.starts[:, 1], turned.ends[:, 0] - turned.starts[:, 0])
    np.testing.assert_allclose(headings, [-0.3, -0.2, -0.1, 0.0], atol=1e-6)


def test_reference_time_is_the_last_beam_unless_beam_times_are_implausible():
    assert reference_time_us(scan_of([1, 1], times=[T0 - 50_000, T0 - 10_000])) == T0 - 10_000
    assert reference_time_us(scan_of([1, 1], times=[0, 0])) == T0
    assert reference_time_us(scan_of([])) == T0


# --- action model -----------------------------------------------------------------------------------------

def test_decompose_forward_backward_and_turn_in_place():
    m = decompose(Pose(1.0, 1.0, 0.5), Pose(1.0 + math.cos(0.7), 1.0 + math.sin(0.7), 1.0))
    assert (m.rot1, m.trans, m.rot2) == pytest.approx((0.2, 1.0, 0.3))
    back = decompose(Pose(0.0, 0.0, 0.0), Pose(-0.5, 0.02, 0.01))
    assert back.trans == pytest.approx(-math.hypot(0.5, 0.02))
    assert abs(back.rot1) < 0.05 and back.rot1 + back.rot2 == pytest.approx(0.01)
    turn = decompose(Pose(0.0, 0.0, 3.0), Pose(1e-5, 0.0, -3.0))
    assert turn.rot1 == 0.0 and turn.rot2 == pytest.approx(2 * math.pi - 6.0)
    assert decompose(Pose(1, 2, 3), Pose(1, 2, 3)).is_zero


def test_action_model_spread_follows_the_seed_equations():
    model = ActionModel(ActionModelParams(k1=0.01, k2=0.005, k3=0.01, k4=0.001))
    motion = Motion(0.2, 0.5, -0.1)
    s1, st, s2 = model.sigmas(motion)
    assert s1 == pytest.approx(math.sqrt(0.01 * 0.04 + 0.005 * 0.25))
    assert st == pytest.approx(math.sqrt(0.01 * 0.25 + 0.001 * (0.04 + 0.01)))
    assert s2 == pytest.approx(math.sqrt(0.01 * 0.01 + 0.005 * 0.25))
    poses = np.zeros((20000, 3))
    model.apply(poses, motion, np.random.default_rng(0))
    distance = np.hypot(poses[:, 0], poses[:, 1])
    assert distance.mean() == pytest.approx(0.5, abs=0.003) and distance.std() == pytest.approx(st, rel=0.05)
    assert poses[:, 2].mean() == pytest.approx(0.1, abs=0.003)
    assert poses[:, 2].std() == pytest.approx(math.hypot(s1, s2), rel=0.05)


def test_reversing_moves_particles_backwards_with_small_spread():
    model = ActionModel()
    poses = np.zeros((5000, 3))
    model.apply(poses, model.motion(Pose(0, 0, 0), Pose(-0.3, 0, 0)), np.random.default_rng(1))
    assert poses[:, 0].mean() == pytest.approx(-0.3, abs=0.005)
    assert np.abs(poses[:, 2]).max() < 0.2  # rot1 was not ~pi


def test_no_motion_leaves_particles_untouched():
    poses = np.random.default_rng(2).normal(size=(100, 3))
    before = poses.copy()
    ActionModel().apply(poses, Motion(0.0, 0.0, 0.0), np.random.default_rng(3))
    np.testing.assert_array_equal(poses, before)


# --- mapping ----------------------------------------------------------------------------------------------

def test_a_scan_marks_walls_occupied_and_the_room_free():
    mapper = Mapper(MappingParams(width_m=6, height_m=6))
    pose = Pose(0.3, 0.4, 0.2)
    mapper.update(prepare_beams(room_scan(pose), None, pose, None, 0.15, 12.0), pose)
    grid = mapper.grid
    i, j = grid.cell_of(0.8, 0.4)
    assert grid.cells[j, i] < 0                       # between robot and wall: free
    i, j = grid.cell_of(-1.0 - 1e-6, 0.4)
    assert grid.cells[j, i] > 0                       # the left wall's face
    i, j = grid.cell_of(-1.5, 0.4)
    assert grid.cells[j, i] == 0                      # behind the wall: unknown
    assert mapper.hit_offsets[j, i].tolist() == [0.5, 0.5] and mapper.hit_counts[j, i] == 0


def test_hit_and_miss_odds_are_parameters_and_saturate():
    mapper = Mapper(MappingParams(rule="seed", hit_odds=100, miss_odds=70, width_m=6, height_m=6))
    pose = Pose(0.0, 0.0, 0.0)
    beams = prepare_beams(room_scan(pose), None, pose, None, 0.15, 12.0)
    for _ in range(3):
        mapper.update(beams, pose)
    assert mapper.grid.cells.max() == 127 and mapper.grid.cells.min() == -128


def test_the_map_grows_when_the_robot_leaves_it_and_keeps_what_it_held():
    mapper = Mapper(MappingParams(width_m=1.0, height_m=1.0, grow_margin_m=0.5))
    pose = Pose(0.0, 0.0, 0.0)
    beams = prepare_beams(room_scan(pose), None, pose, None, 0.15, 12.0)
    mapper.update(beams, pose)
    grid = mapper.grid
    assert grid.width_m >= 4.5 and grid.height_m >= 3.5 and mapper.times_grown == 1
    far = Pose(30.0, -20.0, 1.0)  # a pose far off the map (a bad estimate): the map grows again
    mapper.update(beams, far)
    assert mapper.grid.contains_point(30.0, -20.0) and mapper.times_grown == 2
    i, j = mapper.grid.cell_of(-1.0 - 1e-6, 0.0)
    assert mapper.grid.cells[j, i] > 0


def test_without_growth_beams_off_the_map_are_clipped_and_counted():
    mapper = Mapper(MappingParams(width_m=1.0, height_m=1.0, grow=False))
    pose = Pose(0.0, 0.0, 0.0)
    beams = prepare_beams(room_scan(pose), None, pose, None, 0.15, 12.0)
    mapper.update(beams, pose)
    mapper.update(beams, Pose(500.0, 500.0, 0.0))
    assert mapper.grid.width == 20 and mapper.beams_clipped == 2 * len(beams)


def test_growth_stops_at_the_maximum_size():
    mapper = Mapper(MappingParams(width_m=2.0, height_m=2.0, max_side_m=3.0))
    pose = Pose(0.0, 0.0, 0.0)
    mapper.update(prepare_beams(room_scan(pose), None, pose, None, 0.15, 12.0), pose)
    assert mapper.grid.width == 40 and mapper.beams_clipped > 0


# --- sensor models ----------------------------------------------------------------------------------------

def mapped_room(noise=0.005):
    mapper = Mapper()
    for k in range(5):
        pose = Pose(0.1 * k, 0.05 * k, 0.1 * k)
        mapper.update(prepare_beams(room_scan(pose, noise=noise, seed=k), None, pose, None, 0.15, 12.0), pose)
    return mapper


@pytest.mark.parametrize("model", ["likelihood_field", "simplified"])
def test_the_true_pose_scores_best(model):
    mapper = mapped_room()
    truth = Pose(0.25, 0.1, 0.3)
    beams = prepare_beams(room_scan(truth, noise=0.005, seed=9), None, truth, None, 0.15, 12.0)
    offsets = [(0, 0, 0), (0.1, 0, 0), (0, -0.1, 0), (0, 0, 0.1), (0.3, 0.2, -0.2)]
    poses = np.array([(truth.x + dx, truth.y + dy, truth.theta + dt) for dx, dy, dt in offsets])
    scores = make_sensor_model(SensorModelParams(model=model)).log_weights(poses, beams, mapper)
    assert np.isfinite(scores).all() and scores.argmax() == 0


def test_likelihood_field_resolves_a_wall_face_on_a_cell_boundary():
    # Wall face exactly on a cell boundary: returns fall in the cells on both sides, yet the field still
    # peaks at the face, within a fraction of a cell.
    mapper = Mapper(MappingParams(origin_x_m=-5.0, origin_y_m=-5.0))
    for k in range(10):
        pose = Pose(0.0, 0.0, 0.0)
        mapper.update(prepare_beams(room_scan(pose, noise=0.01, seed=k), None, pose, None, 0.15, 12.0), pose)
    beams = prepare_beams(room_scan(Pose(0, 0, 0), noise=0.01, seed=99), None, Pose(0, 0, 0), None, 0.15, 12.0)
    shifts = np.linspace(-0.03, 0.03, 13)
    poses = np.array([(0.0, dy, 0.0) for dy in shifts])
    scores = LikelihoodField().log_weights(poses, beams, mapper)
    assert abs(shifts[scores.argmax()]) <= 0.005


def test_beams_off_the_map_score_like_beams_far_from_any_obstacle():
    field = LikelihoodField()
    mapper = mapped_room()
    pose = Pose(0, 0, 0)
    beams = prepare_beams(room_scan(pose), None, pose, None, 0.15, 12.0)
    far = np.array([[1e4, -1e4, 0.0]])
    assert field.log_weights(far, beams, mapper)[0] == pytest.approx(
        field.far_log_likelihood() * min(len(beams), field.params.max_beams))
    assert np.isfinite(SimplifiedLikelihoodField().log_weights(far, beams, mapper)).all()


def test_subsample_spreads_beams_over_the_scan():
    beams = prepare_beams(scan_of(np.linspace(1, 3, 300)), None, Pose(0, 0, 0), None, 0.15, 12.0)
    picked = subsample(beams, 100)
    assert len(picked) == 100 and picked[0] == 0 and picked[-1] == 299
    assert np.diff(picked).max() <= 4
    assert subsample(beams, 1000).size == 300


# --- particle filter --------------------------------------------------------------------------------------

def make_filter(n=2000, **kw):
    params = ParticleFilterParams(num_particles=n, **kw)
    return ParticleFilter(params, ActionModel(), LikelihoodField(), np.random.default_rng(0))


def test_gaussian_initialisation_around_the_start_pose():
    pf = make_filter(initial_std_xy_m=0.1, initial_std_theta_rad=0.05)
    pf.initialize_gaussian(Pose(1.0, 2.0, math.pi - 0.01), Pose(0, 0, 0))
    assert pf.poses[:, 0].mean() == pytest.approx(1.0, abs=0.01) and pf.poses[:, 1].std() == pytest.approx(0.1, rel=0.1)
    assert (np.abs(pf.poses[:, 2]) <= math.pi).all()
    est = pf.estimate()
    assert abs(math.remainder(est.theta - (math.pi - 0.01), 2 * math.pi)) < 0.01  # circular mean across +-pi


def test_update_only_after_the_minimum_motion():
    pf = make_filter(min_motion_m=0.05, min_rotation_rad=0.1)
    pf.initialize_gaussian(Pose(0, 0, 0), Pose(0, 0, 0))
    assert not pf.has_moved(Pose(0.03, 0.0, 0.05))
    assert pf.has_moved(Pose(0.06, 0.0, 0.0)) and pf.has_moved(Pose(0.0, 0.0, 0.12))
    assert pf.has_moved(Pose(-0.06, 0.0, 0.0))


def test_a_filter_update_pulls_the_particles_to_the_truth():
    mapper = mapped_room()
    truth = Pose(0.2, 0.1, 0.2)
    pf = make_filter(initial_std_xy_m=0.08, initial_std_theta_rad=0.05)
    pf.initialize_gaussian(truth, Pose(0, 0, 0))
    beams = prepare_beams(room_scan(truth, noise=0.005, seed=5), None, truth, None, 0.15, 12.0)
    est = pf.update(Pose(0.0, 0.0, 0.0), beams, mapper)  # no motion: weigh only
    assert math.hypot(est.x - truth.x, est.y - truth.y) < 0.01 and abs(est.theta - truth.theta) < 0.01
    assert pf.weights.sum() == pytest.approx(1.0)


def test_estimate_over_the_best_fraction():
    pf = make_filter(n=10, estimate_top_fraction=0.2)
    poses = np.zeros((10, 3))
    poses[:2, 0] = 5.0
    pf.initialize(poses, Pose(0, 0, 0), weights=np.array([0.3, 0.3] + [0.05] * 8))
    assert pf.estimate().x == pytest.approx(5.0)
