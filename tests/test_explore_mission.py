"""The whole stack on the simulated runner: a short mission that completes without a collision, its files,
its determinism, its map evaluation; and `mbot explore` as an OS process on real LCM."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import lcm
import numpy as np
import pytest

from conftest import subprocess_env
from explore.evaluation import agreement, map_on_world, reachable_floor, unexplored_floor_m2
from explore.explorer import ExplorerStats
from explore.mission import MissionParams, MissionResult, aligned_mapping, run_mission
from lcmtypes import exploration_status_t, robot_path_t
from mbot import channels
from mbot.cli import main
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.maps.mapfile import read_map, write_map
from mbot.messages import grid_to_msg, pose_to_msg
from mbot.robot.sim.worlds import maze
from mbot.testkit.livebus import Listener


def small_maze():
    return maze(1, rows=2, cols=3)   # 1.8 m x 1.2 m: a mission of about 25 simulated seconds


def test_mission_command_explores_a_small_world_and_writes_everything(tmp_path):
    world, _ = small_maze()
    world_file = tmp_path / "small.map"
    write_map(world.to_grid(), world_file)
    out = tmp_path / "out"
    assert main(["mission", "--map", str(world_file), "--particles", "100", "--out", str(out), "-q"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["result"] == "completed" and summary["reason"] == ""
    assert summary["collisions"] == 0
    assert summary["explored_fraction"] >= 0.95 and summary["home_error_m"] <= 0.1
    assert summary["cell_accuracy"] > 0.8 and summary["walls_mapped"] > 0.95
    assert summary["sim_s"] > 5 and summary["explorer"]["targets_chosen"] >= 1
    assert "result            completed" in (out / "summary.txt").read_text()
    assert read_map(out / "map.map").cells.any()
    assert all((out / name).stat().st_size > 0 for name in ("map.png", "mission.png", "trajectory.png"))
    log = lcm.EventLog(str(out / "mission.log"), "r")
    seen, states = set(), []
    for event in log:
        seen.add(event.channel)
        if event.channel == channels.EXPLORATION_STATUS:
            states.append(exploration_status_t.decode(event.data).state)
    assert {channels.LIDAR, channels.SLAM_MAP, channels.SLAM_POSE, channels.CONTROLLER_PATH, channels.MSG_CONFIRM,
            channels.TRUE_POSE} <= seen
    assert states[0] == exploration_status_t.STATE_INITIALIZING
    assert states[-1] == exploration_status_t.STATE_COMPLETED_EXPLORATION


def test_a_mission_is_deterministic_for_a_seed():
    world, start = small_maze()
    params = MissionParams(seed=4, particles=50, max_sim_s=6.0)
    a, b = run_mission(world, start, params), run_mission(world, start, params)
    assert a.result == "timeout" and a.grid == b.grid
    assert [(p.x, p.y, p.theta) for p in a.trajectory] == [(p.x, p.y, p.theta) for p in b.trajectory]


def test_map_agreement_of_the_world_itself_is_perfect_and_of_nothing_is_zero():
    world, start = small_maze()
    perfect = world.to_grid()
    m = agreement(perfect, world, start, 0.1)
    assert (m.explored_fraction, m.cell_accuracy, m.walls_mapped) == (1.0, 1.0, 1.0)
    mapping = aligned_mapping(world, 1.0)
    empty = OccupancyGrid.unknown(round(mapping.width_m / 0.05), round(mapping.height_m / 0.05), 0.05,
                                  mapping.origin_x_m, mapping.origin_y_m)
    m = agreement(empty, world, start, 0.1)
    assert m.explored_fraction == 0.0 and m.walls_mapped == 0.0 and m.known_cells == 0
    shifted = OccupancyGrid(perfect.cells, perfect.origin_x_m + 0.05, perfect.origin_y_m, 0.05)
    assert np.array_equal(map_on_world(shifted, world)[:, 1:], perfect.cells[:, :-1])


def test_a_map_drawn_displaced_loses_explored_floor_but_not_seen_floor():
    # SLAM's drift draws walls displaced: the floor along them reads unknown cell for cell, though the lidar saw
    # it; the map made at the true poses says what was seen
    world, start = small_maze()
    perfect = world.to_grid()
    shifted = replace(perfect, origin_x_m=perfect.origin_x_m - 0.15)
    m = agreement(shifted, world, start, 0.1, seen=[perfect])
    assert m.explored_fraction < 0.97 and m.seen_fraction == 1.0
    half = perfect.copy()
    half.cells[:, half.width // 2:] = 0
    assert agreement(perfect, world, start, 0.1, seen=[half]).seen_fraction < 0.7
    assert agreement(perfect, world, start, 0.1, seen=[half, perfect]).seen_fraction == 1.0
    assert np.isnan(agreement(perfect, world, start, 0.1).seen_fraction)


def test_a_mission_maps_at_the_true_poses_what_the_lidar_saw():
    world, start = small_maze()
    result = run_mission(world, start, MissionParams(seed=2, particles=50, max_sim_s=20.0))
    m = result.map
    # the lidar saw at least what SLAM's map knows, and more than nothing
    assert 0.2 < m.explored_fraction <= m.seen_fraction + 0.01 and m.seen_fraction <= 1.0


def test_mission_command_refuses_a_missing_map_in_one_line(tmp_path, capsys):
    assert main(["mission", "--map", str(tmp_path / "none.map"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("mbot mission: error:") and "\n" not in err


def test_explore_process_on_real_lcm_sends_a_path_and_its_status(lcm_url):
    cells = np.full((40, 60), -100, np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = 100
    cells[:, 30:] = 0
    grid_msg = grid_to_msg(OccupancyGrid(cells, 0.0, 0.0, 0.05), 0)
    proc = subprocess.Popen([sys.executable, "-m", "mbot.cli", "explore", "--lcm-url", lcm_url],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=subprocess_env())
    listener = Listener(lcm_url, "CONTROLLER_PATH|EXPLORATION_STATUS")

    def publish():
        listener.publish(channels.SLAM_POSE, pose_to_msg(Pose(0.5, 1.0, 0.0)))
        listener.publish(channels.SLAM_MAP, grid_msg)
        listener.spin(0.2)

    try:
        got = listener.spin_until(lambda: listener.on(channels.CONTROLLER_PATH), 60, action=publish)
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=20)
    assert got, err
    path = robot_path_t.decode(listener.on(channels.CONTROLLER_PATH)[0])
    assert path.path_length >= 2 and path.path[-1].x == pytest.approx(1.375)
    states = [exploration_status_t.decode(d).state for d in listener.on(channels.EXPLORATION_STATUS)]
    assert exploration_status_t.STATE_EXPLORING_MAP in states
    assert proc.returncode == 0


def test_explore_command_defaults_are_the_exploration_defaults():
    from explore import cli
    from explore.explorer import ExplorationParams
    from mbot.cli import ArgumentParser

    parser = ArgumentParser()
    cli.add_arguments(parser)
    assert cli.params_from_args(parser.parse_args([])) == ExplorationParams()
    changed = cli.params_from_args(parser.parse_args(["--robot-radius", "0.12", "--max-failures", "5"]))
    assert changed.astar.robot_radius_m == 0.12 and changed.selection.max_failures == 5


def test_unexplored_floor_is_the_reachable_floor_the_map_does_not_know():
    world, start = small_maze()
    assert unexplored_floor_m2(world.to_grid(), world, start, 0.1, 0.9, 0.6) == 0.0
    nothing = OccupancyGrid.unknown(world.width, world.height, 0.05, world.origin_x_m, world.origin_y_m)
    floor = reachable_floor(world, start, 0.1)
    everything = unexplored_floor_m2(nothing, world, start, 0.1, 0.9, 0.6, within_m=5.0)
    assert everything == pytest.approx(floor.sum() * 0.0025)
    corner = unexplored_floor_m2(nothing, world, start, 0.1, 0.0, 0.0, within_m=0.3)
    assert corner == pytest.approx(floor[:6, :6].sum() * 0.0025)


def test_an_incomplete_mission_names_each_frontier_given_up():
    world, start = small_maze()
    result = MissionResult(result="incomplete", reason="1 frontiers given up", sim_s=10.0, wall_s=1.0, cpu_s=1.0,
                           collisions=0, home_error_m=0.01, driven_m=3.0,
                           map=agreement(world.to_grid(), world, start, 0.1), slam_rms_m=0.01, slam_max_m=0.02,
                           stats=ExplorerStats(frontier_failures=3),
                           given_up=[{"x_m": 1.0, "y_m": 0.5, "span_m": 0.45, "reason": "no path: blocked",
                                      "unexplored_m2": 0.3}])
    assert "given up          1.00, 0.50 m, 0.45 m wide (0.30 m2 of floor left unknown around it): no path: blocked" \
        in result.text().splitlines()
    summary = json.loads(json.dumps(result.summary()))
    assert summary["result"] == "incomplete" and summary["given_up"][0]["reason"] == "no path: blocked"
