"""Faults injected into whole missions on the simulated runner (`mbot.stack.faults`, `mbot mission --fault`): the
robot never touches a wall, stands still while its input is bad, and the mission completes, or fails with a
reason; and the fault filters themselves."""

from __future__ import annotations

import argparse
import json
import math

import pytest

from explore.mission import MissionParams, run_mission
from lcmtypes import lidar_t, odometry_t, pose_xyt_t
from mbot import channels
from mbot.cli import main
from mbot.stack.faults import Freeze, Loss, Silence, UtimeShift, Window, parse_fault
from mbot.geometry import Pose
from mbot.maps.mapfile import write_map
from mbot.messages import pose_to_msg
from mbot.runtime import Node, Subscription
from mbot.runtime.sim import DEFAULT_START_UTIME
from mbot.robot.sim.worlds import maze


class TruePath(Node):
    """The true pose as the simulator publishes it, by bus time (s since the mission began)."""

    name = "true_path"

    def __init__(self) -> None:
        super().__init__()
        self.samples: list[tuple[float, float, float]] = []

    def subscriptions(self):
        return [Subscription(channels.TRUE_POSE, pose_xyt_t, self.on_pose)]

    def on_pose(self, msg) -> None:
        self.samples.append(((self.now_us() - DEFAULT_START_UTIME) / 1e6, msg.x, msg.y))

    def travel_m(self, from_s: float, to_s: float) -> float:
        """How far the robot got from where it was at `from_s`, at most, until `to_s`."""
        inside = [(x, y) for t, x, y in self.samples if from_s <= t <= to_s]
        x0, y0 = inside[0]
        return max(math.hypot(x - x0, y - y0) for x, y in inside)


def _mission(fault: str, **params):
    world, start = maze(1, rows=2, cols=3)   # 1.8 m x 1.2 m: about 28 simulated seconds without faults
    watch = TruePath()
    result = run_mission(world, start, MissionParams(seed=1, particles=100, max_sim_s=150,
                                                     faults=(parse_fault(fault),), **params), observers=[watch])
    return result, watch


# fault, and the stretch (s since the start) in which the robot must stand: the fault begins at 12 s, while
# the robot drives; SLAM_POSE is stale after 1 s, odometry after 0.5 s, unchanged odometry after 0.3 s
SURVIVED = [
    ("slam-kill:12:3", (13.5, 15.0)),
    ("lidar-silent:12:2", (13.4, 14.0)),
    ("odometry-silent:12:3", (12.9, 15.0)),
    ("odometry-frozen:12:3", (12.8, 15.0)),
    ("message-loss", None),
    # three scans in a row more than a second older than the newest: the lidar's clock went back, SLAM goes on
    ("utime-back:12:5", None),
    ("utime-forward:12:5", None),             # the step back comes when the clock returns, at 17 s
    ("utime-back:12:inf:3600", None),
]


@pytest.mark.parametrize("fault, still", SURVIVED, ids=[f for f, _ in SURVIVED])
def test_the_mission_survives_the_fault_without_touching_a_wall(fault, still):
    result, watch = _mission(fault)
    assert result.result == "completed", result.reason
    assert result.collisions == 0
    assert result.home_error_m <= 0.05 and result.map.explored_fraction >= 0.95
    if still is not None:
        assert watch.travel_m(*still) < 0.005                  # stopped while its input was bad
        assert watch.travel_m(still[1], result.sim_s) > 0.3    # and went on afterwards
    elif fault.startswith("utime"):
        assert result.slam_counts["scan_clock_restarts"] >= 1 and result.slam_counts["odometry_restarts"] >= 1
    assert result.stats.back_offs == 0 and result.stats.rotations == 0   # never driven blind


def test_slam_restarts_from_its_autosave_and_message_loss_reaches_every_channel():
    killed, _ = _mission("slam-kill:12:3")
    assert killed.stats.stale_stops == 1 and killed.slam_counts["scans_processed"] > 50   # the second SLAM's
    lossy, _ = _mission("message-loss:0:inf:0.1")
    assert {channels.LIDAR, channels.ODOMETRY, channels.SLAM_POSE, channels.SLAM_MAP, channels.CONTROLLER_STATUS,
            channels.MBOT_MOTOR_COMMAND, channels.MBOT_IMU, channels.TRUE_POSE} <= set(lossy.withheld)


