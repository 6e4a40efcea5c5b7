"""Global localization and kidnapping recovery end to end on the simulated robot, SLAM_STATUS, and `mbot slam --global`."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lcmtypes import slam_status_t
from mbot import channels
from mbot.cli import main
from mbot.grid import OccupancyGrid
from mbot.stack.headless import HeadlessParams, HeadlessRobot
from mbot.maps.mapfile import write_map
from mbot.messages import MessageError, motor_command_to_msg, slam_status_from_msg, slam_status_to_msg
from mbot.robot.sim.survey import surveyed_map
from mbot.robot.sim.worlds import make_world
from mbot.slam_status import GLOBAL, MAPPING, TRACKING, SlamStatus
from explore.localization_trial import TrialParams, run_trial
from slam.global_localization import GlobalLocalizationParams, RelocalizingFilter
from slam.node import SlamNode, SlamNodeParams
from slam.slam import LOCALIZATION_ONLY, SlamParams


def test_converges_from_an_unknown_start_in_an_asymmetric_world_within_30_s():
    result = run_trial(TrialParams(world="boxes", world_seed=7, seed=7))
    assert result.success, (result.error_m, result.error_rad, result.localized)
    assert result.localized_after_s is not None and result.localized_after_s <= 30.0
    assert result.error_m <= 0.05 and result.error_rad <= 0.05
    assert result.legs >= 1 and result.collisions == 0 and result.recoveries == 0
    # the estimate was right before SLAM said so: localized waits for a tight spread and 0.5 m of travel
    assert result.estimate_right_after_s is not None and result.estimate_right_after_s <= result.localized_after_s


def test_a_kidnapping_is_detected_and_recovered():
    result = run_trial(TrialParams(world="maze", world_seed=3, seed=3, kidnap_at_s=4.0, duration_s=30.0))
    assert result.false_alarms == 0
    assert result.detected_after_s is not None and result.detected_after_s < 2.0
    assert result.recoveries == 1 and result.success
    assert result.localized_after_s is not None and result.localized_after_s > result.detected_after_s


def test_without_recovery_a_kidnapped_filter_stays_wrong_and_says_it_is_localized():
    result = run_trial(TrialParams(world="maze", world_seed=3, seed=3, kidnap_at_s=4.0, duration_s=5.0,
                                   localization=GlobalLocalizationParams(recover_kidnapping=False)))
    assert result.detected_after_s is None and result.recoveries == 0 and result.wrongly_localized


def localization_slam(world_name="boxes", world_seed=7, **global_params):
    world, home = make_world(world_name, world_seed)
    params = SlamParams(mode=LOCALIZATION_ONLY, global_localization=GlobalLocalizationParams(**global_params))
    return world, home, SlamNode(SlamNodeParams(slam=params, start_pose=home, seed=1), grid=surveyed_map(world))


def test_spread_decides_convergence_and_particles_shrink_to_the_tracking_count():
    world, home, slam = localization_slam(unknown_start=True, min_travel_m=0.0)
    with HeadlessRobot(world, home, HeadlessParams(seed=1, motion=None), extra_nodes=[slam]) as bot:
        statuses = bot.runner.collect(channels.SLAM_STATUS, slam_status_t)
        for _ in range(60):  # turn in place: no travel needed with min_travel_m = 0
            bot.runner.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(0.0, 1.0, bot.runner.now_us()))
            bot.run_for(0.1)
    s = [slam_status_from_msg(m) for m in statuses]
    first = next(k for k, st in enumerate(s) if st.localized)
    g = GlobalLocalizationParams()
    assert all(st.mode == GLOBAL and st.num_particles <= g.global_particles for st in s[:first])
    assert s[0].num_particles == g.global_particles
    assert s[0].position_spread_m > 1.0 and s[0].heading_spread_rad > 1.0    # spread over the whole room
    assert s[first].position_spread_m <= g.converged_position_m and s[first].heading_spread_rad <= g.converged_heading_rad
    assert all(st.mode == TRACKING and st.localized for st in s[first:])
    kld = SlamParams().filter.kld  # the adaptive count while tracking
    assert kld.min_particles <= s[-1].num_particles <= kld.max_particles < g.global_particles
    pf = slam.slam.filter
    assert isinstance(pf, RelocalizingFilter) and pf.localized


def test_without_travel_a_turn_in_place_never_counts_as_localized():
    world, home, slam = localization_slam(unknown_start=True)
    with HeadlessRobot(world, home, HeadlessParams(seed=1, motion=None), extra_nodes=[slam]) as bot:
        for _ in range(40):
            bot.runner.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(0.0, 1.0, bot.runner.now_us()))
            bot.run_for(0.1)
        status = slam.slam.status(0)
        assert status.mode == GLOBAL and not status.localized
        assert status.position_spread_m < 0.1      # the particles agree, but the robot has not driven yet


def test_a_known_start_tracks_and_mapping_slam_reports_itself_localized():
    world, home, slam = localization_slam()
    mapping = SlamNode(SlamNodeParams(start_pose=home))
    with HeadlessRobot(world, home, HeadlessParams(seed=2, motion=None), extra_nodes=[slam]) as bot:
        statuses = bot.runner.collect(channels.SLAM_STATUS, slam_status_t)
        bot.run_for(1.0)
    assert statuses and all(slam_status_from_msg(m).mode == TRACKING and m.localized for m in statuses)
    with HeadlessRobot(world, home, HeadlessParams(seed=2, motion=None), extra_nodes=[mapping]) as bot:
        statuses = bot.runner.collect(channels.SLAM_STATUS, slam_status_t)
        bot.run_for(1.0)
    assert statuses and all(slam_status_from_msg(m).mode == MAPPING and m.localized for m in statuses)


def test_slam_status_round_trips_and_refuses_an_unknown_mode():
    status = SlamStatus(123, GLOBAL, False, 1.5, 2.5, 5000, -0.25, -0.2, 3)
    back = slam_status_from_msg(slam_status_t.decode(slam_status_to_msg(status).encode()))
    assert back == SlamStatus(123, GLOBAL, False, 1.5, 2.5, 5000, -0.25, pytest.approx(-0.2), 3)
    msg = slam_status_to_msg(status)
    msg.mode = 9
    with pytest.raises(MessageError, match="mode 9"):
        slam_status_from_msg(msg)
    with pytest.raises(ValueError):
        SlamStatus(0, "lost", False)


@pytest.mark.parametrize("args, words", [
    (["--global"], "need --map"),
    (["--no-recovery"], "need --map"),
    (["--global", "--start-pose", "0", "0", "0"], "no --start-pose"),
])
def test_slam_cli_refuses_global_options_that_do_not_fit(args, words, tmp_path, capsys):
    world, _ = make_world("boxes", 1)
    if "--start-pose" in args:
        write_map(surveyed_map(world), tmp_path / "w.map")
        args = ["--map", str(tmp_path / "w.map"), *args]
    assert main(["slam", *args, "--log", str(tmp_path / "none.log")]) == 2
    assert words in capsys.readouterr().err


def test_slam_cli_refuses_global_localization_on_a_map_without_free_space(tmp_path, capsys):
    write_map(OccupancyGrid(np.full((20, 20), 100, np.int8), 0.0, 0.0, 0.05), tmp_path / "solid.map")
    assert main(["slam", "--map", str(tmp_path / "solid.map"), "--global", "--log", str(tmp_path / "x.log")]) == 2
    assert "nowhere to start global localization" in capsys.readouterr().err


def test_surveyed_map_keeps_only_wall_faces_occupied():
    world, _ = make_world("loop", 2)
    grid = surveyed_map(world)
    walls = world.walls.astype(bool)
    assert (grid.cells[~walls] < 0).all()
    occupied = grid.cells > 0
    assert occupied.sum() < walls.sum() and (occupied <= walls).all()
    # every occupied cell touches the floor, every wall cell touching the floor is occupied
    floor = np.pad(~walls, 1)
    h, w = walls.shape
    touches = np.zeros_like(walls)
    for dj in (-1, 0, 1):
        for di in (-1, 0, 1):
            touches |= floor[1 + dj:1 + dj + h, 1 + di:1 + di + w]
    assert np.array_equal(occupied, walls & touches)
    assert math.isclose(grid.meters_per_cell, world.meters_per_cell) and (grid.cells[walls & ~touches] == 0).all()
