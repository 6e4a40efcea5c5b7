"""`mbot astar-test`: the course's sample maps all pass; wrong expectations and bad files are reported."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from mbot.cli import main
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.maps.mapfile import write_map
from planner.astar_test import original_path_check, read_poses, time_stats


def test_every_course_sample_passes(botlab, capsys):
    assert main(["astar-test", str(botlab)]) == 0
    out = capsys.readouterr().out
    for name in ("convex.map", "empty.map", "filled.map", "wide.map"):
        assert f"{name}: " in out
    assert "18 of 18 pairs correct" in out and "INCORRECT" not in out
    assert "Table XIV" in out


@pytest.mark.parametrize("name, pairs", [("convex", 4), ("empty", 5), ("filled", 5), ("wide", 4)])
def test_each_course_sample_passes_on_its_own(botlab, capsys, name, pairs):
    assert main(["astar-test", str(botlab / f"{name}.map"), str(botlab / f"{name}_poses.txt")]) == 0
    out = capsys.readouterr().out
    assert f"{pairs} of {pairs} correct" in out
    assert out.count(": correct") == pairs


def test_a_wrong_expectation_fails_with_status_1(tmp_path, botlab, capsys):
    shutil.copy(botlab / "wide.map", tmp_path / "wide.map")
    # the gap in wide.map's wall is 0.5 m: a path exists, the file claims it does not
    (tmp_path / "wide_poses.txt").write_text("2\n0 -5 0 5 0\n-5 5 5 5 1\n")
    assert main(["astar-test", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "INCORRECT" in out and "1 of 2 pairs correct: 1 INCORRECT" in out


def test_timing_table_counts_successful_and_failed_attempts(tmp_path, capsys):
    cells = np.full((40, 40), -100, np.int8)
    write_map(OccupancyGrid(cells, 0.0, 0.0, 0.05), tmp_path / "room.map")
    (tmp_path / "room_poses.txt").write_text("3\n0.5 0.5 1.5 1.5 1\n0.5 0.5 5 5 0\n1 1 0.4 1.8 1\n")
    assert main(["astar-test", str(tmp_path / "room.map"), str(tmp_path / "room_poses.txt"), "--repeat", "3"]) == 0
    out = capsys.readouterr().out
    rows = {line.split()[0]: line.split() for line in out.splitlines()
            if line.strip().startswith(("successful", "failed"))}
    assert rows["successful"][1] == "6" and rows["failed"][1] == "3"    # 2 and 1 pairs, 3 times each


def test_pngs_of_the_planned_paths(tmp_path, botlab, capsys):
    assert main(["astar-test", str(botlab / "wide.map"), str(botlab / "wide_poses.txt"), "--png", str(tmp_path)]) == 0
    written = sorted(p.name for p in tmp_path.glob("*.png"))
    assert written == ["wide_1.png", "wide_2.png", "wide_3.png", "wide_4.png"]
    assert (tmp_path / "wide_3.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("content, words", [
    ("", "empty file"),
    ("two\n", "expected the number of pairs"),
    ("2\n0 0 1 1 1\n", "says 2 pairs but 1 follow"),
    ("1\n0 0 1 1\n", ":2: expected 'start_x start_y goal_x goal_y should_exist'"),
    ("1\n0 0 1 1 2\n", "then 0 or 1"),
    ("1\n0 0 nan 1 1\n", ":2: expected"),
])
def test_bad_poses_files_are_one_line_and_status_2(tmp_path, botlab, capsys, content, words):
    poses = tmp_path / "bad_poses.txt"
    poses.write_text(content)
    assert main(["astar-test", str(botlab / "empty.map"), str(poses)]) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_bad_arguments_and_map_files_are_one_line_and_status_2(tmp_path, botlab, capsys):
    (tmp_path / "broken.map").write_text("0 0 2 2 0.05\n1 2\n")
    (tmp_path / "broken_poses.txt").write_text("0\n")
    cases = [[str(tmp_path / "broken.map"), str(tmp_path / "broken_poses.txt")],
             [str(botlab / "empty.map")],                                    # no poses file
             [str(botlab), str(botlab / "empty_poses.txt")],                 # a folder and a file
             [str(tmp_path / "missing.map"), str(tmp_path / "missing_poses.txt")],
             [str(tmp_path / "nothing_here")]]
    (tmp_path / "nothing_here").mkdir()
    for args in cases:
        assert main(["astar-test", *args]) == 2, args
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err


def test_read_poses_and_the_original_check():
    cells = np.full((10, 10), -100, np.int8)
    cells[5, 5] = 10
    grid = OccupancyGrid(cells, 0.0, 0.0, 0.05)
    # cell (5, 5) is occupied: a pose two cells away (0.1 m, the radius) touches it; three cells away does not
    assert not original_path_check(grid, [Pose(0.025, 0.025, 0), Pose(0.375, 0.275, 0)], 0.1)
    assert original_path_check(grid, [Pose(0.025, 0.025, 0), Pose(0.425, 0.275, 0)], 0.1)
    assert not original_path_check(grid, [Pose(0.025, 0.025, 0)], 0.1)      # one pose: no path
    assert original_path_check(grid, [Pose(-1, -1, 0), Pose(-2, -2, 0)], 0.1)  # outside counts as unknown
    assert time_stats([])[0] == 0 and time_stats([1.0, 3.0])[1:] == (2.0, 2.0, 3.0, 1.0)


def test_read_poses_accepts_blank_lines(tmp_path):
    path = tmp_path / "p.txt"
    path.write_text("2\n\n1 2 3 4 1\n-1.5 0 0 0.5 0\n\n")
    pairs = read_poses(path)
    assert [(p.start.x, p.goal.y, p.should_exist) for p in pairs] == [(1.0, 4.0, True), (-1.5, 0.5, False)]
