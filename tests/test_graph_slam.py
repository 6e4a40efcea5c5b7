"""Graph SLAM: the matcher recovers offsets, loop closures correct drift, false closures are rejected, the map
follows the corrected poses; on a small simulated world with a loop and on the bundled obstacle log."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mbot.geometry import Pose, compose, relative_pose
from mbot.scan import LidarScan
from mbot.slam_status import MAPPING, SlamStatus
from mbot.robot.sim.world import World
from slam.beams import prepare_beams
from slam.graph_slam import GraphSlam, GraphSlamParams
from slam.loop_closure import Closure
from slam.mapping import Mapper, MappingParams
from slam.node import SlamNode, SlamNodeParams
from slam.pose_graph import PoseGraph, PoseGraphParams
from slam.replay import replay
from slam.scan_matcher import MatcherParams, match, scan_points
from slam.slam import FULL, GRAPH, SlamParams, make_slam
from slam.submap import Submap

CELL_M = 0.05
LOGS = Path(__file__).resolve().parents[1] / "logs"


def ring_world() -> World:
    """A 9 m x 7 m room around a 5 m x 3 m block: a corridor ~2 m wide all round, with a few boxes in it."""
    walls = np.zeros((160, 200), np.uint8)   # 10 m x 8 m, origin at (-5, -4)
    walls[:3, :] = walls[-3:, :] = walls[:, :3] = walls[:, -3:] = 1
    walls[50:110, 50:150] = 1                # the block
    for col, row in ((20, 3), (100, 3), (189, 70), (120, 151), (3, 110), (60, 151)):
        walls[row:row + 6, col:col + 8] = 1  # boxes on the outer wall: no stretch of corridor looks like another
    return World(walls, -5.0, -4.0, CELL_M)


def loop_path(step_m: float = 0.1, laps: float = 1.25) -> list[Pose]:
    """Poses every `step_m` round the corridor's centre line (a 7 m x 5 m rectangle), counter-clockwise."""
    corners = [(-3.5, -2.5), (3.5, -2.5), (3.5, 2.5), (-3.5, 2.5)]
    poses = []
    total = 2 * (7 + 5) * laps
    s = 0.0
    while s < total:
        d = s % 24.0
        for k in range(4):
            (x0, y0), (x1, y1) = corners[k], corners[(k + 1) % 4]
            length = math.hypot(x1 - x0, y1 - y0)
            if d <= length:
                f = d / length
                poses.append(Pose(x0 + f * (x1 - x0), y0 + f * (y1 - y0), math.atan2(y1 - y0, x1 - x0)))
                break
            d -= length
        s += step_m
    return poses


def drifting_odometry(truth: list[Pose], heading_drift_per_m: float, scale: float) -> list[Pose]:
    """Odometry integrating the true motion with a scale error and a heading bias per metre driven."""
    odometry = [Pose(0.0, 0.0, 0.0)]
    for a, b in zip(truth, truth[1:]):
        dx, dy, dtheta = relative_pose(a, b)
        distance = math.hypot(dx, dy)
        odometry.append(compose(odometry[-1], (dx * scale, dy * scale, dtheta + heading_drift_per_m * distance)))
    return odometry


def scan_at(world: World, pose: Pose, utime: int, rng: np.random.Generator, beams: int = 360) -> LidarScan:
    """A scan from `pose`: clockwise angles (SPEC), 1 cm range noise, no return beyond 12 m."""
    thetas = np.linspace(0.0, 2 * math.pi, beams, endpoint=False)
    ranges = world.raycast(np.full(beams, pose.x), np.full(beams, pose.y), pose.theta - thetas, 12.0)
    ranges = np.where(np.isfinite(ranges), ranges + rng.normal(0.0, 0.01, beams), 0.0)
    return LidarScan(utime, ranges.astype(np.float32), thetas.astype(np.float32), np.full(beams, utime, np.int64),
                     np.zeros(beams, np.float32))


