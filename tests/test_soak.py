"""A short soak (the hour is benchmarks/bench_soak.py): exploration then patrols on the simulated stack, with
no buffer of the runner or of any node growing once the stack has warmed up."""

from __future__ import annotations

from collections import deque

from explore.soak import SoakResult, buffer_sizes, rss_bytes, run_soak
from mbot.robot.sim.worlds import maze
from slam.slam import GRAPH


def soak_bounded(sim_s: float, **options) -> SoakResult:
    """A soak in a small maze (explored in about 30 s; patrols after) whose buffers stay bounded from 60 s on."""
    world, start = maze(1, rows=2, cols=3)
    result = run_soak(world, start, sim_s=sim_s, sample_every_s=60.0, seed=1, particles=100, trace=False, **options)
    warm, end = result.samples[1], result.samples[-1]
    assert result.collisions == 0 and result.exploration == "COMPLETED_EXPLORATION"
    assert result.patrol_reached >= 3
    assert end.pending_events == warm.pending_events   # timers only: no messages pile up
    assert len(end.buffers) > 40                        # every node's lists, deques, dicts and sets
    grown = {k: (warm.buffers.get(k, 0), v) for k, v in end.buffers.items()
             if v > 1.2 * warm.buffers.get(k, 0) + 70}   # pose tracks trim in batches of 64
    assert not grown
    return result


def test_a_few_minutes_of_exploring_and_patrolling_keep_every_buffer_bounded():
    soak_bounded(180.0)


def test_graph_slam_adds_no_node_while_patrolling_known_ground():
    """Graph SLAM's pose graph and submaps grow with the ground covered, not with the path driven: once the
    maze is explored, patrolling it adds (next to) no node."""
    result = soak_bounded(240.0, method=GRAPH)
    explored, end = result.samples[2].buffers, result.samples[-1].buffers    # 120 s: patrolling for a while
    assert explored["slam.slam.global_map.beams"] > 40
    for buffer in ("slam.slam.global_map.beams", "slam.slam.graph.edges", "slam.slam.known.finished"):
        assert end[buffer] <= explored[buffer] + 3, buffer


def test_buffer_sizes_finds_nested_containers_and_rss_is_read():
    class Leaf:
        def __init__(self):
            self.queue = deque([1, 2, 3])

    class Root:
        def __init__(self):
            self.items, self.leaf, self.name = [1, 2], Leaf(), "x"
            self.leaf.back = self    # cycles are walked once

    assert buffer_sizes(Root(), "root") == {"root.items": 2, "root.leaf.queue": 3}
    assert rss_bytes() > 10_000_000
