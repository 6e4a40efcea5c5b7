"""Wrong arguments for every `mbot` subcommand, and running a command in-process as a test or benchmark would:
each must end with one clear line on stderr and exit status 2, before any work is done."""

from __future__ import annotations

import re
import signal
from pathlib import Path

from mbot.cli import main
from mbot.testkit.repo import REPO

MISSING, FOLDER, JUNK, TEXT = "{tmp}/missing.map", "{tmp}/folder", "{tmp}/junk.bin", "{tmp}/text.map"
UNWRITABLE = "/proc/no-such-dir/out.png"   # a folder that cannot be made, even by root
LOG = str(REPO / "logs" / "stationary_convex_10mx10m_5cm.log")
MAP = str(REPO / "logs" / "stationary_convex_10mx10m_5cm.map")
NUMBERS = ["abc", "nan", "inf", "-1", "0"]   # wrong for any positive number

# Every command's wrong arguments ({tmp}: a folder holding `folder/`, `junk.bin` and `text.map`). Unknown options and -v with -q are added for each.
BAD: dict[str, list[list[str]]] = {
    "sim": [["--world", "nowhere"], ["--map", MISSING], ["--map", FOLDER], ["--map", JUNK], ["--map", TEXT],
            ["--start", "1,2"], ["--start", "nan,0,0"], ["--seed", "abc"], ["--ports-file", FOLDER],
            ["--ports-file", UNWRITABLE], ["--lcm-url", "nonsense://x"], ["--lcm-url", "udpm"],
            *(["--physics-rate-hz", n] for n in NUMBERS), *(["--board-rate-hz", n] for n in NUMBERS),
            ["--board", "arduino"]],
    "firmware": [*(["--rate-hz", n] for n in NUMBERS), ["--rate-hz", "5000"], *(["--baud", n] for n in NUMBERS),
                 ["--calibration", MISSING], ["--calibration", FOLDER], ["--calibration", JUNK],
                 ["--calibration", TEXT], *(["--gyro-threshold", n] for n in NUMBERS), ["--port", MISSING],
                 ["--port", FOLDER], ["--controller", "bangbang"], ["--lcm-url", "x"], ["--board", "arduino"],
                 ["--board", "serial"], ["--board", "beaglebone", "--port", MISSING], ["--board", "beaglebone"]],
    "bridge": [["--port", MISSING], ["--port", FOLDER], *(["--baud", n] for n in NUMBERS), ["--drive", "sideways"],
               ["--calibration", MISSING], ["--calibration", JUNK], ["--calibration", TEXT],
               *(["--command-timeout", n] for n in NUMBERS), ["--lcm-url", "x"]],
    "lidar": [*(["--baud", n] for n in NUMBERS), ["--motor", "sideways"], ["--port", MISSING], ["--port", FOLDER],
              ["--lcm-url", "http://x"]],
    "motion": [*(["--max-speed", n] for n in NUMBERS), ["--k-rho", "nan"], ["--k-alpha", "inf"], ["--k-beta", "x"],
               ["--rate-hz", "5"], *(["--rate-hz", n] for n in NUMBERS), ["--mode", "zigzag"], ["--preset", "warp"],
               *(["--pose-timeout", n] for n in NUMBERS), *(["--slam-timeout", n] for n in NUMBERS)],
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
             ["--map", MAP, "--global", "--start-pose", "0", "0", "0"], ["--global-particles", "0"],
             *(["--max-range-m", n] for n in (*NUMBERS, "0.1")), *(["--max-lateness", n] for n in NUMBERS),
             *(["--input-timeout", n] for n in NUMBERS)],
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
               ["--seed", "abc"], ["--world", "nowhere"], ["--lcm-url", "x"], ["--board", "arduino"],
               ["--board", "beaglebone"]],
    "import": [[], ["carmen"], ["carmen", TEXT], ["xml", TEXT, "{tmp}/o.log"], ["carmen", MISSING, "{tmp}/o.log"],
               ["carmen", FOLDER, "{tmp}/o.log"], ["carmen", JUNK, "{tmp}/o.log"], ["carmen", TEXT, "{tmp}/o.log"],
               ["carmen", TEXT, FOLDER], ["carmen", TEXT, UNWRITABLE], ["carmen", LOG, "{tmp}/o.log"],
               *(["carmen", TEXT, "{tmp}/o.log", "--max-range", n] for n in NUMBERS),
               ["carmen", TEXT, "{tmp}/o.log", "--odometry-times", "never"]],
    "map": [[], [MISSING], [FOLDER], [JUNK], [TEXT], [MAP, "--png", UNWRITABLE], [MAP, "--png", FOLDER],
            [MAP, "--png", "{tmp}/map.bmp"], *([MAP, "--pixels-per-cell", n] for n in ("0", "-1", "x")),
            ["show"], ["convert", MAP], ["convert", MAP, "{tmp}/x.png"], ["convert", JUNK, "{tmp}/x.map"],
            ["convert", "{tmp}/missing.yaml", "{tmp}/x.map"], ["convert", MAP, FOLDER + ".yaml", "--mode", "scale"]],
    "explore": [*(["--robot-radius", n] for n in ("-1", "nan", "x")), ["--min-frontier", "nan"],
                ["--size-weight", "abc"], ["--max-failures", "0"], *(["--progress-timeout", n] for n in NUMBERS),
                ["--team-number", "x"], ["--connectivity", "5"], ["--lcm-url", "x"],
                *(["--pose-timeout", n] for n in NUMBERS)],
    "mission": [["--world", "moon"], ["--map", MISSING], ["--map", JUNK], ["--map", FOLDER], ["--particles", "0"],
                *(["--max-time", n] for n in NUMBERS), *(["--message-loss", n] for n in ("2", "1", "-0.1", "nan")),
                ["--out", "/proc/no-such-dir/o"], ["--out", JUNK], ["--seed", "x"], ["--fault", "bogus"],
                ["--fault", "lidar-silent:-1"], ["--fault", "lidar-silent:1:0"], ["--fault", "message-loss:0:inf:2"],
                ["--fault", "utime-back:1:2:3:4"], ["--start", "1,2"], ["--start", "nan,0,0"], ["--start", "99,99,0"]],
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


def write_bad_files(folder: Path) -> Path:
    """Make the files the cases name ({tmp} is `folder`): a folder, a binary junk file and a text non-map."""
    (folder / "folder").mkdir()
    (folder / "junk.bin").write_bytes(b"\x00\xff\xfe junk \x89PNG" * 10)
    (folder / "text.map").write_text("this is not a map\n")
    return folder


def cases(command: str) -> list[list[str]]:
    """`command`'s own wrong arguments, and the wrong arguments every command must refuse."""
    return BAD[command] + [["--no-such-option"], ["-v", "-q"], ["stray-positional-argument"]]


class Hung(Exception):
    """A command that got going instead of refusing its arguments."""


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