def run_loop(params: SlamParams, drift: float = 0.03, scale: float = 1.02):
    world, truth = ring_world(), loop_path()
    odometry = drifting_odometry(truth, drift, scale)
    slam = GraphSlam(params, truth[0])
    rng = np.random.default_rng(7)
    estimates = [slam.update(scan_at(world, pose, 1_000_000 + k * 200_000, rng), replace(odo, utime=0))
                 for k, (pose, odo) in enumerate(zip(truth, odometry))]
    return world, truth, odometry, slam, estimates


def final_error(truth: list[Pose], estimates: list[Pose]) -> float:
    return max(truth[k].distance_to(estimates[k]) for k in range(len(truth) - 20, len(truth)))


GRAPH_PARAMS = SlamParams(method=GRAPH)


def test_matcher_recovers_a_known_offset():
    world = ring_world()
    rng = np.random.default_rng(0)
    seen_from = Pose(-3.0, -2.5, 0.2)
    beams = prepare_beams(scan_at(world, seen_from, 1, rng), None, seen_from, None, 0.15, 12.0)
    submap = Submap(0, MappingParams(), 0.3, 0.05, 10.0)
    submap.insert(0, beams, seen_from, seen_from)
    again = prepare_beams(scan_at(world, seen_from, 2, rng), None, seen_from, None, 0.15, 12.0)
    points = scan_points(again.ends[again.hits], 200)
    free = MatcherParams(prior_weight_per_m2=0.0, prior_weight_per_rad2=0.0, search_penalty_per_m2=0.0,
                         search_penalty_per_rad2=0.0)
    # across the whole window without a pull toward the guess; near the guess with the tracking's pull
    for offset, params in (((0.3, -0.2, 0.15), free), ((-0.45, 0.4, -0.28), free), ((0.02, 0.01, 0.0), free),
                           ((0.1, -0.08, 0.05), MatcherParams())):
        guess = Pose(offset[0], offset[1], offset[2])
        result = match(submap.match_grid(), points, guess, params)
        assert result is not None
        assert math.hypot(result.pose.x, result.pose.y) < 0.01 and abs(result.pose.theta) < 0.005, offset
        assert result.score > 0.8 and result.inliers > 0.95


def test_loop_closure_corrects_drift_and_the_map_follows():
    world, truth, odometry, slam, estimates = run_loop(GRAPH_PARAMS)
    _, _, _, open_loop, open_estimates = run_loop(replace(GRAPH_PARAMS, graph=replace(
        GraphSlamParams(), loop_submaps_per_node=0)))
    s = slam.stats
    assert s.loop_closures_found >= 1 and s.loop_closures_accepted >= 1 and s.optimizations >= 1
    assert open_loop.stats.loop_closures_found == 0
    odometry_error = max(t.distance_to(compose(truth[0], relative_pose(odometry[0], o)))
                         for t, o in zip(truth, odometry))
    closed, without = final_error(truth, estimates), final_error(truth, open_estimates)
    assert closed < without and closed < 0.05 and odometry_error > 0.5
    # the published map follows the corrected nodes: it is the map of their scans at their map poses, each
    # within the map's tolerance of the graph's
    grid = slam.grid
    assert s.map_rebuilds >= 1
    rebuilt = Mapper(MappingParams(), type(grid).unknown(grid.width, grid.height, grid.meters_per_cell,
                                                         grid.origin_x_m, grid.origin_y_m))
    for beams, xyt in zip(slam.global_map.beams, slam.global_map.poses):
        rebuilt.update(beams, Pose(*xyt))
    assert np.array_equal(rebuilt.grid.cells, grid.cells)
    assert slam.global_map.moved(slam.graph.xyt).size == 0
    # and it agrees with the world: nearly every occupied cell lies on a wall (within one cell)
    rows, cols = np.nonzero(grid.cells > 0)
    xs = grid.origin_x_m + (cols + 0.5) * CELL_M
    ys = grid.origin_y_m + (rows + 0.5) * CELL_M
    walls = world.walls
    near = 0
    for x, y in zip(xs, ys):
        i, j = world.cell_of(x, y)
        near += walls[max(0, j - 1):j + 2, max(0, i - 1):i + 2].any()
    assert near / len(xs) > 0.95


