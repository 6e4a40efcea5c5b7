"""Graph SLAM in the stack: the map it publishes goes with the pose it publishes after a loop closure, a
mission explores the default maze with it, and `--method` reaches the runners that start SLAM."""

from __future__ import annotations

import argparse
import math
from dataclasses import replace

import numpy as np

from lcmtypes import lidar_t, occupancy_grid_t, odometry_t, pose_xyt_t
from mbot import channels
from mbot.stack import launch
from mbot.messages import grid_from_msg, pose_from_msg, pose_to_msg, scan_from_msg, scan_to_msg
from mbot.runtime import Node, SimRunner, Subscription
from mbot.robot.sim.cli import load_world
from explore import mission
from slam.graph_slam import GraphSlamParams
from slam.slam import GRAPH, SlamParams
from slam.node import SlamNode, SlamNodeParams
from test_graph_slam import drifting_odometry, loop_path, ring_world, scan_at

T0 = 1_000_000


class Watcher(Node):
    """Keeps, for every SLAM_POSE, the latest SLAM_MAP and LIDAR heard before it."""

    name = "watcher"

    def __init__(self) -> None:
        super().__init__()
        self.map = self.scan = None
        self.seen: list[tuple] = []      # (pose, map, scan)

    def subscriptions(self):
        return [Subscription(channels.SLAM_MAP, occupancy_grid_t, self.on_map),
                Subscription(channels.LIDAR, lidar_t, self.on_scan),
                Subscription(channels.SLAM_POSE, pose_xyt_t, self.on_pose)]

    def on_map(self, msg) -> None:
        self.map = grid_from_msg(msg)

    def on_scan(self, msg) -> None:
        self.scan = scan_from_msg(msg)

    def on_pose(self, msg) -> None:
        self.seen.append((pose_from_msg(msg), self.map, self.scan))


def fit(grid, pose, scan) -> float:
    """Share of the scan's returns, seen from `pose`, within a cell of an occupied cell of `grid`."""
    ok = scan.ranges_m > 0
    angles = pose.theta - scan.thetas_rad[ok]           # thetas clockwise (SPEC)
    x = pose.x + scan.ranges_m[ok] * np.cos(angles)
    y = pose.y + scan.ranges_m[ok] * np.sin(angles)
    occupied = grid.occupied()
    near = np.zeros_like(occupied)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            near |= np.roll(np.roll(occupied, di, 0), dj, 1)
    cols = np.floor((x - grid.origin_x_m) / grid.meters_per_cell).astype(int)
    rows = np.floor((y - grid.origin_y_m) / grid.meters_per_cell).astype(int)
    inside = (cols >= 0) & (rows >= 0) & (cols < grid.width) & (rows < grid.height)
    return float(near[rows[inside], cols[inside]].sum() / max(len(x), 1))


def test_after_a_loop_closure_the_published_map_goes_with_the_published_pose():
    world, truth = ring_world(), loop_path()
    odometry = drifting_odometry(truth, 0.01, 1.02)
    # no tracking (every match refused): the pose drifts with the odometry until loop closures correct it by
    # decimetres at once, and the map with it
    untracked = replace(GraphSlamParams(), tracking_min_score=1.01)
    node = SlamNode(SlamNodeParams(slam=SlamParams(method=GRAPH, graph=untracked), start_pose=truth[0]))
    watcher = Watcher()
    sim = SimRunner([node, watcher], start_utime=T0 - 1000)
    rng = np.random.default_rng(7)
    for k, (pose, odo) in enumerate(zip(truth, odometry)):
        utime = T0 + k * 200_000
        sim.run_until_us(utime)
        sim.publish(channels.ODOMETRY, pose_to_msg(odo, odometry_t, utime))
        sim.publish(channels.LIDAR, scan_to_msg(scan_at(world, pose, utime, rng)))
    sim.run_for(0.0)
    sim.close()
    assert node.slam.stats.map_rebuilds >= 1     # closures moved the map
    fits = [fit(grid, pose, scan) for pose, grid, scan in watcher.seen if grid is not None]
    # with the map of before a closure and the pose of after it, as little as 62 % of a scan fit, here 87 %
    assert len(fits) > 250 and min(fits) > 0.75
    last = watcher.seen[-1][0]
    assert math.hypot(last.x - truth[-1].x, last.y - truth[-1].y) < 0.1


def test_a_mission_with_graph_slam_explores_the_default_maze_without_false_closures():
    # maze corridors lie 0.6 m apart: with a loop-closure window wider than that, two old submaps one corridor
    # over agreed on a false closure, SLAM ended 0.6 m off and the mission stopped with half the maze unknown
    world, start = load_world(mission.WORLD_NAMES[mission.DEFAULT_WORLD], None, mission.DEFAULT_SEED, None)
    result = mission.run_mission(world, start, mission.MissionParams(seed=mission.DEFAULT_SEED, method=GRAPH))
    assert result.result == "completed" and result.collisions == 0
    # back on known ground its scans are matched on the finished submaps there and make no node (180 nodes,
    # 442 when every 0.1 m made one); the maze's stretches of new ground are short, so closures, which only
    # new nodes look for, are few or none
    assert result.map.explored_fraction > 0.99 and result.slam_counts["graph_nodes"] < 300
    assert result.slam_max_m < 0.15


def test_mission_and_launch_take_the_method_with_slam_s_default():
    parser = argparse.ArgumentParser()
    mission.add_arguments(parser)
    assert parser.parse_args([]).method == SlamParams.method == mission.MissionParams.method
    assert parser.parse_args(["--method", "graph"]).method == GRAPH
    parser = argparse.ArgumentParser()
    launch.add_arguments(parser)
    args = parser.parse_args(["--profile", "robot", "--method", "graph"])
    slam = next(spec for spec in launch.plan(args, None) if spec.name == "slam")
    assert slam.command[0] == "slam" and slam.command[-2:] == ("--method", "graph")
