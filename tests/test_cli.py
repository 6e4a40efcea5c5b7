"""The `mbot` command line: help, one-line errors with exit status 2, logging levels."""

from __future__ import annotations

import subprocess
import sys

import pytest

from conftest import subprocess_env
from mbot.cli import COMMANDS, main


def _mbot(*args):
    return subprocess.run([sys.executable, "-m", "mbot.cli", *args], capture_output=True, text=True,
                          env=subprocess_env(), timeout=120)


def test_help_lists_one_subcommand_per_process():
    result = _mbot("--help")
    assert result.returncode == 0
    for name in ("firmware", "lidar", "sim", "motion", "slam", "planner", "explore", "botgui", "logplayer",
                 "launch", "mission", "astar-test"):
        assert name in COMMANDS
        assert f"    {name}" in result.stdout


def test_no_command_prints_help_and_fails(capsys):
    assert main([]) == 2
    assert "commands" in capsys.readouterr().out


@pytest.mark.parametrize("args, words", [
    (["frobnicate"], "unknown command 'frobnicate'"),
    (["map"], "the following arguments are required: show|convert|FILE"),
    (["map", "x.map", "--pixels-per-cell", "zero"], "'zero' is not an integer"),
    (["map", "x.map", "--bogus"], "unrecognized arguments: --bogus"),
    (["map", "/nonexistent/x.map"], "cannot read map file"),
])
def test_wrong_arguments_give_one_line_and_status_2(args, words):
    result = _mbot(*args)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], result.stderr
    assert "Traceback" not in result.stderr


def test_map_command_describes_and_renders(botlab, tmp_path):
    out = tmp_path / "convex.png"
    result = _mbot("map", str(botlab / "convex.map"), "--png", str(out), "-q")
    assert result.returncode == 0, result.stderr
    assert "200 x 200 cells" in result.stdout and out.stat().st_size > 0


def test_verbose_and_quiet_are_exclusive():
    result = _mbot("map", "x.map", "-v", "-q")
    assert result.returncode == 2 and "not allowed with" in result.stderr
