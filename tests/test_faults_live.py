"""Faults in the live stack of OS processes on real LCM (`mbot fault-drill`): SLAM killed with SIGKILL and
restarted with --resume, then the lidar driver frozen with SIGSTOP for 3 s and the firmware for 2 s, under real
packet loss (10%, on a private network namespace) where this machine allows it."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from conftest import subprocess_env
from mbot.tools.fault_drill import packet_loss_available


LOSS_UNAVAILABLE = packet_loss_available()   # why real packet loss cannot be made here, or None


@pytest.fixture(scope="module")
def drill(tmp_path_factory):
    """One drill for the module's tests: its exit, output and JSON report (under 10 % packet loss if possible)."""
    port = 20000 + os.getpid() % 40000
    report_file = tmp_path_factory.mktemp("drill") / "drill.json"
    loss = 0.0 if LOSS_UNAVAILABLE else 0.1
    done = subprocess.run([sys.executable, "-m", "mbot.cli", "fault-drill", "--lcm-url",
                           f"udpm://239.255.76.67:{port}?ttl=0", "--world", "maze",
                           "--seed", "3", "--kill-slam-at", "4", "--down-for", "3", "--pause", "lidar:12:3",
                           "--pause", "firmware:17:2", "--stop-after-resume", "17",
                           "--packet-loss", str(loss), "--max-time", "240", "--json", str(report_file)],
                          capture_output=True, text=True, env=subprocess_env(), timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    return done, json.loads(report_file.read_text())


def test_slam_killed_and_resumed_then_lidar_and_firmware_frozen_in_the_live_stack(drill):
    done, report = drill
    assert report["result"] == "stopped" and report["collisions"] == 0
    assert report["slam_poses_while_down"] == 0          # SLAM was dead ...
    assert report["travel_while_down_m"] < 0.005         # ... and the robot stood still
    assert report["resume_error_m"] < 0.05               # the restarted SLAM took up where the robot was
    assert report["travel_after_m"] > 0.2                # and exploration went on
    lidar, firmware = report["pauses"]
    for pause in (lidar, firmware):     # frozen: no scans, or no odometry (SLAM drops its scans) and no duty frames
        assert pause["stopped_at_s"] < pause["continued_at_s"]   # it was made, and undone
        assert pause["slam_poses_while_stopped"] == 0
        assert pause["stand_from_s"] < pause["continued_at_s"] - 0.2   # the stop was due well inside the freeze
        assert pause["travel_while_stopped_m"] < 0.005    # the robot stood (motion controller; board watchdog)
    assert lidar["travel_after_m"] > 0.2 and firmware["travel_after_m"] > 0.1   # and went on when they woke
    assert "Traceback" not in done.stdout + done.stderr


def test_the_drill_lost_about_a_tenth_of_the_packets(drill):
    if LOSS_UNAVAILABLE:
        pytest.skip(f"real packet loss {LOSS_UNAVAILABLE}: the drill ran without loss")
    assert 0.8 < drill[1]["true_pose_share"] < 0.97


def test_without_loss_the_drill_sees_every_true_pose(drill):
    if not LOSS_UNAVAILABLE:
        pytest.skip("the drill ran with real packet loss")
    assert drill[1]["true_pose_share"] > 0.97


def test_fault_drill_refuses_a_pause_it_cannot_make_in_one_line(capsys):
    from mbot.cli import main

    for bad in ("slam:1:2", "lidar:1", "lidar:-1:2", "lidar:1:0"):
        with pytest.raises(SystemExit) as exit_:
            main(["fault-drill", "--pause", bad])
        assert exit_.value.code == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("mbot fault-drill: error:") and "\n" not in err


def test_fault_drill_refuses_a_loss_of_one_in_one_line(capsys):
    from mbot.cli import main

    with pytest.raises(SystemExit) as exit_:
        main(["fault-drill", "--packet-loss", "1"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("mbot fault-drill: error:") and "below 1" in err and "\n" not in err
