"""The watchdogs added with docs/RELIABILITY.md's table (the motion controller on a stale SLAM pose, SLAM on
silent inputs), and the table itself: every parameter it names exists with the default it gives."""

from __future__ import annotations

import importlib
import inspect
import logging
import re

from conftest import REPO
from lcmtypes import controller_status_t
from mbot import channels
from mbot.geometry import Pose
from mbot.messages import path_to_msg, pose_to_msg
from mbot.testkit.fuzzrig import MotionRig, SlamRig


def _drive(rig: MotionRig, seconds: float, slam: bool = True) -> None:
    for _ in range(round(seconds / 0.05)):
        rig.publish(channels.ODOMETRY, rig.odometry())
        if slam:
            rig.publish(channels.SLAM_POSE, pose_to_msg(Pose(0, 0, 0), utime=rig.now()))
        rig.sim.run_for(0.05)


def test_the_motion_controller_stops_when_slam_falls_silent_and_goes_on_when_it_is_back(caplog):
    rig = MotionRig()
    with rig.sim, caplog.at_level(logging.INFO, logger="mbot.motion"):
        _drive(rig, 0.5)
        rig.publish(channels.CONTROLLER_PATH, path_to_msg([Pose(0, 0, 0), Pose(3, 0, 0)], rig.now()))
        _drive(rig, 1.0)
        assert rig.commands[-1].trans_v > 0.05
        _drive(rig, 0.9, slam=False)          # odometry still comes, SLAM (or its lidar) has stopped
        assert rig.commands[-1].trans_v > 0.0
        _drive(rig, 0.3, slam=False)          # past slam_timeout_s = 1 s
        assert rig.commands[-1].trans_v == 0.0 and rig.commands[-1].angular_v == 0.0
        assert rig.status[-1].state == controller_status_t.STATE_STOPPED and rig.status[-1].detail == "SLAM pose stale"
        _drive(rig, 1.0)
        assert rig.commands[-1].trans_v > 0.05 and rig.status[-1].state == controller_status_t.STATE_FOLLOWING
    messages = [r.getMessage() for r in caplog.records]
    assert "SLAM pose stale: robot stopped" in messages and "pose input fresh again: resuming the path" in messages


def test_without_any_slam_pose_the_motion_controller_steers_by_odometry():
    rig = MotionRig()
    with rig.sim:
        _drive(rig, 0.5, slam=False)
        rig.publish(channels.CONTROLLER_PATH, path_to_msg([Pose(0, 0, 0), Pose(3, 0, 0)], rig.now()))
        _drive(rig, 3.0, slam=False)
        assert rig.commands[-1].trans_v > 0.05


def test_slam_says_once_when_lidar_or_odometry_fall_silent_and_when_they_are_back(caplog):
    rig = SlamRig()
    with rig.sim, caplog.at_level(logging.INFO, logger="mbot.slam"):
        for _ in range(10):
            rig.feed()
        rig.sim.run_for(5.0)                  # both stop
        assert rig.node.stats.input_silences == 2
        for _ in range(10):
            rig.feed()
        rig.check_healthy()
    messages = [r.getMessage() for r in caplog.records]
    assert sum(m.startswith("no LIDAR for 2.0 s") for m in messages) == 1
    assert sum(m.startswith("no ODOMETRY for 2.0 s") for m in messages) == 1
    assert any(m.startswith("LIDAR is back after 5.") for m in messages)
    assert any(m.startswith("ODOMETRY is back after 5.") for m in messages)


def default_of(owner_path: str, name: str):
    """The default of a module constant, a dataclass field or an __init__ parameter, by dotted path."""
    try:
        owner = importlib.import_module(owner_path)
    except ModuleNotFoundError:
        module_name, class_name = owner_path.rsplit(".", 1)
        owner = getattr(importlib.import_module(module_name), class_name)
    if hasattr(owner, "__dataclass_fields__"):
        return owner.__dataclass_fields__[name].default
    if isinstance(owner, type):
        return inspect.signature(owner).parameters[name].default
    return getattr(owner, name)


def test_the_watchdog_table_names_real_parameters_with_their_defaults():
    text = (REPO / "docs" / "RELIABILITY.md").read_text()
    table = text[text.index("## Watchdogs"):]
    table = table[:table.index("\n## ", 3)] if "\n## " in table[3:] else table
    found = re.findall(r"`([\w.]+)\.(\w+) = ([^`]+)`", table)
    assert len(found) >= 15
    for owner, name, default in found:
        value = default_of(owner, name)
        assert repr(value) == default or f"{value:g}" == default, (owner, name, value, default)
