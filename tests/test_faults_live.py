"""Faults in the live stack of OS processes on real LCM (`mbot fault-drill`): SLAM killed with SIGKILL and
restarted with --resume, then the lidar driver and the firmware frozen with SIGSTOP for 2 s each, under real
packet loss (10%, on a private network namespace) where this machine allows it."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from conftest import subprocess_env
from mbot.tools.fault_drill import packet_loss_available


def test_slam_killed_and_resumed_then_lidar_and_firmware_frozen_in_the_live_stack(lcm_url, tmp_path):
    loss = 0.1 if packet_loss_available() is None else 0.0
    report_file = tmp_path / "drill.json"
    done = subprocess.run([sys.executable, "-m", "mbot.cli", "fault-drill", "--lcm-url", lcm_url, "--world", "maze",
                           "--seed", "3", "--kill-slam-at", "4", "--down-for", "3", "--pause", "lidar:12:2",
                           "--pause", "firmware:17:2", "--stop-after-resume", "17",
                           "--packet-loss", str(loss), "--max-time", "240", "--json", str(report_file)],
                          capture_output=True, text=True, env=subprocess_env(), timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    report = json.loads(report_file.read_text())
    assert report["result"] == "stopped" and report["collisions"] == 0
    assert report["slam_poses_while_down"] == 0          # SLAM was dead ...
    assert report["travel_while_down_m"] < 0.005         # ... and the robot stood still
    assert report["resume_error_m"] < 0.05               # the restarted SLAM took up where the robot was
    assert report["travel_after_m"] > 0.2                # and exploration went on
    lidar, firmware = report["pauses"]
    for pause in (lidar, firmware):     # frozen: no scans, or no odometry (SLAM drops its scans) and no duty frames
        assert pause["stopped_at_s"] < pause["continued_at_s"]   # it was made, and undone
        assert pause["slam_poses_while_stopped"] == 0
        assert pause["travel_while_stopped_m"] < 0.005    # the robot stood (motion controller; board watchdog)
    assert lidar["travel_after_m"] > 0.2 and firmware["travel_after_m"] > 0.1   # and went on when they woke
    if loss:
        assert 0.8 < report["true_pose_share"] < 0.97    # about a tenth of the packets lost
    else:
        assert report["true_pose_share"] > 0.97
    assert "Traceback" not in done.stdout + done.stderr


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
