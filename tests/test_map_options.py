"""Every `--map` option takes a ROS map_server YAML as well as a `.map`; `mbot mission --start` and `mbot sim
--start` put the robot where asked, and refuse a start in a wall or off the map in one line."""

from __future__ import annotations

import json
import math

import lcm
import pytest

from lcmtypes import pose_xyt_t
from mbot import channels
from mbot.cli import main
from mbot.grid import OccupancyGrid
from mbot.maps.rosmap import write_ros_map
from mbot.robot.sim.cli import load_world
from mbot.robot.sim.worlds import maze

SHIFT_X, SHIFT_Y = -0.9, -0.6  # the ROS map's origin: the maze moved so that its middle is (0, 0)


@pytest.fixture
def maze_yaml(tmp_path):
    """The small maze (1.8 m x 1.2 m) as a ROS map with its origin off zero; its start pose, moved likewise."""
    world, start = maze(1, rows=2, cols=3)
    grid = world.to_grid()
    write_ros_map(OccupancyGrid(grid.cells, SHIFT_X, SHIFT_Y, grid.meters_per_cell), tmp_path / "maze.yaml")
    return tmp_path / "maze.yaml", world, (start.x + SHIFT_X, start.y + SHIFT_Y, start.theta)


def test_the_simulators_world_from_a_ros_map_has_the_same_walls_where_the_yaml_puts_them(maze_yaml):
    path, world, start = maze_yaml
    loaded, pose = load_world("convex", str(path), 0, None)
    assert (loaded.walls == world.walls).all()
    assert (loaded.origin_x_m, loaded.origin_y_m) == (SHIFT_X, SHIFT_Y)
    assert loaded.disc_is_free(start[0], start[1], 0.1)
    assert SHIFT_X < pose.x < SHIFT_X + 1.8 and SHIFT_Y < pose.y < SHIFT_Y + 1.2  # the free place nearest the middle


def test_mission_explores_a_ros_map_from_the_start_it_is_given(maze_yaml, tmp_path, capsys):
    path, _, start = maze_yaml
    out = tmp_path / "out"
    assert main(["mission", "--map", str(path), "--start=" + ",".join(map(str, start)), "--particles", "100",
                 "--out", str(out), "-q"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["result"] == "completed" and summary["collisions"] == 0
    assert summary["explored_fraction"] >= 0.95 and summary["home_error_m"] <= 0.1
    first = next(pose_xyt_t.decode(e.data) for e in lcm.EventLog(str(out / "mission.log"), "r")
                 if e.channel == channels.TRUE_POSE)
    assert math.dist((first.x, first.y), start[:2]) < 1e-6 and abs(first.theta - start[2]) < 1e-6
    assert f"exploring the {path}" in capsys.readouterr().out


@pytest.mark.parametrize("command", ["mission", "sim"])
@pytest.mark.parametrize("where", ["in a wall", "off the map"])
def test_a_start_in_a_wall_or_off_the_map_is_one_line_exit_2(maze_yaml, tmp_path, capsys, command, where):
    path, _, _ = maze_yaml
    start = f"{SHIFT_X + 0.025},{SHIFT_Y + 0.3},0" if where == "in a wall" else "5,0,0"  # the left wall; beyond it
    assert main([command, "--map", str(path), f"--start={start}", *(["--out", str(tmp_path / "o")]
                                                                  if command == "mission" else [])]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "in a wall or off the map" in err, err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv", [
    ["mission", "--map", "{yaml}", "--out", "{tmp}/o"],
    ["sim", "--map", "{yaml}"],
    ["scenario", "--map", "{yaml}"],
    ["slam", "--map", "{yaml}", "--log", "{tmp}/none.log"],
    ["launch", "--map", "{yaml}", "--no-gui"],
    ["launch", "--profile", "robot", "--localize", "{yaml}"],
    ["fault-drill", "--map", "{yaml}"],
])
def test_every_map_option_reads_a_ros_yaml(tmp_path, capsys, argv):
    """A YAML whose image is missing: each command got as far as looking for the image, and says so."""
    (tmp_path / "w.yaml").write_text("image: gone.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\n"
                                     "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    command = [a.format(yaml=tmp_path / "w.yaml", tmp=tmp_path) for a in argv]
    assert main(command) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "gone.pgm: cannot read the image" in err, err
