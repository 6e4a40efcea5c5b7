"""The stack's processes described once (`mbot.stack`): every command line it builds parses with its command's
real parser, the in-process nodes get the parameters the command would run, and every runner of the stack
(launch, fault-drill, mission, soak, the localization trial, the headless robot) takes its processes from it."""

from __future__ import annotations

import argparse
import itertools
from dataclasses import replace

import pytest

from explore import cli as explore_cli
from explore.localization_trial import TrialParams, run_trial
from explore.mission import MissionParams, run_mission
from explore.soak import run_soak
from mbot.stack import launch
from mbot.cli import COMMANDS, command_parser
from mbot.stack.headless import HeadlessParams, HeadlessRobot
from mbot.maps.mapfile import write_map
from mbot.robot.sim.worlds import make_world, maze
from mbot.stack.nodes import exploration_params, planner_params, slam_node_params
from mbot.stack.processes import (BOARDS, PARTS, PROFILE_INPUTS, ExploreOptions, LcmOptions, PlannerOptions,
                                  Process, SlamOptions, StackOptions, WorldOptions, launch_process, live_stack,
                                  simulator, slam_process, unmet_needs)
from mbot.tools import fault_drill
from planner import cli as planner_cli
from slam import cli as slam_cli

LCM = LcmOptions("udpm://239.255.76.67:7667?ttl=0", "ROBOT2_")
PORTS = {"board": "/dev/pts/7", "lidar": "/dev/pts/8"}


def parse(process: Process, lcm: LcmOptions = LCM) -> argparse.Namespace:
    """The process's arguments as its command parses them (argparse exits, failing the test, on a wrong one)."""
    argv = process.argv(lcm)
    assert argv[1:4] == ["-m", "mbot.cli", process.command[0]]
    return command_parser(process.command[0]).parse_args(argv[4:])


def stacks(tmp_path):
    """A stack of every profile, board, localization choice and lidar range (the sim profile has no BeagleBone)."""
    map_file = str(tmp_path / "world.map")
    for profile, board, localize_on, range_m in itertools.product(PROFILE_INPUTS, BOARDS, (None, map_file),
                                                                  (None, 8.0)):
        if not (profile == "sim" and board == "beaglebone"):
            world = WorldOptions("maze", 3) if profile == "sim" else None
            yield StackOptions(world, profile=profile, board=board, localize_on=localize_on,
                               max_range_m=range_m, calibration="c.json" if board != "serial" else None)


def test_every_described_process_is_a_command_of_mbot_and_every_need_can_be_given():
    assert {part.command for part in PARTS.values()} <= set(COMMANDS)
    given = {g for part in PARTS.values() for g in part.gives} | {i for ins in PROFILE_INPUTS.values() for i in ins}
    assert {n for part in PARTS.values() for n in part.needs} <= given


def test_every_command_line_of_every_stack_parses_with_its_commands_parser(tmp_path):
    for options in stacks(tmp_path):
        processes = live_stack(options, PORTS if options.profile == "sim" else None)
        if options.profile == "sim":
            processes.insert(0, simulator(options, str(tmp_path / "ports.json")))
        assert tuple(p.name for p in processes) == options.names()
        for process in processes:
            assert process.command[0] == PARTS[process.name].command
            args = parse(process)
            assert (args.lcm_url, args.channel_prefix) == (LCM.url, LCM.channel_prefix)
        slam = parse(next(p for p in processes if p.name == "slam"))
        assert (slam.map, slam.global_start) == (options.localize_on, bool(options.localize_on))
        if options.max_range_m:
            assert slam.max_range_m == options.max_range_m


def test_the_board_process_and_its_port_follow_the_profile_and_the_board(tmp_path):
    robot = {p.name: parse(p) for p in live_stack(StackOptions(profile="robot", board="pico",
                                                               lidar_port="/dev/ttyUSB3"), None)}
    assert robot["bridge"].port == "/dev/ttyACM0" and robot["lidar"].port == "/dev/ttyUSB3"
    sim = {p.name: parse(p) for p in live_stack(StackOptions(WorldOptions("maze", 3)), PORTS)}
    assert sim["firmware"].port == PORTS["board"] and sim["lidar"].port == PORTS["lidar"]
    simulated = parse(simulator(StackOptions(WorldOptions("boxes", 5, map="w.map"), board="pico"), "p.json"))
    assert (simulated.map, simulated.seed, simulated.board, simulated.ports_file) == ("w.map", 5, "pico", "p.json")


def test_a_renamed_flag_fails_to_parse():
    with pytest.raises(SystemExit):
        parse(Process("slam", ("slam", "--particle-count", "300")))


def test_slam_on_the_simulated_bus_runs_what_its_command_line_runs(tmp_path):
    world, _ = make_world("boxes", 0)
    write_map(world.to_grid(), tmp_path / "world.map")
    for options in (SlamOptions(), SlamOptions(method="graph", particles=300, max_range_m=8.0, seed=4),
                    SlamOptions(localize_on=str(tmp_path / "world.map"), global_start=True, particles=200),
                    SlamOptions(autosave=str(tmp_path / "save" / "slam"), autosave_period_s=2.0)):
        node = slam_cli.node_from_args(parse(slam_process(options)))
        assert node.params == slam_node_params(options), options


