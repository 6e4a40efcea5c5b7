"""`mbot scenario`: the simulated robot driven headlessly (physics, lidar, firmware, motion controller on the
simulated bus), faster than real time and deterministic for a seed, recorded to an LCM log."""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from mbot.cli import output_file, positive_float, positive_int
from mbot.errors import UserError
from mbot.robot.firmware.controllers import CONTROLLER_NAMES, DEFAULT_CONTROLLER
from mbot.geometry import Pose
from mbot.stack.headless import HeadlessParams, HeadlessRobot
from mbot.maps.mapfile import write_map
from mbot.motion.follower import MODES, MotionParams
from mbot.motion.node import MotionNodeParams
from mbot.robot.sim.cli import load_world, parse_pose
from mbot.robot.sim.world import World
from mbot.robot.sim.worlds import GENERATORS, WALL_M

DRIVES = ("stationary", "square", "circuit", "waypoints")


def centred_world(world: World, start: Pose, size_m: float = 10.0) -> tuple[World, Pose]:
    """The world shifted so `start` sits at (0, 0) (odometry's origin, so odometry and TRUE_POSE share a
    frame at the start), on a square grid `size_m` across centred there (the course's 10 m x 10 m maps)."""
    c = world.meters_per_cell
    n = round(size_m / c)
    # whole-cell offset of the old grid inside the new one, the new origin putting `start` at (0, 0)
    shift_i = round((world.origin_x_m - start.x + size_m / 2) / c)
    shift_j = round((world.origin_y_m - start.y + size_m / 2) / c)
    origin_x = world.origin_x_m - start.x - shift_i * c
    origin_y = world.origin_y_m - start.y - shift_j * c
    walls = np.zeros((n, n), np.uint8)
    h, w = world.walls.shape
    if not (0 <= shift_i and shift_i + w <= n and 0 <= shift_j and shift_j + h <= n):
        raise ValueError(f"a {world.size_m[0]:.1f} x {world.size_m[1]:.1f} m world does not fit {size_m} m around "
                         f"its start")
    walls[shift_j:shift_j + h, shift_i:shift_i + w] = world.walls
    patches = tuple(replace(p, x_min_m=p.x_min_m - start.x, x_max_m=p.x_max_m - start.x,
                            y_min_m=p.y_min_m - start.y, y_max_m=p.y_max_m - start.y) for p in world.patches)
    return World(walls, origin_x, origin_y, c, patches, world.base_surface), Pose(0.0, 0.0, start.theta)


def square_path(side_m: float = 1.0, loops: int = 1) -> list[Pose]:
    """A counter-clockwise square from the origin heading +x, `loops` times round, each pose's theta
    toward the next and the last pose facing +x again."""
    corners = [(side_m, 0.0), (side_m, side_m), (0.0, side_m), (0.0, 0.0)]
    poses = [Pose(0.0, 0.0, 0.0)]
    for _ in range(loops):
        for k, (x, y) in enumerate(corners):
            poses.append(Pose(x, y, math.pi / 2 * (k + 1)))
    return [Pose(p.x, p.y, math.remainder(p.theta, 2 * math.pi)) for p in poses[:-1]] + [Pose(0.0, 0.0, 0.0)]


def circuit_world() -> tuple[World, Pose]:
    """A 5.2 x 4.4 m room with two boxes inside the circuit and five outside it; the robot starts at the
    middle of the circuit's bottom side, at (0, 0) facing +x."""
    c = 0.05
    x0, y0, width, height = -2.6, -1.0, 5.2, 4.4
    walls = np.zeros((round(height / c), round(width / c)), np.uint8)

    def fill(xa, ya, xb, yb):
        walls[round((ya - y0) / c):round((yb - y0) / c), round((xa - x0) / c):round((xb - x0) / c)] = 1

    t = WALL_M
    fill(x0, y0, x0 + width, y0 + t)
    fill(x0, y0 + height - t, x0 + width, y0 + height)
    fill(x0, y0, x0 + t, y0 + height)
    fill(x0 + width - t, y0, x0 + width, y0 + height)
    inside = ((-0.8, 0.9, -0.2, 1.5), (0.35, 0.6, 0.9, 1.1))
    outside = ((1.95, -0.8, 2.35, -0.35), (-2.35, 2.8, -1.9, 3.2), (0.2, 2.95, 0.7, 3.3), (-2.35, -0.75, -2.0, -0.3),
               (1.95, 1.4, 2.35, 1.85))
    for box in inside + outside:
        fill(*box)
    world, start = centred_world(World(walls, x0, y0, c), Pose(0.0, 0.0, 0.0))
    return world, start


def circuit_path(loops: int = 1, half_width_m: float = 1.5, height_m: float = 2.4, cut_m: float = 0.4) -> list[Pose]:
    """The circuit of `circuit_world`: a rectangle with its corners cut at 45 degrees (gentle enough to be
    driven without stopping), counter-clockwise from the origin, `loops` times round."""
    a, h, k = half_width_m, height_m, cut_m
    ring = [(a - k, 0.0), (a, k), (a, h - k), (a - k, h), (-a + k, h), (-a, h - k), (-a, k), (-a + k, 0.0), (0.0, 0.0)]
    points = [(0.0, 0.0)] + ring * loops
    return _poses_along(points, final_theta=0.0)


def _poses_along(points: Sequence[tuple[float, float]], final_theta: float) -> list[Pose]:
    poses = []
    for (x, y), (nx, ny) in zip(points[:-1], points[1:]):
        poses.append(Pose(x, y, math.atan2(ny - y, nx - x)))
    return poses + [Pose(points[-1][0], points[-1][1], final_theta)]


