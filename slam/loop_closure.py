"""Graph SLAM's loop closures: a new node's scan matched against older finished submaps nearby, and put into the
pose graph once a closure of a nearby node agrees with it."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from mbot.geometry import Pose, compose, relative_pose
from slam import scan_matcher
from slam.pose_graph import PoseGraph
from slam.submap import Submap

if TYPE_CHECKING:
    from slam.graph_slam import GraphSlamParams, GraphSlamStats


@dataclass
class Closure:
    """A loop-closure match: the pose of `node`'s scan in the frame of the submap anchored at node `anchor`."""

    anchor: int
    node: int
    pose: Pose
    added: bool = False       # in the graph


class LoopCloser:
    """The loop-closure search of `GraphSlamParams` (its `loop_*` fields) on `graph`; the matches that passed
    the score and inlier tests are counted in `stats.loop_closures_found`."""

    def __init__(self, params: GraphSlamParams, graph: PoseGraph, stats: GraphSlamStats) -> None:
        self.params = params
        self.graph = graph
        self.stats = stats
        self._tried: dict[int, int] = {}      # finished submap index -> node at which it was last tried
        self._recent: list[Closure] = []      # closures of the last loop_agree_nodes nodes
        self._path_since_closure_m = 0.0      # path length over the nodes since the last accepted closure

    def accepted(self) -> None:
        """An optimization kept a new closure: the drift the search allows for starts again from nothing."""
        self._path_since_closure_m = 0.0

    @property
    def path_since_closure_m(self) -> float:
        """The path (m) over the nodes since the last accepted closure (or since the start): the drift's measure."""
        return self._path_since_closure_m

    def close(self, node: int, points: np.ndarray | None, finished: Sequence[Submap]) -> bool:
        """Match the node's scan `points` against nearby finished submaps; add the closures confirmed to the
        graph (True if any)."""
        g = self.params
        pose = self.graph.poses[node]
        previous = self.graph.poses[node - 1] if node > 0 else pose
        self._path_since_closure_m += previous.distance_to(pose)
        if points is None or g.loop_submaps_per_node == 0 or node % g.loop_every_nodes:
            return False
        growth = min(g.loop_growth_per_m * self._path_since_closure_m, g.loop_max_growth_m)
        xyt = self.graph.xyt
        distances = np.hypot(xyt[:, 0] - pose.x, xyt[:, 1] - pose.y)
        candidates = [(self._tried.get(index, -1), index) for index, submap in enumerate(finished)
                      if submap.nodes[-1] <= node - g.loop_min_node_gap
                      and distances[submap.nodes].min() <= g.loop_search_m + growth]
        confirmed = False
        for _, index in sorted(candidates)[:g.loop_submaps_per_node]:
            self._tried[index] = node
            submap = finished[index]
            anchor = self.graph.poses[submap.anchor_node]
            result = scan_matcher.match(submap.match_grid(), points, Pose(*relative_pose(anchor, pose)), g.matcher,
                                        g.loop_window_m + growth, g.loop_window_rad, g.loop_min_score,
                                        use_prior=False)
            if result is None or result.inliers < g.loop_min_inliers:
                continue
            self.stats.loop_closures_found += 1
            confirmed = self._confirm(Closure(submap.anchor_node, node, result.pose)) or confirmed
        return confirmed

    def _confirm(self, closure: Closure) -> bool:
        """Put `closure` into the graph once a closure of another node found at most `loop_agree_nodes`
        nodes before it agrees with it (that one goes in too); True if any went in. A lone match can be off
        by metres (a scan that fits a similar place); two of different scans that agree rarely are."""
        g = self.params
        if g.loop_agree_nodes == 0:
            self._add(closure)
            return True
        self._recent = [c for c in self._recent if c.node >= closure.node - g.loop_agree_nodes]
        agreeing = [c for c in self._recent if c.node != closure.node and self._agree(c, closure)]
        self._recent.append(closure)
        if not agreeing:
            return False
        for c in agreeing + [closure]:
            if not c.added:
                self._add(c)
        return True

    def _add(self, closure: Closure) -> None:
        closure.added = True
        self.graph.add_loop(closure.anchor, closure.node, (closure.pose.x, closure.pose.y, closure.pose.theta))

    def _agree(self, a: Closure, b: Closure) -> bool:
        """Whether the closures place their two nodes relative to each other as the graph's estimate does
        (the nodes are close in the chain, whose short stretches are accurate), within the agreement limits."""
        poses, g = self.graph.poses, self.params
        measured = relative_pose(compose(poses[a.anchor], a.pose), compose(poses[b.anchor], b.pose))
        estimated = relative_pose(poses[a.node], poses[b.node])
        dx, dy, dtheta = relative_pose(Pose(*estimated), Pose(*measured))
        return math.hypot(dx, dy) <= g.loop_agree_m and abs(dtheta) <= g.loop_agree_rad
