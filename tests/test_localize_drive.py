"""`mbot localize`: free travel against a brute-force reference, the leg choice (longest free beam, turning in
place, revisits, map preference), and the node on the simulated robot (turns toward the beam, never plans into
a wall, stops when localized, silent while localized, stops when SLAM falls silent)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lcmtypes import mbot_motor_command_t, odometry_t, robot_path_t
from mbot import channels
from mbot.geometry import Pose, wrap_angle
from mbot.stack.headless import HeadlessParams, HeadlessRobot
from mbot.messages import pose_to_msg, slam_status_to_msg
from mbot.runtime import SimRunner
from mbot.scan import LidarScan
from mbot.robot.sim.survey import surveyed_map
from mbot.robot.sim.worlds import make_world
from mbot.slam_status import GLOBAL, TRACKING, SlamStatus
from explore.free_travel import free_travel, scan_points
from explore.localize import LocalizeDriveNode, LocalizeDriveParams, Phase, plan_leg
from mbot.testkit.boxworld import cast, room
from slam.global_localization import GlobalLocalizationParams
from slam.node import SlamNode, SlamNodeParams
from slam.slam import LOCALIZATION_ONLY, SlamParams

PARAMS = LocalizeDriveParams()
CLEARANCE = PARAMS.robot_radius_m + PARAMS.safety_margin_m


def _reference_travel(points, heading, clearance, max_travel, step=0.0005):
    """Brute force: the robot stepped `step` at a time along the heading, stopping before the first step whose
    disc holds a point ahead (every step's distances at once: the same steps as a loop, 100 times faster)."""
    u = np.array([math.cos(heading), math.sin(heading)])
    ahead = points[points @ u > 0]
    steps = np.minimum(np.arange(1, math.ceil(max_travel / step) + 1) * step, max_travel)
    if not ahead.size:
        return max_travel
    gaps = np.hypot(ahead[None, :, 0] - steps[:, None] * u[0], ahead[None, :, 1] - steps[:, None] * u[1])
    blocked = np.flatnonzero(gaps.min(axis=1) < clearance)
    return max_travel if not blocked.size else (steps[blocked[0] - 1] if blocked[0] else 0.0)


@given(st.integers(0, 40), st.integers(0, 10_000))
def test_free_travel_matches_a_brute_force_reference(n, seed):
    rng = np.random.default_rng(seed)
    points = rng.uniform(-2, 2, (n, 2))
    points = points[np.hypot(*points.T) > 0.25] if n else np.zeros((0, 2))
    headings = rng.uniform(-math.pi, math.pi, 5)
    got = free_travel(points, headings, 0.2, 1.5)
    for h, g in zip(headings, got):
        assert g == pytest.approx(_reference_travel(points, h, 0.2, 1.5), abs=0.001)


def test_free_travel_ignores_points_behind_and_stops_at_once_for_a_point_inside_the_disc_ahead():
    assert free_travel(np.array([[-0.1, 0.0]]), np.array([0.0]), 0.2, 1.0)[0] == 1.0
    assert free_travel(np.array([[0.05, 0.1]]), np.array([0.0]), 0.2, 1.0)[0] == 0.0
    assert free_travel(np.zeros((0, 2)), np.array([0.0, 1.0]), 0.2, 1.0).tolist() == [1.0, 1.0]


def scan_in(boxes, pose: Pose, beams=360) -> np.ndarray:
    """Robot-frame end points of an ideal scan from `pose` among axis-aligned `boxes`."""
    angles = np.linspace(-math.pi, math.pi, beams, endpoint=False)
    ranges = cast(boxes, pose.x, pose.y, pose.theta + angles)
    keep = np.isfinite(ranges)
    return np.column_stack((ranges[keep] * np.cos(angles[keep]), ranges[keep] * np.sin(angles[keep])))


def test_leg_turns_toward_the_longest_free_beam_and_stops_short_of_its_end_by_radius_and_margin():
    # a corridor 0.8 m wide and 3 m long ahead and to the left: the longest free beam runs along it
    boxes = room(0.8, 3.0, x0=-0.4, y0=-0.4)
    pose = Pose(0.0, 0.0, -math.pi / 2)   # facing the wall behind: the corridor is straight behind the robot
    params = LocalizeDriveParams(max_drive_m=10.0)
    leg = plan_leg(scan_in(boxes, pose), params, np.random.default_rng(0))
    assert leg.reason == "longest free beam"
    assert abs(wrap_angle(pose.theta + leg.heading_rad - math.pi / 2)) < 0.1   # within a few beams of the axis
    # to the far wall (2.6 m ahead) less the robot's radius and the margin
    assert leg.distance_m == pytest.approx(2.6 - CLEARANCE, abs=0.02)
    capped = plan_leg(scan_in(boxes, pose), PARAMS, np.random.default_rng(0))
    assert capped.distance_m == PARAMS.max_drive_m


def test_leg_is_a_turn_in_place_when_every_beam_is_too_short():
    boxes = room(0.36, 0.36, x0=-0.18, y0=-0.18)
    leg = plan_leg(scan_in(boxes, Pose(0.0, 0.0, 0.0)), PARAMS, np.random.default_rng(0))
    assert leg.distance_m == 0.0 and leg.heading_rad == PARAMS.turn_in_place_rad and "turning" in leg.reason
    assert plan_leg(np.zeros((0, 2)), PARAMS, np.random.default_rng(0)).distance_m == 0.0


def test_leg_falls_back_to_the_tight_margin_in_a_narrow_corridor():
    boxes = room(0.45, 3.0, x0=-0.2, y0=-0.2)   # 0.2 m to one wall: the full margin fits nowhere
    leg = plan_leg(scan_in(boxes, Pose(0.0, 0.0, math.pi / 2)), PARAMS, np.random.default_rng(0))
    assert leg.distance_m >= PARAMS.min_drive_m and abs(leg.heading_rad) < 0.1


def test_leg_avoids_a_revisit_by_taking_another_long_beam():
    boxes = room(4.0, 3.0, x0=-1.0, y0=-1.0) + [(1.0, 0.6, 1.4, 1.0)]
    points = scan_in(boxes, Pose(0.0, 0.0, 0.0))
    best = plan_leg(points, PARAMS, np.random.default_rng(0))

    def near_best(heading, distance):
        return abs(wrap_angle(heading - best.heading_rad)) < 0.3

    for seed in range(5):
        leg = plan_leg(points, PARAMS, np.random.default_rng(seed), is_revisit=near_best)
        assert leg.reason == "another long beam (been there)"
        assert abs(wrap_angle(leg.heading_rad - best.heading_rad)) >= 0.3
        assert leg.distance_m >= PARAMS.long_beam_fraction * best.distance_m


def test_leg_prefers_legs_the_map_calls_safe_and_otherwise_trusts_the_scan():
    boxes = room(4.0, 3.0, x0=-1.0, y0=-1.0)
    points = scan_in(boxes, Pose(0.0, 0.0, 0.0))
    best = plan_leg(points, PARAMS, np.random.default_rng(0))
    leg = plan_leg(points, PARAMS, np.random.default_rng(0),
                   is_map_safe=lambda h, d: abs(wrap_angle(h - best.heading_rad)) > 1.0)
    assert abs(wrap_angle(leg.heading_rad - best.heading_rad)) > 1.0
    nothing_safe = plan_leg(points, PARAMS, np.random.default_rng(0), is_map_safe=lambda h, d: False)
    assert nothing_safe == best


def test_scan_points_use_clockwise_angles_and_drop_blind_and_missing_returns():
    scan = LidarScan(0, np.array([1.0, 2.0, 0.0, 0.1], np.float32), np.array([0.0, math.pi / 2, 1.0, 2.0], np.float32),
                     np.zeros(4, np.int64), np.zeros(4, np.float32))
    points = scan_points(scan, 0.15)
    assert points == pytest.approx(np.array([[1.0, 0.0], [0.0, -2.0]]), abs=1e-6)


# the node on the simulated robot


def global_robot(world_name="boxes", world_seed=4, seed=4, start=None):
    world, home = make_world(world_name, world_seed)
    slam = SlamNode(SlamNodeParams(slam=SlamParams(mode=LOCALIZATION_ONLY,
                                                   global_localization=GlobalLocalizationParams(unknown_start=True)),
                                   particles_published=0, seed=seed), grid=surveyed_map(world))
    driver = LocalizeDriveNode(LocalizeDriveParams(seed=seed))
    bot = HeadlessRobot(world, start or home, HeadlessParams(seed=seed), extra_nodes=[slam, driver])
    return world, bot, slam, driver


def test_node_drives_legs_free_of_walls_toward_long_beams_and_stops_when_localized():
    world, bot, slam, driver = global_robot()
    with bot:
        halts = bot.runner.collect(channels.CONTROLLER_PATH, robot_path_t)
        leg_poses = []
        def localized():
            if len(driver.legs) > len(leg_poses):
                leg_poses.append(bot.true_pose)  # a leg is chosen standing still
            return slam.slam is not None and slam.slam.status(0).localized
        assert bot.runner.run_while(lambda: not localized(), 30.0, step_s=0.05)   # localized within 30 s
        assert driver.legs and len(leg_poses) == len(driver.legs)
        radius = PARAMS.robot_radius_m
        for pose, leg in zip(leg_poses, driver.legs):
            heading = pose.theta + leg.heading_rad
            for s in np.linspace(0.0, leg.distance_m, 50):
                assert world.disc_is_free(pose.x + s * math.cos(heading), pose.y + s * math.sin(heading), radius)
        assert driver.legs[0].reason == "longest free beam"
        assert len(halts) == 1 and halts[0].path_length == 1   # the motion controller was stopped once
        bot.run_for(0.5)
        assert driver.phase is Phase.IDLE
        still = bot.true_pose
        commands = bot.runner.collect(channels.MBOT_MOTOR_COMMAND, mbot_motor_command_t)
        bot.run_for(2.0)
        assert commands == [] and bot.true_pose.distance_to(still) < 0.005
        assert bot.robot.collisions == 0


def test_node_turns_toward_the_chosen_beam_before_driving():
    world, bot, slam, driver = global_robot(world_seed=6, seed=6)
    with bot:
        bot.runner.run_while(lambda: not driver.legs, 5.0, step_s=0.02)
        leg, before = driver.legs[0], bot.true_pose
        bot.runner.run_while(lambda: driver.phase is Phase.TURN, 10.0, step_s=0.02)
        assert driver.phase in (Phase.DRIVE, Phase.SETTLE, Phase.STOPPING, Phase.IDLE)
        turned = wrap_angle(bot.true_pose.theta - before.theta)
        assert abs(wrap_angle(turned - leg.heading_rad)) < 0.1
        assert bot.true_pose.distance_to(before) < 0.02     # a turn in place


def test_node_is_silent_while_slam_is_localized():
    world, home = make_world("boxes", 4)
    slam = SlamNode(SlamNodeParams(slam=SlamParams(mode=LOCALIZATION_ONLY), start_pose=home), grid=surveyed_map(world))
    driver = LocalizeDriveNode()
    with HeadlessRobot(world, home, HeadlessParams(seed=1), extra_nodes=[slam, driver]) as bot:
        commands = bot.runner.collect(channels.MBOT_MOTOR_COMMAND, mbot_motor_command_t)
        paths = bot.runner.collect(channels.CONTROLLER_PATH, robot_path_t)
        bot.run_for(3.0)
        assert slam.slam is not None and slam.slam.status(0).mode == TRACKING
        assert paths == [] and driver.phase is Phase.IDLE and not driver.legs
        assert all(c.trans_v == 0.0 and c.angular_v == 0.0 for c in commands)  # the motion controller's stop hold


def test_node_stops_and_falls_silent_when_slam_status_stops_coming():
    driver = LocalizeDriveNode()
    sim = SimRunner([driver], start_utime=1_000_000)
    commands = sim.collect(channels.MBOT_MOTOR_COMMAND, mbot_motor_command_t)
    for k in range(40):   # 2 s of unlocalized status and odometry, then SLAM falls silent
        now = sim.now_us()
        sim.publish(channels.SLAM_STATUS, slam_status_to_msg(SlamStatus(now, GLOBAL, False)))
        sim.publish(channels.ODOMETRY, pose_to_msg(Pose(0.0, 0.0, 0.0, now), odometry_t))
        sim.run_for(0.05)
    assert driver.phase is Phase.SETTLE     # no scan: it waits for one, standing still
    assert commands and all(c.trans_v == 0.0 and c.angular_v == 0.0 for c in commands)
    sim.run_for(PARAMS.status_timeout_s + PARAMS.stop_hold_s + 0.2)
    assert driver.phase is Phase.IDLE
    count = len(commands)
    sim.run_for(1.0)
    assert len(commands) == count
    sim.close()