def parse_waypoints(text: str) -> list[tuple[float, float]]:
    """argparse type: 'x,y;x,y;...' in metres."""
    try:
        points = [tuple(float(v) for v in item.split(",")) for item in text.split(";") if item.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not x,y;x,y;...") from None
    if not points or any(len(p) != 2 or not all(math.isfinite(v) for v in p) for p in points):
        raise argparse.ArgumentTypeError(f"'{text}' is not x,y;x,y;... with finite numbers")
    return points  # type: ignore[return-value]


@dataclass
class ScenarioResult:
    sim_s: float
    wall_s: float
    reached: bool | None        # None when nothing was driven
    true_pose: Pose
    odometry_pose: Pose
    collisions: int

    @property
    def speedup(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else math.inf


def run_scenario(robot: HeadlessRobot, path: Sequence[Pose] | None, duration_s: float,
                 settle_s: float = 1.0) -> ScenarioResult:
    """Stand `settle_s`, then follow `path` until reached (or `duration_s` in all), else stand `duration_s`."""
    start_us = robot.runner.now_us()
    wall = time.perf_counter()
    robot.run_for(settle_s)
    reached = None
    if path is not None:
        robot.send_path(path)
        reached = robot.run_until_reached(max(0.0, duration_s - settle_s))
        robot.run_for(settle_s)
    else:
        robot.run_for(max(0.0, duration_s - settle_s))
    wall = time.perf_counter() - wall
    return ScenarioResult((robot.runner.now_us() - start_us) / 1e6, wall, reached, robot.true_pose,
                          robot.odometry_pose, robot.robot.collisions)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--drive", choices=DRIVES, default="square",
                        help="stationary; square (1 m, --loops); circuit (the obstacle room's loop, its own world); "
                             "waypoints (--waypoints)")
    parser.add_argument("--world", choices=sorted(GENERATORS), default="convex", help="built-in world (default convex)")
    parser.add_argument("--map", help="world from a .map or ROS map_server .yaml file instead")
    parser.add_argument("--start", type=parse_pose, help="start pose x,y,theta in the world (default: the world's)")
    parser.add_argument("--seed", type=int, default=0, help="world, robot and sensor noise seed (default 0)")
    parser.add_argument("--loops", type=positive_int, default=1, help="times round the square or circuit")
    parser.add_argument("--side", type=positive_float, default=1.0, help="square side in m (default 1)")
    parser.add_argument("--waypoints", type=parse_waypoints, help="x,y;x,y;... in the odometry frame")
    parser.add_argument("--duration", type=positive_float, default=120.0,
                        help="simulated seconds at most (stationary: exactly; default 120)")
    parser.add_argument("--controller", choices=CONTROLLER_NAMES, default=DEFAULT_CONTROLLER, help="wheel controller")
    parser.add_argument("--mode", choices=MODES, default="smooth", help="motion controller mode")
    parser.add_argument("--preset", choices=("slow", "fast"), default="slow", help="seed Table X column")
    parser.add_argument("--no-lidar", action="store_true", help="leave the lidar out (faster)")
    parser.add_argument("--log", type=output_file(), help="record every message to this LCM log")
    parser.add_argument("--save-map", type=output_file(),
                        help="write the world (as driven, start at the origin) to this .map file")


def run(args: argparse.Namespace) -> int:
    if args.drive == "circuit":
        world, start = circuit_world()
    else:
        world, start = load_world(args.world, args.map, args.seed, args.start)
    if args.drive == "waypoints" and not args.waypoints:
        raise UserError("--drive waypoints needs --waypoints x,y;x,y;...")
    follower = MotionParams.fast(mode=args.mode) if args.preset == "fast" else MotionParams(mode=args.mode)
    params = HeadlessParams(seed=args.seed, controller=args.controller, motion=MotionNodeParams(follower=follower),
                            lidar=None if args.no_lidar else HeadlessParams().lidar)
    path = {"stationary": lambda: None,
            "square": lambda: square_path(args.side, args.loops),
            "circuit": lambda: circuit_path(args.loops),
            "waypoints": lambda: _poses_along([(0.0, 0.0), *args.waypoints], final_theta=0.0)}[args.drive]()
    if args.save_map:
        write_map(world.to_grid(), args.save_map)
    with HeadlessRobot(world, start, params, record=args.log) as robot:
        result = run_scenario(robot, path, args.duration)
    t, o = result.true_pose, result.odometry_pose
    print(f"simulated {result.sim_s:.1f} s in {result.wall_s:.2f} s ({result.speedup:.0f}x real time)")
    if result.reached is not None:
        print("goal reached" if result.reached else "goal NOT reached before --duration")
    print(f"true pose ({t.x:.3f}, {t.y:.3f}, {t.theta:.3f}); odometry ({o.x:.3f}, {o.y:.3f}, {o.theta:.3f}); "
          f"collisions {result.collisions}")
    if args.log:
        print(f"wrote {args.log} ({Path(args.log).stat().st_size / 1e6:.1f} MB)")
    return 0 if result.reached is not False else 1


def open_hall(length_m: float = 12.0, width_m: float = 4.0) -> tuple[World, Pose]:
    """An empty walled hall for straight-line experiments; the robot starts 1 m from its west wall, facing
    east along its middle, at (0, 0)."""
    c = 0.05
    walls = np.zeros((round(width_m / c), round(length_m / c)), np.uint8)
    t = round(WALL_M / c)
    walls[:t, :] = walls[-t:, :] = walls[:, :t] = walls[:, -t:] = 1
    return World(walls, -1.0, -width_m / 2, c), Pose(0.0, 0.0, 0.0)