def test_sparse_scans_are_matched_to_submaps_of_many_scans():
    """Scans 0.6 m apart (as the datasets'): once the first submap is finished, the submap each scan is
    matched to holds at least 7 of them (half of submap_travel_m: at 4 m as few as 3, and their headings
    drifted), and the tracking stays within 5 cm of the truth."""
    world, truth = ring_world(), loop_path(step_m=0.6)
    odometry = drifting_odometry(truth, 0.03, 1.02)
    slam = GraphSlam(GRAPH_PARAMS, truth[0])
    rng = np.random.default_rng(5)
    held, errors = [], []
    for k, (pose, odo) in enumerate(zip(truth, odometry)):
        if slam.finished:
            held.append(len(slam.active[0]))
        estimate = slam.update(scan_at(world, pose, 1_000_000 + k * 3_000_000, rng), replace(odo, utime=0))
        errors.append(pose.distance_to(estimate))
    assert len(held) > 20 and min(held) >= 7
    assert max(errors) < 0.05


def test_a_false_closure_in_a_symmetric_corridor_is_rejected():
    """A straight featureless corridor: a loop edge claiming node 40 is where node 10 was seen 2 m further on
    (what a matcher would find there) disagrees with the scan matches and odometry and is taken out."""
    graph = PoseGraph()
    truth = [Pose(0.1 * k, 0.0, 0.0) for k in range(50)]
    for k, pose in enumerate(truth):
        graph.add_node(pose)
        if k:
            graph.add_odometry(k - 1, k, (0.1, 0.0, 0.0))
            graph.add_match(k - 1, k, (0.1, 0.0, 0.0))
    graph.add_loop(10, 40, (1.0, 0.0, 0.0))        # truth: (3.0, 0, 0)
    graph.add_loop(5, 45, (4.0, 0.0, 0.0))         # a true closure
    graph.optimize()
    assert graph.loops_rejected == 1 and graph.loops == 1
    assert max(p.distance_to(t) for p, t in zip(graph.poses, truth)) < 1e-3


def test_a_weighed_down_closure_pulls_less_than_a_plain_one():
    """The robust kernel: a closure that disagrees with three others moves the chain much less than it would
    unweighted (the rejection is turned off here: it is weighed down, not taken out)."""
    def chain(robust: bool) -> PoseGraph:
        graph = PoseGraph(replace(PoseGraphParams(), reject_sigmas=100.0, robust_loops=robust))
        for k in range(20):
            graph.add_node(Pose(0.1 * k, 0.0, 0.0))
            if k:
                graph.add_match(k - 1, k, (0.1, 0.0, 0.0))
        for a, b in ((0, 19), (1, 18), (2, 17)):
            graph.add_loop(a, b, (0.1 * (b - a), 0.0, 0.0))
        graph.add_loop(0, 19, (2.5, 0.0, 0.0))      # truth 1.9: 0.6 m off
        return graph

    plain, robust = chain(False), chain(True)
    plain.optimize()
    robust.optimize()
    plain_shift, robust_shift = plain.poses[19].x - 1.9, robust.poses[19].x - 1.9
    assert plain_shift > 0.1 and abs(robust_shift) < 0.3 * plain_shift and robust.loops == 4


