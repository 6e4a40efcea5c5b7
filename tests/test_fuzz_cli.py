"""Wrong arguments for every `mbot` subcommand: one clear line on stderr, exit status 2, no traceback, and
before any work is done. In-process through `mbot.cli.main` (one test per command), with a few real
processes as a check that the process gives the same."""

from __future__ import annotations

import logging
import subprocess
import sys

import pytest

from conftest import subprocess_env
from mbot.cli import COMMANDS
from mbot.testkit.cli_cases import BAD, MAP, UNWRITABLE, cases, error_lines, run_main, write_bad_files


@pytest.fixture
def files(tmp_path):
    return write_bad_files(tmp_path)


@pytest.fixture
def restore_logging():
    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level
    yield
    root.handlers[:], root.level = handlers, level


def test_every_command_has_its_wrong_arguments():
    assert set(BAD) == set(COMMANDS)


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_wrong_arguments_give_one_line_and_status_2(command, files, capsys, restore_logging):
    for args in cases(command):
        argv = [command, *(a.format(tmp=files) for a in args)]
        status = run_main(argv)
        out, err = capsys.readouterr()
        lines = error_lines(err)
        assert status == 2, (argv, status, err)
        assert len(lines) == 1 and "error" in lines[0] and "Traceback" not in err, (argv, err)


@pytest.mark.parametrize("argv", [
    ["sim", "--physics-rate-hz", "nan"],
    ["map", MAP, "--png", UNWRITABLE],
    ["slam", "--start-pose", "0", "0", "nan"],
    ["calibrate", "--png", UNWRITABLE],
])
def test_a_real_process_says_the_same(argv):
    result = subprocess.run([sys.executable, "-m", "mbot.cli", *argv], capture_output=True, text=True, timeout=60,
                            env=subprocess_env())
    lines = error_lines(result.stderr)
    assert result.returncode == 2 and len(lines) == 1 and "error" in lines[0] and result.stdout == "", result
