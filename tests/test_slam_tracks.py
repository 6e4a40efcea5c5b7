"""Pose arithmetic, pose tracks (time matching, bad utimes, jumps), evaluation files and the autosave state."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mbot.errors import UserError
from mbot.geometry import Pose, compose, interpolate, relative_pose
from mbot.grid import OccupancyGrid
from slam import autosave
from slam.evaluation import TrackErrors, plot_against_truth, track_errors, write_tum
from mbot.pose_track import PoseTrack, PoseTrackParams


def test_compose_undoes_relative_pose():
    a, b = Pose(1.0, -2.0, 2.9), Pose(-0.5, 0.7, -2.8)
    back = compose(a, relative_pose(a, b))
    assert (back.x, back.y) == pytest.approx((b.x, b.y)) and math.remainder(back.theta - b.theta, 2 * math.pi) == pytest.approx(0)


def test_interpolate_takes_the_short_way_round():
    p = interpolate(Pose(0, 0, 3.0, 0), Pose(2, 4, -3.0, 100), 25)
    assert (p.x, p.y, p.utime) == pytest.approx((0.5, 1.0, 25))
    assert math.remainder(p.theta - (3.0 + 0.25 * (2 * math.pi - 6.0)), 2 * math.pi) == pytest.approx(0)


def test_track_interpolates_and_waits_for_samples_after_the_query():
    track = PoseTrack()
    track.add(Pose(0.0, 0.0, 0.0, 1000))
    track.add(Pose(1.0, 0.0, 0.2, 2000))
    assert track.at(1500).x == pytest.approx(0.5) and track.at(1500).theta == pytest.approx(0.1)
    assert track.at(500).x == 0.0              # before the first sample: the first
    assert track.at(2500) is None              # not known yet ...
    assert track.at(2500, hold=True).x == 1.0  # ... unless held
    assert PoseTrack().at(0, hold=True) is None


def test_track_drops_repeated_old_and_non_finite_samples():
    track = PoseTrack()
    assert track.add(Pose(0, 0, 0, 100))
    assert not track.add(Pose(1, 0, 0, 100))
    assert not track.add(Pose(1, 0, 0, 50))
    assert not track.add(Pose(math.nan, 0, 0, 200))
    s = track.stats
    assert (s.accepted, s.repeated, s.out_of_order, s.not_finite) == (1, 1, 1, 1)


def test_odometry_reset_is_a_jump_the_track_continues_across():
    track = PoseTrack(PoseTrackParams(correct_jumps=True))
    for k in range(11):
        track.add(Pose(0.02 * k, 0.0, 0.0, k * 20_000))     # 1 m/s
    track.add(Pose(0.0, 0.0, 0.0, 220_000))                 # reset to the origin
    track.add(Pose(0.01, 0.0, 0.0, 240_000))                # and on again
    assert track.stats.jumps == 1
    assert track.at(220_000).x == pytest.approx(0.20)
    assert track.at(240_000).x == pytest.approx(0.21) and track.latest.utime == 240_000
    raw = PoseTrack()
    raw.add(Pose(2.0, 0, 0, 0))
    raw.add(Pose(0.0, 0, 0, 10_000))
    assert raw.stats.jumps == 1 and raw.at(10_000).x == 0.0  # without correction the jump is followed


def test_track_keeps_a_bounded_history():
    track = PoseTrack(PoseTrackParams(horizon_s=1.0))
    for k in range(5000):
        track.add(Pose(0.0, 0.0, 0.0, k * 10_000))
    assert len(track) < 200


def test_track_errors_match_known_offsets_and_wrap_headings():
    truth = [Pose(0.1 * k, 0.0, math.pi - 0.01, k * 100_000) for k in range(11)]
    estimate = [Pose(0.1 * (k + 0.5) + 0.03, -0.04, -math.pi + 0.01, k * 100_000 + 50_000) for k in range(12)]
    errors = track_errors(estimate, truth)
    assert errors.utimes.size == 10  # the last estimate lies after the truth ends
    assert errors.rms == pytest.approx((0.03, 0.04, 0.02))
    assert errors.mean_rms == pytest.approx(0.03)
    assert "RMS error in theta  0.0200 rad" in errors.table()
    assert all(math.isnan(v) for v in TrackErrors(np.zeros(0), np.zeros((0, 3))).rms)


def test_tum_file_holds_seconds_position_and_quaternion(tmp_path):
    path = tmp_path / "t.tum"
    write_tum(path, [Pose(1.5, -2.0, math.pi / 2, 1_700_000_000_250_000)])
    fields = [float(v) for v in path.read_text().split()]
    assert fields[:4] == pytest.approx([1_700_000_000.25, 1.5, -2.0, 0.0])
    assert fields[4:] == pytest.approx([0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)])


def test_fig15_plot_is_written(tmp_path):
    truth = [Pose(math.cos(k / 10), math.sin(k / 10), k / 10, k * 100_000) for k in range(60)]
    estimate = [Pose(p.x + 0.01, p.y, p.theta, p.utime) for p in truth]
    grid = OccupancyGrid.unknown(40, 40, 0.05)
    plot_against_truth(tmp_path / "fig.png", estimate, truth, grid)
    assert (tmp_path / "fig.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_autosave_round_trip_and_resume_pose(tmp_path):
    grid = OccupancyGrid.unknown(30, 20, 0.05)
    grid.cells[3, 4] = 99
    prefix = tmp_path / "state"
    autosave.save(prefix, grid, Pose(1.0, 2.0, 0.5, 5_000_000), Pose(0.2, 0.0, 0.1, 5_000_000))
    state = autosave.load(prefix)
    assert state.grid == grid and state.pose == Pose(1.0, 2.0, 0.5, 5_000_000)
    # 1.5 m ahead since the save: the saved pose moved by as much, or (the firmware restarted) not moved
    moved, kept = state.resume_candidates(Pose(0.2 + 1.5 * math.cos(0.1), 1.5 * math.sin(0.1), 0.1, 9_000_000))
    assert (moved.x, moved.y, moved.theta) == pytest.approx((1.0 + 1.5 * math.cos(0.5), 2.0 + 1.5 * math.sin(0.5), 0.5))
    assert (kept.x, kept.y, kept.theta, kept.utime) == (1.0, 2.0, 0.5, 9_000_000)
    [older] = state.resume_candidates(Pose(0.0, 0.0, 0.0, 1_000))  # odometry from before the save: another run
    assert (older.x, older.y, older.theta) == (1.0, 2.0, 0.5)


def test_autosave_bad_files_are_user_errors(tmp_path):
    with pytest.raises(UserError, match="state.map"):
        autosave.load(tmp_path / "state")
    autosave.save(tmp_path / "state", OccupancyGrid.unknown(3, 3, 0.05), Pose(0, 0, 0), Pose(0, 0, 0))
    (tmp_path / "state.pose").write_text("1 2 3\n")
    with pytest.raises(UserError, match="state.pose"):
        autosave.load(tmp_path / "state")
    (tmp_path / "state.pose").write_text("1 nan 0 0 1 0 0 0\n")
    with pytest.raises(UserError, match="not finite"):
        autosave.load(tmp_path / "state")
