"""The SLAM node on the simulated bus: what it publishes, and how it copes with bad or badly timed input."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from lcmtypes import lidar_t, occupancy_grid_t, odometry_t, particles_t, pose_xyt_t
from mbot import channels
from mbot.geometry import Pose
from mbot.messages import MessageError, grid_from_msg, pose_from_msg, pose_to_msg, scan_to_msg
from mbot.runtime import SimRunner
from mbot.testkit.boxworld import Drive, odometry_at, room, scan_at, square_drive, true_pose_at
from slam import autosave
from slam.node import SlamNode, SlamNodeParams
from slam.particle_filter import ParticleFilterParams
from slam.mapping import MappingParams
from slam.slam import MAPPING_ONLY, PF, SlamParams

T0 = 1_700_000_000_000_000
ROOM = room(4.0, 3.0, x0=-1.0, y0=-1.0) + [(1.5, 0.5, 1.8, 0.8)]
DRIVE = square_drive(1.0, 0.3, 1.2)
SLAM = SlamParams(method=PF, filter=ParticleFilterParams(num_particles=200))


def node_params(**kw) -> SlamNodeParams:
    return SlamNodeParams(**{"slam": SLAM, "particles_published": 50, **kw})


def events(drive=DRIVE, until_s=3.0, scan_period_s=0.1, odometry_period_s=0.02, lidar_delay_s=0.005):
    """(utime, channel, message) of a drive: odometry and true pose at 50 Hz, a scan 5 ms after each rotation."""
    out = []
    for k in range(int(until_s / odometry_period_s) + 1):
        t = k * odometry_period_s
        out.append((T0 + round(t * 1e6), channels.ODOMETRY, pose_to_msg(odometry_at(drive, t, T0), odometry_t)))
        out.append((T0 + round(t * 1e6), channels.TRUE_POSE, pose_to_msg(true_pose_at(drive, t, T0))))
    for k in range(1, int(until_s / scan_period_s) + 1):
        t = k * scan_period_s
        scan = scan_at(ROOM, drive, t, T0, scan_period_s, 200, 0.005, np.random.default_rng(k))
        out.append((T0 + round((t + lidar_delay_s) * 1e6), channels.LIDAR, scan_to_msg(scan)))
    return sorted(out, key=lambda e: e[0])


def play(sim: SimRunner, items) -> None:
    for utime, channel, msg in items:
        sim.run_until_us(utime)
        if isinstance(msg, bytes):
            sim.publish_raw(channel, msg)
        else:
            sim.publish(channel, msg)
    sim.run_for(0.0)


def run(items, params=None, **node_kw):
    node = SlamNode(params or node_params(), **node_kw)
    sim = SimRunner([node], start_utime=T0 - 1000)
    out = {name: sim.collect(ch, t) for name, ch, t in (("poses", channels.SLAM_POSE, pose_xyt_t),
                                                         ("maps", channels.SLAM_MAP, occupancy_grid_t),
                                                         ("particles", channels.SLAM_PARTICLES, particles_t))}
    play(sim, items)
    sim.close()
    return node, sim, out


def test_publishes_a_pose_per_scan_the_map_at_1_hz_and_subsampled_particles():
    node, sim, out = run(events(until_s=3.0))
    assert len(out["poses"]) == 30 == node.stats.scans_processed
    first = pose_from_msg(out["poses"][0])
    truth = true_pose_at(DRIVE, 0.1, T0)
    assert (first.x, first.y, first.theta) == pytest.approx((truth.x, truth.y, truth.theta), abs=1e-6)
    assert first.utime == T0 + 100_000  # the scan's last beam
    assert len(out["maps"]) == 3 and grid_from_msg(out["maps"][-1]).occupied().sum() > 50
    assert len(out["particles"]) == node.slam.stats.filter_updates > 10
    assert all(m.num_particles == 50 for m in out["particles"])
    last, truth = pose_from_msg(out["poses"][-1]), true_pose_at(DRIVE, 3.0, T0)
    assert math.hypot(last.x - truth.x, last.y - truth.y) < 0.03


def test_a_scan_waits_for_odometry_that_arrives_after_it():
    items = events(until_s=1.0)
    # move every odometry message 30 ms later than its stamp: each scan now arrives before its odometry
    late = sorted([(u + 30_000, c, m) if c == channels.ODOMETRY else (u, c, m) for u, c, m in items],
                  key=lambda e: e[0])
    node, _, out = run(late)
    assert len(out["poses"]) == 10 and node.sync.stats.scans_with_held_pose == 0


def test_scans_without_any_odometry_are_dropped_until_odometry_comes():
    items = [e for e in events(until_s=2.0) if e[1] != channels.ODOMETRY or e[0] >= T0 + 1_000_000]
    node, _, out = run(items)
    assert node.sync.stats.scans_before_first_pose >= 8 and len(out["poses"]) == node.stats.scans_processed >= 9


def bad_scan(utime, ranges):
    msg = lidar_t()
    msg.utime, msg.num_ranges = utime, len(ranges)
    msg.ranges = list(ranges)
    msg.thetas = list(np.linspace(0, 6.2, len(ranges)))
    msg.times = [utime] * len(ranges)
    msg.intensities = [0.0] * len(ranges)
    return msg


def test_nan_inf_and_negative_ranges_are_dropped_and_counted():
    items = events(until_s=1.0)
    for k, (u, c, m) in enumerate(items):
        if c == channels.LIDAR:
            m.ranges[::7] = [math.nan] * len(m.ranges[::7])
            m.ranges[3::11] = [math.inf] * len(m.ranges[3::11])
            m.ranges[5::13] = [-1.0] * len(m.ranges[5::13])
    node, _, out = run(items)
    counts = node.counts()
    assert counts["beams_not_finite"] > 0 and counts["beams_negative"] > 0
    assert len(out["poses"]) == 10 and all(math.isfinite(p.x) for p in out["poses"])


def test_num_ranges_disagreeing_with_the_arrays_is_malformed_and_the_node_goes_on():
    items = events(until_s=1.0)
    wrong = bad_scan(T0 + 450_000, [1.0] * 10)
    wrong.num_ranges = 12
    node = SlamNode(node_params())
    sim = SimRunner([node], start_utime=T0 - 1000)
    poses = sim.collect(channels.SLAM_POSE, pose_xyt_t)
    data = _encode_inconsistent(wrong)  # on the wire it does not even decode: the runtime counts it
    play(sim, [e for e in items if e[0] < T0 + 450_000] + [(T0 + 450_000, channels.LIDAR, data)]
         + [e for e in items if e[0] >= T0 + 450_000])
    assert sim.dispatcher.stats[channels.LIDAR].malformed == 1
    assert len(poses) == 10
    with pytest.raises(MessageError):  # handed over in-process with arrays of the wrong length
        node.on_lidar(wrong)
    assert node.sync.stats.scans_malformed == 1


def _encode_inconsistent(msg: lidar_t) -> bytes:
    """A lidar_t whose num_ranges says 12 while 10 values follow: what a buggy driver could send."""
    import struct
    n = len(msg.ranges)
    body = struct.pack(">qi", msg.utime, msg.num_ranges)
    body += struct.pack(f">{n}f", *msg.ranges) + struct.pack(f">{n}f", *msg.thetas)
    body += struct.pack(f">{n}q", *msg.times) + struct.pack(f">{n}f", *msg.intensities)
    return lidar_t._get_packed_fingerprint() + body


def test_a_scan_with_no_beams_is_counted_and_the_pose_still_published():
    items = events(until_s=1.0)
    items = [(u, c, bad_scan(m.utime, []) if c == channels.LIDAR and m.utime == T0 + 500_000 else m)
             for u, c, m in items]
    node, _, out = run(items)
    assert node.counts()["scans_without_beams"] == 1 and len(out["poses"]) == 10


def test_out_of_order_and_repeated_utimes_are_dropped_and_counted():
    items = events(until_s=1.0)
    scans = [e for e in items if e[1] == channels.LIDAR]
    odometry = [e for e in items if e[1] == channels.ODOMETRY]
    extra = [(scans[5][0] + 1, channels.LIDAR, scans[5][2]),          # repeated
             (scans[6][0] + 1, channels.LIDAR, scans[2][2]),          # older
             (odometry[20][0] + 1, channels.ODOMETRY, odometry[20][2]),
             (odometry[30][0] + 1, channels.ODOMETRY, odometry[10][2])]
    node, _, out = run(sorted(items + extra, key=lambda e: e[0]))
    counts = node.counts()
    assert (counts["scans_repeated"], counts["scans_out_of_order"]) == (1, 1)
    assert (counts["odometry_repeated"], counts["odometry_out_of_order"]) == (1, 1)
    assert len(out["poses"]) == 10


def test_an_odometry_reset_does_not_make_the_slam_pose_jump():
    drive = Drive(Pose(0.0, 0.0, 0.0), [(0.3, 0.0, 3.0)])
    items = events(drive, until_s=3.0)
    reset_us = T0 + 1_500_000
    shifted = []
    for u, c, m in items:
        if c == channels.ODOMETRY and u >= reset_us:   # odometry restarts from (0, 0, 0) at 1.5 s
            p = pose_from_msg(m)
            m = pose_to_msg(Pose(p.x - 0.45, p.y, p.theta, p.utime), odometry_t)
        shifted.append((u, c, m))
    node, _, out = run(shifted)
    xs = [pose_from_msg(p).x for p in out["poses"]]
    assert node.counts()["odometry_jumps"] == 1 and node.counts()["odometry_jumps_followed"] == 0  # the scan: a reset
    assert max(np.diff(xs)) < 0.06 and xs[-1] == pytest.approx(true_pose_at(drive, 3.0, T0).x, abs=0.03)


def test_a_pose_far_outside_a_fixed_origin_map_grows_the_map():
    slam = dataclasses.replace(SLAM, mapping=MappingParams(origin_x_m=-5.0, origin_y_m=-5.0))
    node, _, out = run(events(until_s=1.0), node_params(slam=slam, start_pose=Pose(8.0, -6.0, 0.0)))
    grid = node.slam.grid
    assert grid.contains_point(8.0, -6.0) and grid.contains_point(-4.9, -4.9) and node.counts()["map_grown"] >= 1
    assert len(out["poses"]) == 10


def test_mapping_only_from_true_pose_or_from_another_slam_pose():
    node, _, out = run(events(until_s=1.0), node_params(slam=dataclasses.replace(SLAM, mode=MAPPING_ONLY),
                                                        pose_source=channels.TRUE_POSE))
    truth = true_pose_at(DRIVE, 1.0, T0)
    assert pose_from_msg(out["poses"][-1]).x == pytest.approx(truth.x, abs=1e-3)
    slam_pose_items = [(u, channels.SLAM_POSE, m) if c == channels.TRUE_POSE else (u, c, m)
                       for u, c, m in events(until_s=1.0)]
    node, _, out = run(slam_pose_items, node_params(slam=dataclasses.replace(SLAM, mode=MAPPING_ONLY),
                                                    pose_source=channels.SLAM_POSE))
    assert node.stats.scans_processed == 10
    assert len(out["poses"]) == len([e for e in slam_pose_items if e[1] == channels.SLAM_POSE])  # never echoes


def test_autosave_then_resume_where_it_stopped(tmp_path):
    prefix = tmp_path / "slam_state"
    node, _, out = run(events(until_s=2.0), node_params(autosave_prefix=str(prefix), autosave_period_s=0.5))
    saved = autosave.load(prefix)
    last = pose_from_msg(out["poses"][-1])
    assert (saved.pose.x, saved.pose.y) == pytest.approx((last.x, last.y))
    # a restarted SLAM on the rest of the drive picks up from the saved pose and map
    later = [e for e in events(until_s=3.0) if e[0] > T0 + 2_010_000]
    node2, _, out2 = run(later, node_params(), resume=saved)
    first, truth = pose_from_msg(out2["poses"][0]), true_pose_at(DRIVE, 2.1, T0)
    assert math.hypot(first.x - truth.x, first.y - truth.y) < 0.03
    assert node2.slam.grid.occupied().sum() >= saved.grid.occupied().sum()


def _error_m(pose_msg, drive) -> float:
    pose = pose_from_msg(pose_msg)
    truth = true_pose_at(drive, (pose.utime - T0) / 1e6, T0)
    return math.hypot(pose.x - truth.x, pose.y - truth.y)


@pytest.mark.parametrize("firmware_restarted", [False, True])
def test_resume_after_driving_on_or_after_the_firmware_restarted(tmp_path, firmware_restarted):
    drive = Drive(Pose(0.0, 0.0, 0.0), [(0.3, 0.0, 3.0)])
    prefix = tmp_path / "slam_state"
    run([e for e in events(drive, until_s=1.0)], node_params(autosave_prefix=str(prefix), autosave_period_s=0.5))
    saved = autosave.load(prefix)
    # SLAM was down while the robot drove 0.45 m on (its odometry went on) or stood (the firmware restarted,
    # its odometry from 0 0 0 again)
    later = [e for e in events(drive if not firmware_restarted else Drive(Pose(0.3, 0.0, 0.0), [(0.0, 0.0, 3.0)]),
                               until_s=3.0) if e[0] > T0 + 2_500_000]
    if firmware_restarted:
        later = [(u, c, pose_to_msg(Pose(0.0, 0.0, 0.0, pose_from_msg(m).utime), odometry_t))
                 if c == channels.ODOMETRY else (u, c, m) for u, c, m in later]
    node, _, out = run(later, node_params(), resume=saved)
    first = pose_from_msg(out["poses"][0])
    truth = Pose(0.3, 0.0, 0.0) if firmware_restarted else true_pose_at(drive, (first.utime - T0) / 1e6, T0)
    assert math.hypot(first.x - truth.x, first.y - truth.y) < 0.03


def test_scans_are_dropped_not_laid_down_at_an_old_pose_while_odometry_is_silent():
    drive = Drive(Pose(0.0, 0.0, 0.0), [(0.0, 1.0, 3.0)])  # turning in place: an old pose maps walls askew
    silent = [e for e in events(drive) if not (e[1] == channels.ODOMETRY and T0 + 1_000_000 < e[0] < T0 + 2_000_000)]
    node, _, out = run(silent)
    # the odometry of 1.0 s is held for scans up to 0.2 s later, the rest dropped
    assert node.sync.stats.scans_with_held_pose == 2 and node.sync.stats.scans_without_pose == 6
    times = [pose_from_msg(p).utime for p in out["poses"]]
    assert not any(T0 + 1_300_000 < t < T0 + 1_800_000 for t in times)
    assert max(_error_m(p, drive) for p in out["poses"]) < 0.03


@pytest.mark.parametrize("step_s", [-2.0, -3600.0, 2.0])
def test_a_clock_step_of_lidar_and_odometry_costs_scans_never_the_pose(step_s):
    """From 1 s on the robot's clock reads `step_s` off (for good): SLAM drops what looks old until it catches
    up or, stepped back for good, follows the new clock; it never interpolates across the step."""
    drive = Drive(Pose(0.0, 0.0, 0.0), [(0.3, 0.5, 4.0)])
    step_us = round(step_s * 1e6)
    items = []
    for u, c, m in events(drive, until_s=4.0):
        if u > T0 + 1_000_000 and c in (channels.ODOMETRY, channels.LIDAR, channels.TRUE_POSE):
            m = type(m).decode(m.encode())
            m.utime += step_us
            if c == channels.LIDAR:
                m.times = [t + step_us for t in m.times]
        items.append((u, c, m))
    node, _, out = run(items)
    poses, shifted = [pose_from_msg(p) for p in out["poses"]], False
    for previous, pose in zip([None] + poses, poses):
        shifted = shifted or (previous is not None and abs(pose.utime - previous.utime) > 500_000)
        truth = true_pose_at(drive, (pose.utime - T0 - (step_us if shifted else 0)) / 1e6, T0)
        assert math.hypot(pose.x - truth.x, pose.y - truth.y) < 0.04
    assert sum(p.utime - step_us > T0 + 3_000_000 for p in poses) >= 9     # going on to the end
    assert node.counts()["odometry_jumps"] == 0


def test_odometry_frozen_while_the_robot_turned_is_followed_when_it_jumps_back():
    drive = Drive(Pose(0.0, 0.0, 0.0), [(0.2, 0.8, 3.0)])
    items, held = [], None
    for u, c, m in events(drive):
        if c == channels.ODOMETRY and T0 + 1_000_000 <= u < T0 + 1_600_000:   # frozen for 0.6 s: 0.48 rad
            held = held or m
            m = pose_to_msg(Pose(held.x, held.y, held.theta, u), odometry_t)
        items.append((u, c, m))
    node, _, out = run(items)
    counts = node.counts()
    assert counts["odometry_jumps"] == 1 and counts["odometry_jumps_followed"] == 1
    last = pose_from_msg(out["poses"][-1])
    truth = true_pose_at(drive, 3.0, T0)
    assert math.hypot(last.x - truth.x, last.y - truth.y) < 0.03 and abs(last.theta - truth.theta) < 0.05


def test_the_scan_that_follows_a_missed_motion_is_not_spread_over_it():
    """Odometry frozen while the robot drove on and turned, then for a while it stood: the jump when the odometry
    thaws is motion made seconds before, not during the scan that follows it; spread over that scan's beams
    (the moving-scan correction) it draws walls where there are none."""
    drive = Drive(Pose(0.0, 0.0, 0.0), [(0.3, 1.0, 1.4), (0.0, 0.0, 1.6)])
    items, held = [], None
    for u, c, m in events(drive):
        if c == channels.ODOMETRY and T0 + 1_000_000 <= u < T0 + 2_500_000:   # 0.4 s of driving missed
            held = held or m
            m = pose_to_msg(Pose(held.x, held.y, held.theta, u), odometry_t)
        items.append((u, c, m))
    node, _, out = run(items)
    assert node.counts()["odometry_jumps_followed"] == 1
    grid = node.slam.grid
    walls = [grid.cell_center(i, j) for j, i in np.argwhere(grid.occupied())]
    assert len(walls) > 200
    near = 0.08   # within about a cell and a half of a true wall
    ghosts = [(x, y) for x, y in walls
              if not any(x0 - near <= x <= x1 + near and y0 - near <= y <= y1 + near for x0, y0, x1, y1 in ROOM)]
    assert ghosts == []
    last, truth = pose_from_msg(out["poses"][-1]), true_pose_at(drive, 3.0, T0)
    assert math.hypot(last.x - truth.x, last.y - truth.y) < 0.015


def test_params_refuse_inconsistent_settings():
    with pytest.raises(ValueError, match="pose source"):
        SlamNodeParams(pose_source="NOPE")
    with pytest.raises(ValueError, match="mapping-only"):
        SlamNodeParams(pose_source=channels.TRUE_POSE)
    with pytest.raises(ValueError, match="needs a map"):
        SlamNode(SlamNodeParams(slam=dataclasses.replace(SLAM, mode="localization_only")))