def test_optimizing_as_nodes_come_matches_one_optimization_at_the_end():
    """iSAM2 takes the graph piece by piece (as graph SLAM hands it over at each closure): the estimate is
    the one a single optimization of the whole graph gives."""
    rng = np.random.default_rng(3)
    truth = [Pose(2.0 * math.cos(k * math.pi / 20), 2.0 * math.sin(k * math.pi / 20), k * math.pi / 20 + math.pi / 2)
             for k in range(80)]

    def build(graph: PoseGraph, upto: int, start: int = 0) -> None:
        for k in range(start, upto):
            noisy = truth[k] if k == 0 else compose(graph.poses[k - 1], (0.32, 0.02, 0.17))   # drifted guesses
            graph.add_node(noisy)
            if k:
                graph.add_match(k - 1, k, tuple(np.array(relative_pose(truth[k - 1], truth[k]))
                                               + rng.normal(0, [0.01, 0.01, 0.002])))
            if k >= 40:   # back on the first lap's ground
                graph.add_loop(k - 40, k, relative_pose(truth[k - 40], truth[k]))

    whole, pieces = PoseGraph(), PoseGraph()
    build(whole, 80)
    rng = np.random.default_rng(3)
    for start, upto in ((0, 45), (45, 60), (60, 80)):
        build(pieces, upto, start)
        pieces.optimize()
    whole.optimize()
    assert pieces.loops == whole.loops == 40 and pieces.loops_rejected == whole.loops_rejected == 0
    np.testing.assert_allclose(pieces.xyt, whole.xyt, atol=2e-3)
    assert max(p.distance_to(t) for p, t in zip(pieces.poses, truth)) < 0.1   # from drifted guesses 1 m off


def test_a_closure_goes_in_only_when_a_nearby_one_agrees():
    """A lone loop-closure match stays out of the graph; one of another node that places the two nodes as
    the chain does brings both in; one that disagrees with it by 0.3 m does not."""
    slam = GraphSlam(GRAPH_PARAMS)
    for k in range(12):
        slam.graph.add_node(Pose(0.1 * k, 0.0, 0.0))
    seen_from_0 = [Pose(0.1 * k + 0.02, 0.0, 0.0) for k in range(12)]   # both nodes 2 cm further than thought
    assert not slam.loops._confirm(Closure(0, 9, seen_from_0[9]))
    assert not slam.loops._confirm(Closure(0, 10, Pose(seen_from_0[10].x + 0.3, 0.0, 0.0)))
    assert slam.loops._confirm(Closure(0, 11, seen_from_0[11]))
    assert [(e.a, e.b) for e in slam.graph.edges if e.loop] == [(0, 9), (0, 11)]


def test_make_slam_chooses_graph_only_for_full_slam_without_a_map():
    assert isinstance(make_slam(SlamParams(mode=FULL, method=GRAPH)), GraphSlam)
    assert not isinstance(make_slam(SlamParams(method="pf")), GraphSlam)
    with pytest.raises(ValueError):
        SlamParams(method="icp")


def test_graph_slam_on_the_obstacle_log():
    node = SlamNode(SlamNodeParams(slam=GRAPH_PARAMS, record_trajectory=True))
    result = replay(LOGS / "obstacle_slam_10mx10m_5cm.log", node)
    rms = result.errors().rms
    counts = node.counts()
    assert counts["scans_processed"] > 250 and counts["loop_closures_accepted"] >= 1
    assert max(rms[0], rms[1]) < 0.02 and rms[2] < 0.01
    status = node._counted(SlamStatus(0, MAPPING, True))            # what SLAM_STATUS says
    assert status.loop_closures == counts["loop_closures_accepted"]


def test_the_method_option_reaches_the_node():
    import argparse

    from slam import cli as slam_cli

    parser = argparse.ArgumentParser()
    slam_cli.add_arguments(parser)
    assert slam_cli.node_from_args(parser.parse_args([])).params.slam.method == "pf"
    assert slam_cli.node_from_args(parser.parse_args(["--method", "graph"])).params.slam.method == GRAPH
    with pytest.raises(SystemExit):
        parser.parse_args(["--method", "icp"])
