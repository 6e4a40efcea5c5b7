"""Wrong arguments for every `mbot` subcommand: one clear line on stderr, exit status 2, no traceback, and
before any work is done. In-process through `mbot.cli.main` (one test per command), with a few real
processes as a check that the process gives the same."""

from __future__ import annotations

import logging
import re
import signal
import subprocess
import sys

import pytest

from conftest import REPO, subprocess_env
from mbot.cli import COMMANDS, main

MISSING, FOLDER, JUNK, TEXT = "{tmp}/missing.map", "{tmp}/folder", "{tmp}/junk.bin", "{tmp}/text.map"
UNWRITABLE = "/proc/no-such-dir/out.png"   # a folder that cannot be made, even by root
LOG = str(REPO / "logs" / "stationary_convex_10mx10m_5cm.log")
MAP = str(REPO / "logs" / "stationary_convex_10mx10m_5cm.map")
NUMBERS = ["abc", "nan", "inf", "-1", "0"]   # wrong for any positive number

# Every command's wrong arguments. Unknown options and -v with -q are added for each.
BAD: dict[str, list[list[str]]] = {
    "sim": [["--world", "nowhere"], ["--map", MISSING], ["--map", FOLDER], ["--map", JUNK], ["--map", TEXT],
            ["--start", "1,2"], ["--start", "nan,0,0"], ["--seed", "abc"], ["--ports-file", FOLDER],
            ["--ports-file", UNWRITABLE], ["--lcm-url", "nonsense://x"], ["--lcm-url", "udpm"],
            *(["--physics-rate-hz", n] for n in NUMBERS), *(["--board-rate-hz", n] for n in NUMBERS)],
    "firmware": [*(["--rate-hz", n] for n in NUMBERS), ["--rate-hz", "5000"], *(["--baud", n] for n in NUMBERS),
                 ["--calibration", MISSING], ["--calibration", FOLDER], ["--calibration", JUNK],
                 ["--calibration", TEXT], *(["--gyro-threshold", n] for n in NUMBERS), ["--port", MISSING],
                 ["--port", FOLDER], ["--controller", "bangbang"], ["--lcm-url", "x"]],
    "lidar": [*(["--baud", n] for n in NUMBERS), ["--motor", "sideways"], ["--port", MISSING], ["--port", FOLDER],
              ["--lcm-url", "http://x"]],
    "motion": [*(["--max-speed", n] for n in NUMBERS), ["--k-rho", "nan"], ["--k-alpha", "inf"], ["--k-beta", "x"],
               ["--rate-hz", "5"], *(["--rate-hz", n] for n in NUMBERS), ["--mode", "zigzag"], ["--preset", "warp"]],
    "calibrate": [["--out", FOLDER], ["--out", UNWRITABLE], ["--png", UNWRITABLE], ["--png", "{tmp}/plot.jpg"],
                  ["--png", FOLDER], *(["--baud", n] for n in NUMBERS), ["--port", MISSING], ["--seed", "1.5"]],
    "step-test": [["--calibration", JUNK], ["--calibration", MISSING], ["--png", UNWRITABLE], ["--png", FOLDER],
                  ["--sequence", "sideways"], ["--controller", "x"], ["--port", MISSING], ["--baud", "0"]],
    "drive-square": [*(["--side", n] for n in NUMBERS), *(["--loops", n] for n in ("0", "-2", "1.5")),
                     *(["--timeout", n] for n in NUMBERS), ["--png", UNWRITABLE], ["--calibration", MISSING],
                     ["--calibration", JUNK], ["--preset", "x"]],
    "scenario": [*(["--duration", n] for n in NUMBERS), ["--loops", "0"], ["--side", "0"], ["--waypoints", "1,2,x"],
                 ["--waypoints", "nan,1"], ["--map", TEXT], ["--map", MISSING], ["--log", UNWRITABLE],
                 ["--log", FOLDER], ["--save-map", UNWRITABLE], ["--start", "1,2,3,4"], ["--drive", "x"]],
    "slam": [*(["--particles", n] for n in ("0", "-3", "abc")), ["--beams", "0"],
             *(["--map-period", n] for n in NUMBERS),
             ["--autosave-period", "-1"], ["--start-pose", "0", "0", "nan"], ["--start-pose", "0", "0"],
             ["--map", MISSING], ["--map", FOLDER], ["--map", JUNK], ["--resume", "{tmp}/missing"],
             ["--log", MISSING], ["--log", FOLDER], ["--log", JUNK], ["--log", LOG, "--out", "/proc/no-such-dir/o"],
             ["--log", LOG, "--record", UNWRITABLE], ["--autosave", UNWRITABLE], ["--record", "x.log"],
             ["--mapping-only", "--action-only"], ["--pose-source", "GPS"], ["--sensor-model", "x"],
             ["--map-size", "0", "5"], ["--map-size", "nan", "5"], ["--cell-size", "0"], ["--global"],
             ["--map", MAP, "--global", "--start-pose", "0", "0", "0"], ["--global-particles", "0"]],
    "planner": [*(["--robot-radius", n] for n in ("-1", "nan", "inf", "x")), ["--cost-distance", "-0.1"],
                ["--cost-exponent", "nan"], ["--snap-radius", "inf"], ["--goal-reached", "-1"],
                ["--connectivity", "6"], ["--lcm-url", "nope"]],
    "astar-test": [[], [MISSING], [FOLDER], [JUNK], [TEXT, TEXT], ["--repeat", "0", TEXT],
                   [MAP, "{tmp}/missing_poses.txt"], [MAP, JUNK], [MAP, MAP], ["--png", UNWRITABLE, MAP, TEXT]],
    "botgui": [*(["--fps", n] for n in NUMBERS), ["--duration", "-1"], ["--timeout", "nan"],
               ["--snapshot", UNWRITABLE], ["--snapshot", FOLDER], ["--lcm-url", "x"]],
    "logplayer": [[], [MISSING], [FOLDER], [JUNK], [TEXT], *(["-s", n, LOG] for n in NUMBERS), ["-e", "(", LOG],
                  ["-x", "[", LOG], ["--start", "-1", LOG], ["--start", "nan", LOG], ["--lcm-url", "x", LOG]],
    "launch": [["--profile", "moon"], ["--without", "everything"], ["--map", MISSING], ["--map", JUNK],
               ["--seed", "abc"], ["--world", "nowhere"], ["--lcm-url", "x"]],
    "import": [[], ["carmen"], ["carmen", TEXT], ["xml", TEXT, "{tmp}/o.log"], ["carmen", MISSING, "{tmp}/o.log"],
               ["carmen", FOLDER, "{tmp}/o.log"], ["carmen", JUNK, "{tmp}/o.log"], ["carmen", TEXT, "{tmp}/o.log"],
               ["carmen", TEXT, FOLDER], ["carmen", TEXT, UNWRITABLE], ["carmen", LOG, "{tmp}/o.log"],
               *(["carmen", TEXT, "{tmp}/o.log", "--max-range", n] for n in NUMBERS),
               ["carmen", TEXT, "{tmp}/o.log", "--odometry-times", "never"]],
    "map": [[], [MISSING], [FOLDER], [JUNK], [TEXT], [MAP, "--png", UNWRITABLE], [MAP, "--png", FOLDER],
            [MAP, "--png", "{tmp}/map.bmp"], *([MAP, "--pixels-per-cell", n] for n in ("0", "-1", "x"))],
    "explore": [*(["--robot-radius", n] for n in ("-1", "nan", "x")), ["--min-frontier", "nan"],
                ["--size-weight", "abc"], ["--max-failures", "0"], *(["--progress-timeout", n] for n in NUMBERS),
                ["--team-number", "x"], ["--connectivity", "5"], ["--lcm-url", "x"]],
    "mission": [["--world", "moon"], ["--map", MISSING], ["--map", JUNK], ["--map", FOLDER], ["--particles", "0"],
                *(["--max-time", n] for n in NUMBERS), *(["--message-loss", n] for n in ("2", "1", "-0.1", "nan")),
                ["--out", "/proc/no-such-dir/o"], ["--out", JUNK], ["--seed", "x"], ["--fault", "bogus"],
                ["--fault", "lidar-silent:-1"], ["--fault", "lidar-silent:1:0"], ["--fault", "message-loss:0:inf:2"],
                ["--fault", "utime-back:1:2:3:4"]],
    "fault-drill": [*(["--packet-loss", n] for n in ("1", "-0.1", "nan", "x")), ["--kill-slam-at", "-1"],
                    *(["--down-for", n] for n in NUMBERS), ["--max-time", "0"], ["--map", MISSING], ["--map", JUNK],
                    ["--world", "nowhere"], ["--json", UNWRITABLE], ["--json", FOLDER], ["--seed", "x"],
                    ["--lcm-url", "x"]],
    "localize": [*(["--speed", n] for n in NUMBERS), ["--margin", "-1"], ["--max-drive", "0"], ["--seed", "x"],
                 ["--lcm-url", "x"]],
}
LOG_LINE = re.compile(r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d,\d+ (DEBUG|INFO|WARNING) ")
PROGRESS_BAR = re.compile(r"\[[#.]+\] +\d+%$")


def error_lines(err: str) -> list[str]:
    """stderr without log lines and progress bars: what the user is told is wrong."""
    return [line for line in err.splitlines() if line.strip() and not LOG_LINE.match(line)
            and not PROGRESS_BAR.search(line)]


@pytest.fixture
def files(tmp_path):
    (tmp_path / "folder").mkdir()
    (tmp_path / "junk.bin").write_bytes(b"\x00\xff\xfe junk \x89PNG" * 10)
    (tmp_path / "text.map").write_text("this is not a map\n")
    return tmp_path


@pytest.fixture
def restore_logging():
    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level
    yield
    root.handlers[:], root.level = handlers, level


def cases(command: str) -> list[list[str]]:
    return BAD[command] + [["--no-such-option"], ["-v", "-q"], ["stray-positional-argument"]]


class Hung(Exception):
    pass


def run_main(argv: list[str], limit_s: int = 20) -> int:
    """`mbot.cli.main(argv)`'s status; a command that gets going instead of refusing is stopped as Hung."""
    def hung(*_):
        raise Hung(" ".join(argv))
    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(limit_s)
    try:
        return main(argv)
    except SystemExit as done:   # argparse's own exit
        return done.code
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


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
