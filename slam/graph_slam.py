"""Graph SLAM: scans tracked against local submaps (front end), loop closures in a GTSAM pose graph (back end).

`GraphSlam(params).update(scan, odometry_pose) -> Pose` is a drop-in for full SLAM's `Slam` (see
docs/SLAM.md): each scan is matched to the older of the two active submaps around the odometry prediction;
scans taken after the robot moved become pose-graph nodes, go into the active submaps, and are matched
against nearby finished submaps for loop closures; an accepted closure re-optimizes the graph, and before the
global occupancy grid (`slam.global_map`) is next read, the scans the graph moved are mapped again at their
corrected poses, with the cells they touch. Where finished submaps already cover the place, a scan is matched
against the covering one and makes no node, so the graph grows with the ground covered, not the path driven.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from mbot.geometry import Pose, compose, relative_pose
from mbot.grid import OccupancyGrid
from mbot.scan import LidarScan
from mbot.slam_status import MAPPING, SlamStatus
from slam import scan_matcher
from slam.beams import Beams, BeamCounts, beams_at_rest, prepare_beams, reference_time_us
from slam.global_map import GlobalMap
from slam.known_ground import KnownGround
from slam.loop_closure import LoopCloser
from slam.mapping import Mapper
from slam.pose_graph import PoseGraph, PoseGraphParams
from slam.scan_matcher import MatcherParams
from slam.submap import Submap

if TYPE_CHECKING:
    from slam.slam import SlamParams


@dataclass(frozen=True)
class GraphSlamParams:
    """The front end (submaps, tracking), the loop-closure search and the back end (`PoseGraphParams`)."""

    # a submap holds this many nodes, or fewer over this much path (sparse scans: a long path inside one
    # submap bends it); a new one starts when the newest is half full, so the one scans are matched to holds
    # at least half this path (at 4 m the datasets' scans, 0.5-0.7 m apart, met submaps of 3-4 scans and
    # their headings drifted; docs/BENCHMARKS.md "Graph SLAM")
    scans_per_submap: int = 30
    submap_travel_m: float = 8.0
    submap_size_m: float = 10.0         # a submap's first grid (it grows as beams leave it)
    node_motion_m: float = 0.1          # a scan becomes a node when the robot moved this far ...
    node_rotation_rad: float = 0.1      # ... or turned this much since the last node (always before it first moved)
    # ... but not where the map is known: a scan matched against the finished submap of a node within cover_m
    # and cover_rad of it makes no node, while the graph was tied to old ground (an accepted closure, or such
    # a scan) within the last cover_after_closure_m of the nodes' path (else a drifted estimate would be
    # matched onto old ground that no closure has checked yet)
    cover_m: float = 0.2
    cover_rad: float = math.pi
    cover_after_closure_m: float = 3.0
    # ... and only while such matches move the pose from the prediction by at most these: a larger move means
    # the old ground and the graph's chain disagree (drift no closure has corrected), and until a closure is
    # accepted scans make nodes again, which the closures need
    cover_agree_m: float = 0.05
    cover_agree_rad: float = 0.03
    # a node after more than this much path of such scans starts new submaps (the active ones did not see the
    # way; a scan or two on known ground, as sparse scans passing a known place, leaves them be)
    cover_resume_m: float = 2.0
    track_motion_m: float = 0.02        # a scan is matched once the odometry moved this far ...
    track_rotation_rad: float = 0.02    # ... or turned this much since the last match (else carried by it)
    tracking_min_score: float = 0.25    # a tracking match scoring less is not trusted: odometry is followed
    matcher: MatcherParams = MatcherParams()
    # finished submaps with a node this near the scan are loop candidates (plus loop_growth_per_m times the
    # path driven since the last accepted closure, the odometry's drift, up to loop_max_growth_m) ...
    loop_search_m: float = 5.0
    loop_min_node_gap: int = 30         # ... when their newest node is at least this many nodes older (at 60,
                                        # a dataset's corridor driven there and back within 30 m had no closure)
    # loop-closure search window around the current estimate ... (the search keeps the best fit in it, so it
    # is also the largest correction a closure may make: at 1.5 m a maze's corridors, 0.6 m apart, fitted an
    # old submap one corridor over and two such closures agreed; the drift is what loop_growth_per_m adds)
    loop_window_m: float = 0.3
    loop_window_rad: float = 0.4        # ... and in heading
    loop_growth_per_m: float = 0.02     # the search region and window grow this much per metre since the last closure
    loop_max_growth_m: float = 3.0
    loop_min_score: float = 0.55        # a closure needs this correlative score ...
    loop_min_inliers: float = 0.6       # ... and this share of its points near obstacles after refinement
    loop_submaps_per_node: int = 2      # candidates tried per new node (those tried longest ago first) ...
    loop_every_nodes: int = 3           # ... on every this many-th node (consecutive nodes see the same)
    # a closure goes in only once one of another node found at most this many nodes before agrees with it
    # (0: each alone), placing the two nodes relative to each other within these limits
    loop_agree_nodes: int = 12
    loop_agree_m: float = 0.1
    loop_agree_rad: float = 0.03
    # the global map moves a node's scan only once the graph has moved it this far from where the map has it
    # (small corrections after each closure would otherwise map scans again for every scan)
    map_tolerance_m: float = 0.05
    graph: PoseGraphParams = PoseGraphParams()

    def __post_init__(self) -> None:
        if (self.scans_per_submap < 2 or self.loop_submaps_per_node < 0 or self.loop_min_node_gap < 0
                or self.loop_every_nodes < 1 or self.loop_agree_nodes < 0):
            raise ValueError("scans_per_submap must be >= 2, loop_every_nodes >= 1, loop_submaps_per_node and "
                             "loop_min_node_gap >= 0")
        if not (self.submap_size_m > 0 and self.submap_travel_m > 0 and self.node_motion_m >= 0 and self.node_rotation_rad >= 0
                and self.loop_window_m >= 0 and self.loop_window_rad >= 0 and self.loop_search_m >= 0
                and min(self.cover_m, self.cover_rad, self.cover_after_closure_m, self.cover_resume_m,
                        self.cover_agree_m, self.cover_agree_rad) >= 0):
            raise ValueError("submap size must be positive, motion thresholds, cover limits and loop windows "
                             "non-negative")


@dataclass
class GraphSlamStats:
    """Running totals; the fields `SlamStats` has keep its meaning (`filter_updates` counts scan matches)."""

    scans: int = 0
    filter_updates: int = 0
    scans_without_beams: int = 0
    scans_with_bad_pose: int = 0
    scans_not_mapped: int = 0           # tracked but not made a node (the robot had not moved enough, or ...
    scans_localized: int = 0            # ... the scan was matched where finished submaps cover the place)
    cover_disagreements: int = 0        # matches on known ground too far from the prediction (see cover_agree_m)
    beams: BeamCounts = field(default_factory=BeamCounts)
    nodes: int = 0
    submaps: int = 0
    tracking_failures: int = 0          # no match above tracking_min_score: the odometry prediction was used
    loop_closures_found: int = 0        # closures that passed the score and inlier tests
    loop_closures_accepted: int = 0     # of those, kept in the graph after optimization
    optimizations: int = 0
    map_rebuilds: int = 0               # times the global map followed the graph (`GlobalMap.windows`, `rebuilds`)


class GraphSlam:
    """Full SLAM on a pose graph of scans (see the module docstring). `start_pose` is the first pose."""

    def __init__(self, params: SlamParams, start_pose: Pose = Pose(0.0, 0.0, 0.0)) -> None:
        self.params = params
        self.start_pose = start_pose
        self.global_map = GlobalMap(params.mapping, params.graph.map_tolerance_m)
        self.stats = GraphSlamStats()
        self.pose: Pose | None = None
        self.graph = PoseGraph(params.graph.graph)
        self.active: list[Submap] = []
        self.known = KnownGround(params.graph)
        self._node_odometry: list[Pose] = []
        self._cover: Submap | None = None     # the finished submap scans were matched against since the last node
        self._covered = False                 # whether the latest tracked scan was where `_cover` covers
        self._localized = False               # ... and matched there (scans carried by the odometry since too)
        self._since_node = [0.0, 0.0]         # path (m) and turns (rad) of the odometry since the last node
        self.loops = LoopCloser(params.graph, self.graph, self.stats)
        self._map_stale = False               # the graph moved some scan further than the map's tolerance
        self._odometry: Pose | None = None
        self._time_us: int | None = None
        self._driven = False
        self._last_match: tuple[int, Pose] | None = None   # (anchor node, pose in its submap) of the latest scan
        self._matched: tuple[Pose, Pose] = (start_pose, start_pose)   # (pose, odometry) at the last match

    @property
    def finished(self) -> list[Submap]:
        return self.known.finished

    # the interface of slam.slam.Slam

    @property
    def grid(self) -> OccupancyGrid | None:
        """The global map, with the scans the graph moved mapped again at their corrected poses."""
        if self._map_stale:
            self.global_map.follow(self.graph.xyt)
            self._map_stale = False
            self.stats.map_rebuilds += 1
        return self.global_map.grid

    @property
    def mapper(self) -> Mapper:
        """The global map's `Mapper` (its counts of growth and clipped beams)."""
        return self.global_map.mapper

    @property
    def map_corrected(self) -> bool:
        """Whether an optimization has moved the map since `grid` was last read (read it to have the map that
        goes with the latest pose)."""
        return self._map_stale

    @property
    def last_odometry(self) -> Pose | None:
        return self._odometry

    @property
    def maps(self) -> bool:
        return True

    def break_continuity(self) -> None:
        """The next scan gets no moving-scan correction (see `Slam.break_continuity`)."""
        self._time_us = None

    def status(self, utime: int) -> SlamStatus:
        return SlamStatus(int(utime), MAPPING, True, num_particles=1)

    def particles(self) -> tuple[np.ndarray, np.ndarray]:
        """The pose estimate as one particle of weight 1 ((1, 3), (1,))."""
        pose = self.pose or self.start_pose
        return np.array([[pose.x, pose.y, pose.theta]]), np.ones(1)

    def agrees_better(self, scan: LidarScan, odometry: Pose, alternative: Pose) -> bool:
        """Whether `scan` fits the submap better from the pose the odometry `alternative` predicts than from
        the one `odometry` predicts (how an odometry jump is judged); False with nothing to judge by."""
        submap = None if self.pose is None else self._tracking_submap(self.pose)
        if submap is None or self._odometry is None:
            return False
        points = self._points(beams_at_rest(scan, self.params.mapping.min_range_m,
                                            self.params.mapping.max_range_m, self.params.mapping.max_range_tolerance_m))
        if points is None:
            return False
        anchor = self.graph.poses[submap.anchor_node]
        grid = submap.match_grid()
        stay, moved = (scan_matcher.score_at(grid, points, Pose(*relative_pose(
            anchor, compose(self.pose, relative_pose(self._odometry, pose))))) for pose in (odometry, alternative))
        return moved > stay

    def update(self, scan: LidarScan, odometry: Pose, sweep_start: Pose | None = None) -> Pose:
        """Take one scan and the odometry pose at its reference time; return the map-frame pose then.
        `sweep_start` (the odometry at the scan's oldest beam) gives the first scan its moving-scan correction."""
        t_ref = reference_time_us(scan)
        self.stats.scans += 1
        if not odometry.is_finite():
            self.stats.scans_with_bad_pose += 1
            return _at(self.pose or self.start_pose, t_ref)
        m = self.params.mapping
        previous, previous_us = self._odometry, self._time_us
        if previous is None and sweep_start is not None:   # the first scan: a robot may be turning already
            previous, previous_us = sweep_start, sweep_start.utime
        beams = prepare_beams(scan, previous, odometry, previous_us, m.min_range_m, m.max_range_m,
                              round(self.params.max_scan_interval_s * 1e6), m.max_range_tolerance_m)
        self.stats.beams.add(beams.counts)
        if len(beams) == 0:
            self.stats.scans_without_beams += 1
        if self._odometry is not None:
            dx, dy, dtheta = relative_pose(self._odometry, odometry)
            self._since_node[0] += math.hypot(dx, dy)
            self._since_node[1] += abs(dtheta)
        if self.pose is None:
            pose = _at(self.start_pose, t_ref)
            self._matched = (pose, odometry)
        elif not self._moved(self._matched[1], odometry, self.params.graph.track_motion_m,
                             self.params.graph.track_rotation_rad):
            # the robot stands (as the filter, no update without motion): carried by the odometry, so that
            # a standing robot's pose does not jitter with the matches
            self._last_match = None
            pose = compose(self._matched[0], relative_pose(self._matched[1], odometry), t_ref)
        else:
            predicted = compose(self.pose, relative_pose(self._odometry, odometry), t_ref)
            pose = self._track(beams, predicted)
            self._localized = self._covered and self._last_match is not None
            if self._localized and not self.known.agrees(predicted, pose):
                pose = self._disagree(beams, predicted)
            self._matched = (pose, odometry)
        self.pose = pose
        if len(beams) and self._becomes_node(odometry) and not self._localized:
            self.pose = self._add_node(beams, pose, odometry)
        else:
            self.stats.scans_not_mapped += 1
            self.stats.scans_localized += self._localized
        self._odometry, self._time_us = odometry, t_ref
        return self.pose

    # front end

    def _points(self, beams: Beams) -> np.ndarray | None:
        ends = beams.ends[beams.hits]
        if ends.shape[0] < 3:
            return None
        return scan_matcher.scan_points(ends, self.params.graph.matcher.max_points)

    def _track(self, beams: Beams, predicted: Pose) -> Pose:
        """The pose of the scan matched to the older active submap around `predicted`."""
        self._last_match = None
        points = self._points(beams)
        submap = self._tracking_submap(predicted)
        if points is None or submap is None:
            return predicted
        anchor = self.graph.poses[submap.anchor_node]
        g = self.params.graph
        result = scan_matcher.match(submap.match_grid(), points, Pose(*relative_pose(anchor, predicted)), g.matcher,
                                    min_score=g.tracking_min_score)
        if result is None:
            self.stats.tracking_failures += 1
            return predicted
        self.stats.filter_updates += 1
        self._last_match = (submap.anchor_node, result.pose)
        return compose(anchor, (result.pose.x, result.pose.y, result.pose.theta), predicted.utime)

    def _tracking_submap(self, pose: Pose) -> Submap | None:
        """The submap to match a scan near `pose` against: the finished one that covers the place
        (`_covering`), else the one the scans since the last node were matched against (unless it disagreed),
        else the older active one."""
        covering = self.known.covering(pose, self.graph.xyt, self.loops.path_since_closure_m)
        self._covered = covering is not None
        self._cover = covering or self._cover
        recent = None if self.known.blocked else self._cover
        return recent or (self.active[0] if self.active else None)

    def _disagree(self, beams: Beams, predicted: Pose) -> Pose:
        """Known ground put the scan too far from the prediction: the scan is matched on the active submap
        instead, and scans make nodes there until a closure is accepted."""
        self.known.blocked, self._localized = True, False
        self.stats.cover_disagreements += 1
        return self._track(beams, predicted)

    @staticmethod
    def _moved(before: Pose, after: Pose, motion_m: float, rotation_rad: float) -> bool:
        dx, dy, dtheta = relative_pose(before, after)
        return math.hypot(dx, dy) >= motion_m or abs(dtheta) >= rotation_rad

    def _becomes_node(self, odometry: Pose) -> bool:
        if not self._node_odometry:
            return True
        g = self.params.graph
        moved = self._moved(self._node_odometry[-1], odometry, g.node_motion_m, g.node_rotation_rad)
        self._driven = self._driven or moved
        return moved or not self._driven

    def _add_node(self, beams: Beams, pose: Pose, odometry: Pose) -> Pose:
        """Make the scan a node: its edges, its submaps, loop closures; returns its (re-optimized) pose."""
        graph, g = self.graph, self.params.graph
        # back on new ground after a way on old ground: the active submaps did not see that way
        resume = self._cover is not None and self._since_node[0] > g.cover_resume_m
        # this node's scan was matched on old ground: the graph is tied to it here
        tied = (self._cover is not None and self._last_match is not None
                and self._last_match[0] == self._cover.anchor_node)
        node = graph.add_node(pose)
        self.known.add_node(node)
        self.stats.nodes += 1
        if node > 0:
            graph.add_odometry(node - 1, node, relative_pose(self._node_odometry[-1], odometry), *self._since_node)
            if self._last_match is not None:
                anchor_node, local = self._last_match
                graph.add_match(anchor_node, node, (local.x, local.y, local.theta))
        self._last_match, self._cover, self._since_node = None, None, [0.0, 0.0]
        self._node_odometry.append(odometry)
        while resume and self.active:
            self.known.finish(self.active.pop(0))
        if not self.active or self._filled(self.active[-1], 0.5):
            self.active.append(Submap(node, self.params.mapping, g.matcher.refine_max_distance_m + 0.1,
                                      g.matcher.sigma_m, g.submap_size_m))
            self.stats.submaps += 1
        for submap in self.active:
            submap.insert(node, beams, graph.poses[submap.anchor_node], pose)
        if self._filled(self.active[0], 1.0):
            self.known.finish(self.active.pop(0))
        self.global_map.add(beams, pose)
        closed = self.loops.close(node, self._points(beams), self.finished)
        if tied:
            self.loops.accepted()
        if closed:
            graph.optimize()
            self.stats.optimizations += 1
            if graph.loops > self.stats.loop_closures_accepted:
                self.loops.accepted()
                self.known.blocked = False
            self.stats.loop_closures_accepted = graph.loops
            self._map_stale = self._map_stale or self.global_map.moved(graph.xyt).size > 0
        return _at(graph.poses[node], pose.utime)

    def _filled(self, submap: Submap, share: float) -> bool:
        g = self.params.graph
        return len(submap) >= max(1, int(g.scans_per_submap * share)) or submap.travel_m >= g.submap_travel_m * share

    @property
    def nbytes(self) -> int:
        """Memory held by the submaps, the global map and the nodes' scans (bytes)."""
        return sum(s.nbytes for s in self.active) + self.known.nbytes + self.global_map.nbytes


def _at(pose: Pose, utime: int) -> Pose:
    return Pose(pose.x, pose.y, pose.theta, int(utime))