@pytest.mark.parametrize("fault, reason", [
    ("lidar-silent:12:inf", "SLAM pose or map stale for more than 30 s"),
    ("odometry-frozen:12:inf", "the motion controller held the robot for more than 30 s "
                               "(odometry not changing while driving)"),
])
def test_a_fault_that_does_not_end_fails_the_mission_with_its_reason(fault, reason):
    result, watch = _mission(fault)
    assert (result.result, result.reason) == ("failed", reason)
    assert result.collisions == 0 and watch.travel_m(14.0, result.sim_s) < 0.005
    assert result.stats.back_offs == 0 and result.stats.rotations == 0


def test_mission_command_takes_faults_and_reports_them(tmp_path):
    world, _ = maze(1, rows=2, cols=3)
    write_map(world.to_grid(), tmp_path / "small.map")
    out = tmp_path / "out"
    code = main(["mission", "--map", str(tmp_path / "small.map"), "--particles", "50", "--max-time", "4",
                 "--fault", "lidar-silent:1:1", "--fault", "message-loss:0:inf:0.2", "--out", str(out), "--no-log",
                 "-q"])
    summary = json.loads((out / "summary.json").read_text())
    assert code == 1 and summary["result"] == "timeout"
    assert summary["faults"] == ["lidar-silent:1:1", "message-loss:0:inf:0.2"]
    assert summary["withheld"][channels.LIDAR] >= 7   # a second of scans and a fifth of the rest


# --- the filters


def _odometry(x: float, utime: int) -> bytes:
    return pose_to_msg(Pose(x, 0.0, 0.0), odometry_t, utime).encode()


def test_silence_and_loss_withhold_messages_only_in_their_window():
    silence = Silence([channels.LIDAR], Window(100, 200))
    assert silence(channels.LIDAR, b"x", 150) is None
    assert silence(channels.LIDAR, b"x", 200) == b"x" and silence(channels.ODOMETRY, b"x", 150) == b"x"
    loss = Loss(0.25, Window(0, 10_000), seed=3)
    kept = [loss("ANY", b"x", t) is not None for t in range(10_000)]
    assert 0.22 < 1 - sum(kept) / len(kept) < 0.28
    assert all(loss("ANY", b"x", t) == b"x" for t in range(10_000, 10_100))


def test_freeze_repeats_the_last_pose_with_fresh_utimes():
    freeze = Freeze(channels.ODOMETRY, Window(1_000, 2_000))
    freeze(channels.ODOMETRY, _odometry(1.0, 900), 900)
    frozen = odometry_t.decode(freeze(channels.ODOMETRY, _odometry(2.0, 1_500), 1_500))
    assert (frozen.x, frozen.utime) == (1.0, 1_500)
    after = odometry_t.decode(freeze(channels.ODOMETRY, _odometry(3.0, 2_000), 2_000))
    assert (after.x, after.utime) == (3.0, 2_000)


def test_utime_shift_moves_utimes_and_beam_times():
    shift = UtimeShift([channels.LIDAR], -5_000, Window(0, 100))
    scan = lidar_t()
    scan.utime, scan.num_ranges = 10_000, 2
    scan.ranges, scan.thetas, scan.times, scan.intensities = [1.0, 2.0], [0.0, 0.1], [9_000, 10_000], [0.0, 0.0]
    moved = lidar_t.decode(shift(channels.LIDAR, scan.encode(), 50))
    assert moved.utime == 5_000 and list(moved.times) == [4_000, 5_000] and list(moved.ranges) == [1.0, 2.0]
    assert shift(channels.LIDAR, scan.encode(), 100) == scan.encode()


@pytest.mark.parametrize("text, message", [
    ("bogus", "unknown fault 'bogus'"), ("lidar-silent:x", "are numbers"), ("lidar-silent:-1", "starts at 0 s"),
    ("lidar-silent:1:0", "positive time"), ("lidar-silent:1:2:3", "takes no size"),
    ("message-loss:0:inf:1", "below 1"), ("utime-back:1:2:3:4", "NAME[:START[:DURATION[:SIZE]]]"),
])
def test_bad_fault_specs_are_refused_in_one_line(text, message):
    with pytest.raises(argparse.ArgumentTypeError, match=message.replace("[", r"\[")):
        parse_fault(text)


def test_fault_specs_take_their_kinds_defaults():
    assert str(parse_fault("utime-back")) == "utime-back:12:5:2"
    assert str(parse_fault("message-loss")) == "message-loss:0:inf:0.1"
    assert str(parse_fault("lidar-silent:20")) == "lidar-silent:20:2"
