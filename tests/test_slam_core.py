"""The Slam core API on a synthetic room: each mode, driving backwards, bad odometry, determinism."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mbot.geometry import Pose
from mbot.testkit.boxworld import Drive, odometry_at, room, scan_at, square_drive, true_pose_at
from slam.particle_filter import ParticleFilterParams
from slam.slam import ACTION_ONLY, LOCALIZATION_ONLY, MAPPING_ONLY, Slam, SlamParams

T0 = 1_700_000_000_000_000
ROOM = room(4.0, 3.0, x0=-1.0, y0=-1.0) + [(1.5, 0.5, 1.8, 0.8), (-0.6, 1.4, -0.3, 1.6)]
FAST = SlamParams(filter=ParticleFilterParams(num_particles=300))


def drive_through(slam: Slam, drive: Drive, odometry_scale=1.0, period_s=0.1, noise_m=0.005, until_s=None):
    """Feed every scan of the drive to `slam`; returns the (estimate, truth) pairs."""
    rng = np.random.default_rng(7)
    pairs = []
    k = 1
    end = drive.duration_s if until_s is None else until_s
    while k * period_s <= end + 1e-9:
        t = k * period_s
        scan = scan_at(ROOM, drive, t, T0, period_s, 300, noise_m, rng)
        estimate = slam.update(scan, odometry_at(drive, t, T0, odometry_scale))
        pairs.append((estimate, true_pose_at(drive, t, T0)))
        k += 1
    return pairs


def errors(pairs):
    return np.array([(e.x - t.x, e.y - t.y, math.remainder(e.theta - t.theta, 2 * math.pi)) for e, t in pairs])


def test_full_slam_corrects_odometry_that_overstates_distance_by_5_percent():
    drive = square_drive(1.0, 0.3, 1.2, start=Pose(0.0, 0.0, 0.0))
    slam = Slam(FAST, start_pose=true_pose_at(drive, 0.1, T0))
    pairs = drive_through(slam, drive, odometry_scale=1.05)
    e = errors(pairs)
    assert pairs[0][0] == true_pose_at(drive, 0.1, T0)        # the first pose is the start pose
    rms = np.sqrt((e ** 2).mean(axis=0))
    assert rms[0] < 0.02 and rms[1] < 0.02 and rms[2] < 0.01
    assert np.abs(e[-1, :2]).max() < 0.03                      # odometry alone ends ~0.2 m off
    assert slam.stats.filter_updates > 0.8 * len(pairs)
    grid = slam.grid
    i, j = grid.cell_of(3.0 + 1e-6, 0.5)
    assert grid.cells[j, i] > 0                                # the right wall is in the map


def test_a_robot_that_stands_still_keeps_its_pose_and_never_updates_the_filter():
    still = Drive(Pose(0.5, 0.2, 1.0), [(0.0, 0.0, 2.0)])
    slam = Slam(FAST, start_pose=Pose(0.5, 0.2, 1.0))
    pairs = drive_through(slam, still)
    assert {(e.x, e.y, e.theta) for e, _ in pairs} == {(0.5, 0.2, 1.0)}
    assert slam.stats.filter_updates == 0


def test_driving_backwards():
    drive = Drive(Pose(1.5, 0.0, 0.0), [(-0.3, 0.0, 4.0), (-0.2, 0.4, 3.0)])
    slam = Slam(FAST, start_pose=true_pose_at(drive, 0.1, T0))
    e = errors(drive_through(slam, drive, odometry_scale=1.05))
    assert np.abs(e[:, :2]).max() < 0.03 and np.abs(e[:, 2]).max() < 0.02


def test_mapping_only_maps_from_the_given_poses():
    drive = square_drive(1.0, 0.4, 1.5)
    slam = Slam(dataclasses.replace(FAST, mode=MAPPING_ONLY))
    pairs = []
    for k in range(1, 30):
        t = k * 0.1
        truth = true_pose_at(drive, t, T0)
        pairs.append((slam.update(scan_at(ROOM, drive, t, T0), truth), truth))
    assert all((e.x, e.y, e.theta, e.utime) == (t.x, t.y, t.theta, t.utime) for e, t in pairs)
    assert slam.stats.filter_updates == 0 and (slam.grid.cells > 0).sum() > 100


def test_localization_only_tracks_the_truth_on_a_fixed_map():
    drive = square_drive(1.0, 0.3, 1.2)
    mapper = Slam(dataclasses.replace(FAST, mode=MAPPING_ONLY))
    for k in range(1, 40):
        mapper.update(scan_at(ROOM, drive, k * 0.1, T0), true_pose_at(drive, k * 0.1, T0))
    grid = mapper.grid.copy()
    slam = Slam(dataclasses.replace(FAST, mode=LOCALIZATION_ONLY), start_pose=true_pose_at(drive, 0.1, T0), grid=grid)
    e = errors(drive_through(slam, drive, odometry_scale=0.95, until_s=8.0))
    assert np.abs(e[:, :2]).max() < 0.03
    assert slam.grid == grid  # never modified
    with pytest.raises(ValueError, match="needs a map"):
        Slam(dataclasses.replace(FAST, mode=LOCALIZATION_ONLY))


def test_action_only_is_dead_reckoning():
    drive = Drive(Pose(0.0, 0.0, 0.0), [(0.3, 0.0, 3.0)])
    start = true_pose_at(drive, 0.1, T0)
    slam = Slam(dataclasses.replace(FAST, mode=ACTION_ONLY), start_pose=start)
    final, truth = drive_through(slam, drive, odometry_scale=1.1)[-1]
    assert final.x - start.x == pytest.approx(1.1 * (truth.x - start.x), abs=0.02)  # the odometry's 10 % excess


def test_non_finite_odometry_skips_the_scan_and_is_counted():
    drive = Drive(Pose(0.0, 0.0, 0.0), [(0.0, 0.0, 1.0)])
    slam = Slam(FAST)
    first = slam.update(scan_at(ROOM, drive, 0.1, T0), Pose(0.0, 0.0, 0.0, T0))
    again = slam.update(scan_at(ROOM, drive, 0.2, T0), Pose(math.nan, 0.0, 0.0, T0 + 100_000))
    assert slam.stats.scans_with_bad_pose == 1 and (again.x, again.y, again.theta) == (first.x, first.y, first.theta)


def test_the_same_seed_gives_the_same_trajectory():
    drive = square_drive(0.5, 0.3, 1.2)

    def run(seed):
        slam = Slam(FAST, start_pose=true_pose_at(drive, 0.1, T0), seed=seed)
        return [(e.x, e.y, e.theta) for e, _ in drive_through(slam, drive, odometry_scale=1.05, until_s=3.0)]

    assert run(3) == run(3)
    assert run(3) != run(4)
