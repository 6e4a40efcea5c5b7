"""Graph SLAM on known ground: scans where finished submaps cover the place make no node (the graph grows with
the ground covered, not the path driven), loop closures still come on new ground after such a stretch, and an
odometry edge over a long way round is as uncertain as the way was long."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from mbot.geometry import Pose, compose, relative_pose
from mbot.robot.sim.world import World
from slam.graph_slam import GraphSlam, GraphSlamParams
from slam.pose_graph import PoseGraph, PoseGraphParams
from slam.slam import GRAPH, SlamParams
from test_graph_slam import CELL_M, drifting_odometry, loop_path, ring_world, scan_at

LAP = 240   # poses in one lap of the ring's corridor (24 m, one every 0.1 m)


def two_rings() -> World:
    """The ring world with a second block east of it: two corridor loops that share the corridor between the
    blocks (x = 3.5 m)."""
    walls = np.zeros((160, 340), np.uint8)   # 17 m x 8 m, origin at (-5, -4)
    walls[:3, :] = walls[-3:, :] = walls[:, :3] = walls[:, -3:] = 1
    walls[50:110, 50:150] = walls[50:110, 190:290] = 1
    for col, row in ((20, 3), (100, 3), (189, 70), (120, 151), (3, 110), (60, 151), (250, 3), (330, 90),
                     (280, 151), (210, 151)):
        walls[row:row + 6, col:col + 8] = 1
    return World(walls, -5.0, -4.0, CELL_M)


def along(corners: list[tuple[float, float]], step_m: float = 0.1) -> list[Pose]:
    """Poses every `step_m` along the polyline through `corners`, each heading along its segment."""
    poses = []
    for (x0, y0), (x1, y1) in zip(corners, corners[1:]):
        length, heading = math.hypot(x1 - x0, y1 - y0), math.atan2(y1 - y0, x1 - x0)
        poses += [Pose(x0 + (x1 - x0) * s / length, y0 + (y1 - y0) * s / length, heading)
                  for s in np.arange(0.0, length, step_m)]
    return poses


def drive(slam: GraphSlam, truth: list[Pose], odometry: list[Pose], world: World | None = None,
          seed: int = 7) -> tuple[list[Pose], list[int], list[int]]:
    """Feed the scans along `truth` (in `world`, the ring by default) with `odometry`; the estimates, the
    node count and the loop closures accepted after each scan."""
    world, rng = world or ring_world(), np.random.default_rng(seed)
    estimates, nodes, closures = [], [], []
    for k, (pose, odo) in enumerate(zip(truth, odometry)):
        estimates.append(slam.update(scan_at(world, pose, 1_000_000 + k * 200_000, rng), replace(odo, utime=0)))
        nodes.append(slam.graph.size)
        closures.append(slam.stats.loop_closures_accepted)
    return estimates, nodes, closures


def test_nodes_stop_growing_on_a_repeated_loop_of_a_known_place():
    truth = loop_path(laps=3.0)
    odometry = drifting_odometry(truth, 0.03, 1.02)
    slam = GraphSlam(SlamParams(method=GRAPH), truth[0])
    estimates, nodes, _ = drive(slam, truth, odometry)
    after_first, after_second, after_third = nodes[LAP - 1], nodes[2 * LAP - 1], nodes[-1]
    assert after_first > 0.9 * LAP                    # new ground: a node every 0.1 m
    assert after_second < after_first + 0.25 * LAP    # the first lap's end closes the loop, then all is known
    assert after_third - after_second <= 3            # the third lap adds (next to) nothing
    assert slam.stats.scans_localized > LAP and len(slam.finished) + len(slam.active) == slam.stats.submaps
    assert slam.stats.loop_closures_accepted >= 1
    # and it stays localized on the map of the first lap all along
    assert max(t.distance_to(e) for t, e in zip(truth[LAP:], estimates[LAP:])) < 0.05
    assert max(abs(math.remainder(t.theta - e.theta, math.tau)) for t, e in zip(truth[LAP:], estimates[LAP:])) < 0.02


def test_new_ground_after_a_known_stretch_still_closes_loops():
    """Twice round the west loop (the second time on known ground), then round the east loop, new ground, and
    back down the shared corridor: closures there pull the new loop onto the map."""
    west = [(-3.5, -2.5), (3.5, -2.5), (3.5, 2.5), (-3.5, 2.5), (-3.5, -2.5)]
    east = [(3.5, -2.5), (10.5, -2.5), (10.5, 2.5), (3.5, 2.5), (3.5, -2.5), (6.0, -2.5)]
    truth = along(west + west[1:] + east)
    first, second = len(along(west)), len(along(west + west[1:-1]))
    odometry = drifting_odometry(truth, 0.03, 1.02)
    slam = GraphSlam(SlamParams(method=GRAPH), truth[0])
    estimates, nodes, closures = drive(slam, truth, odometry, two_rings())
    assert nodes[second] - nodes[first] < 0.25 * (second - first)         # the second west loop: known
    assert nodes[-1] - nodes[second] > 0.8 * len(along(east[:4]))         # the east loop: new
    assert slam.stats.scans_localized > 0.5 * (second - first)
    odometry_error = max(t.distance_to(compose(truth[0], relative_pose(odometry[0], o)))
                         for t, o in zip(truth, odometry))
    assert odometry_error > 1.0
    assert closures[-1] > closures[second]                                # found on the way back ...
    assert max(t.distance_to(e) for t, e in zip(truth[-20:], estimates[-20:])) < 0.05   # ... and pulling


def test_without_cover_every_lap_adds_its_nodes():
    truth = loop_path(laps=2.0)
    odometry = drifting_odometry(truth, 0.03, 1.02)
    params = SlamParams(method=GRAPH, graph=replace(GraphSlamParams(), cover_m=0.0))
    slam = GraphSlam(params, truth[0])
    _, nodes, _ = drive(slam, truth, odometry)
    assert nodes[-1] - nodes[LAP - 1] > 0.9 * LAP and slam.stats.scans_localized == 0


def test_an_odometry_edge_is_as_uncertain_as_the_way_driven():
    p = PoseGraphParams()
    graph = PoseGraph(p)
    graph.add_odometry(0, 1, (0.1, 0.0, 0.05))
    graph.add_odometry(1, 2, (0.1, 0.0, 0.05), path_m=6.0, turned_rad=3.0)
    short, long = graph.edges
    assert short.sigmas == (p.odometry_sigma_m + 0.1 * p.odometry_sigma_per_m,) * 2 + (
        p.odometry_sigma_rad + 0.05 * p.odometry_sigma_per_rad,)
    assert long.sigmas == (p.odometry_sigma_m + 6.0 * p.odometry_sigma_per_m,) * 2 + (
        p.odometry_sigma_rad + 3.0 * p.odometry_sigma_per_rad,)