def test_the_planner_and_exploration_on_the_simulated_bus_run_what_their_command_lines_run():
    for options in (PlannerOptions(), PlannerOptions(robot_radius_m=0.14)):
        process = Process("planner", ("planner", *options.args()))
        assert planner_cli.params_from_args(parse(process)) == planner_params(options)
    for options in (ExploreOptions(), ExploreOptions(strategy="gain")):
        process = Process("explore", ("explore", *options.args()))
        assert explore_cli.params_from_args(parse(process)) == exploration_params(options)


def test_launch_takes_its_plan_from_the_description_and_its_command_line_round_trips(tmp_path):
    parser = command_parser("launch")
    for options in stacks(tmp_path):
        options = replace(options, left_out=frozenset({"botgui"}))
        args = parser.parse_args(list(launch_process(options).command[1:]))
        assert launch.options_from_args(args) == options
        ports = PORTS if options.profile == "sim" else None
        assert launch.plan(args, ports) == live_stack(options, ports)
        assert not unmet_needs(options.names(), options.inputs())
    graph = StackOptions(WorldOptions("maze", 3), slam=SlamOptions(method="graph"))   # SLAM's method passes on
    assert launch.options_from_args(parser.parse_args(list(launch_process(graph).command[1:]))) == graph
    assert "graph" in next(p for p in launch.plan(parser.parse_args(list(launch_process(graph).command[1:])), PORTS)
                           if p.name == "slam").command
    with pytest.raises(ValueError, match="no options of SLAM but its method"):
        launch_process(StackOptions(WorldOptions("maze", 3), slam=SlamOptions(particles=100)))


def test_the_fault_drill_launches_every_process_it_may_pause_and_runs_slam_itself():
    launched = StackOptions(fault_drill.DEFAULT_WORLD, left_out=fault_drill.LAUNCH_LEAVES_OUT)
    assert fault_drill.PAUSABLE == launched.names() == ("sim", "firmware", "lidar", "motion", "explore")
    args = command_parser("launch").parse_args(list(launch_process(launched).command[1:]))
    assert launch.options_from_args(args).names() == fault_drill.PAUSABLE
    assert unmet_needs(launched.names(), launched.inputs()) == {"explore": ("pose", "map")}
    assert not unmet_needs((*launched.names(), "slam"), launched.inputs())


def test_launch_without_a_process_warns_in_one_line_of_the_needs_left_unmet():
    parser = command_parser("launch")
    warning = launch.unmet_warning(launch.options_from_args(parser.parse_args(["--without", "slam", "--no-gui"])))
    assert warning == "without botgui, slam: planner needs pose, map; explore needs pose, map, which nothing " \
                      "started gives"
    assert launch.unmet_warning(launch.options_from_args(parser.parse_args(["--without", "botgui"]))) is None
    external = parser.parse_args(["--profile", "external", "--without", "motion"])
    assert launch.unmet_warning(launch.options_from_args(external)) == \
        "without motion: explore needs path following, which nothing started gives"


def test_the_headless_robot_names_its_processes_and_checks_what_they_need():
    world, start = maze(1, rows=2, cols=3)
    with HeadlessRobot(world, start) as robot:
        assert tuple(robot.processes) == ("sim", "firmware", "lidar", "motion")
        robot.check_needs()
        with pytest.raises(ValueError, match="no process of the stack"):
            robot.add_process("patrol", robot.motion)
    with HeadlessRobot(world, start, HeadlessParams(lidar=None, motion=None)) as robot:
        assert tuple(robot.processes) == ("sim", "firmware")
        robot.add_process("explore", explore_cli.ExplorationNode())
        with pytest.raises(ValueError, match="explore needs pose, map, path following"):
            robot.check_needs()


def test_the_runners_on_the_simulated_bus_run_described_processes():
    world, start = maze(1, rows=2, cols=3)
    robot = ("sim", "firmware", "lidar", "motion")
    mission = run_mission(world, start, MissionParams(particles=50, max_sim_s=1.0))
    assert mission.processes == (*robot, "slam", "explore")
    soak = run_soak(world, start, sim_s=1.0, sample_every_s=1.0, particles=50, trace=False)
    assert soak.processes == (*robot, "slam", "explore", "planner")
    trial = run_trial(TrialParams(duration_s=1.0))
    assert trial.processes == (*robot, "slam", "localize")
    for names in (mission.processes, soak.processes, trial.processes):
        assert not unmet_needs(names, ("world",))


def test_the_fault_drills_command_line_for_its_network_namespace_round_trips(tmp_path):
    parser = command_parser("fault-drill")
    args = parser.parse_args(["--map", "w.map", "--pause", "lidar:5:3", "--pause", "firmware:9:2", "--packet-loss",
                              "0.1", "--stop-after-resume", "4", "--json", str(tmp_path / "r.json"),
                              *LCM.args()])
    assert parser.parse_args(fault_drill._argv(args)) == args
