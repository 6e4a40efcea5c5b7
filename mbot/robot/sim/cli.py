"""`mbot sim`: the simulated MBot as its own process: physics and world, its board and its RPLidar on
pseudo-terminals (attach `mbot firmware --port` and `mbot lidar --port`), ground truth on TRUE_POSE."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from mbot.cli import add_lcm_arguments, positive_float
from mbot.errors import UserError
from mbot.robot.firmware.board_server import BoardServerNode
from mbot.geometry import Pose
from mbot.robot.ptyport import PtyPort
from mbot.robot.params import RobotParams
from mbot.runtime import LiveRunner
from mbot.robot.sim.board import SimBoard
from mbot.robot.sim.nodes import SimRobotNode
from mbot.robot.sim.lidar import LidarParams
from mbot.robot.sim.robot import SimRobot
from mbot.robot.sim.rplidar_device import RplidarDevice, RplidarDeviceNode
from mbot.robot.sim.world import World
from mbot.robot.sim.worlds import GENERATORS, make_world


def central_start(world: World, radius_m: float) -> Pose:
    """The free pose nearest the middle of the world, facing +x (for a .map world that names no start)."""
    free = world.configuration_space(radius_m)
    rows, cols = np.nonzero(free)
    if rows.size == 0:
        raise UserError("the map has no place where the robot fits")
    mid_r, mid_c = (free.shape[0] - 1) / 2, (free.shape[1] - 1) / 2
    k = int(np.argmin((rows - mid_r) ** 2 + (cols - mid_c) ** 2))
    mpc = world.meters_per_cell
    return Pose(float(world.origin_x_m + (cols[k] + 0.5) * mpc), float(world.origin_y_m + (rows[k] + 0.5) * mpc), 0.0)


def parse_pose(text: str) -> Pose:
    """argparse type: 'x,y,theta' in metres and radians."""
    try:
        x, y, theta = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not x,y,theta") from None
    if not all(math.isfinite(v) for v in (x, y, theta)):
        raise argparse.ArgumentTypeError(f"'{text}' has a non-finite number")
    return Pose(x, y, theta)


def load_world(world_name: str, map_file: str | None, seed: int, start: Pose | None) -> tuple[World, Pose]:
    """The world and start pose the options ask for (a .map file wins over a built-in world)."""
    if map_file:
        world = World.from_map_file(map_file)
        pose = start or central_start(world, RobotParams().robot_radius_m)
    else:
        world, default_start = make_world(world_name, seed)
        pose = start or default_start
    world.check_start(pose, RobotParams().robot_radius_m)
    return world, pose


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--world", choices=sorted(GENERATORS), default="convex",
                        help="built-in world (default convex)")
    parser.add_argument("--map", help="world from a .map or ROS map_server .yaml file instead (occupied cells are walls)")
    parser.add_argument("--seed", type=int, default=0, help="world variation and robot variation (default 0)")
    parser.add_argument("--start", type=parse_pose, help="start pose x,y,theta (default: the world's)")
    parser.add_argument("--ports-file", help="also write the two device paths to this JSON file")
    parser.add_argument("--max-range-m", type=positive_float, default=LidarParams.max_range_m, metavar="M",
                        help=f"the simulated lidar's maximum range (default {LidarParams.max_range_m:g})")
    parser.add_argument("--physics-rate-hz", type=positive_float, default=500.0, help="physics steps (default 500)")
    parser.add_argument("--board", choices=("serial", "pico"), default="serial",
                        help="the board on the board pty: serial (docs/SERIAL_PROTOCOL.md, for `mbot firmware "
                             "--port`) or pico (the MBot control board's protocol, for `mbot bridge --port`)")
    parser.add_argument("--board-rate-hz", type=positive_float, default=100.0,
                        help="board samples streamed on its serial port (default 100)")
    add_lcm_arguments(parser)


def run(args: argparse.Namespace) -> int:
    world, start = load_world(args.world, args.map, args.seed, args.start)
    robot = SimRobot(world, start_pose=start, seed=args.seed)
    with PtyPort() as board_port, PtyPort() as lidar_port:
        lidar = RplidarDevice(lidar_port, robot, LidarParams(max_range_m=args.max_range_m), seed=args.seed)
        if args.board == "pico":
            from mbot.stack.headless import true_calibration
            from mbot.robot.sim.pico_board import PicoBoardNode
            board = PicoBoardNode(robot, board_port, true_calibration(robot))   # as calibrated into its memory
        else:
            board = BoardServerNode(SimBoard(robot), board_port, rate_hz=args.board_rate_hz)
        nodes = [SimRobotNode(robot, physics_rate_hz=args.physics_rate_hz), board, RplidarDeviceNode(lidar)]
        ports = {"board": board_port.path, "lidar": lidar_port.path}
        print(f"board: {board_port.path}\nlidar: {lidar_port.path}", flush=True)
        if args.ports_file:
            try:
                Path(args.ports_file).write_text(json.dumps(ports) + "\n")
            except OSError as err:
                raise UserError(f"{args.ports_file}: cannot write ports file: {err.strerror or err}") from None
        LiveRunner(nodes, args.lcm_url, args.channel_prefix).run()
    return 0
