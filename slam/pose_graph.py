"""The pose graph of graph SLAM, optimized incrementally with GTSAM's iSAM2: scan poses as nodes, odometry,
scan-match and loop edges."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from mbot.geometry import Pose, relative_poses

KERNELS = ("cauchy", "huber")


@dataclass(frozen=True)
class PoseGraphParams:
    """Noise of each kind of edge (standard deviations) and how loop closures are judged.

    Nodes and edges wait until `optimize`, which hands them to iSAM2 (incremental smoothing: only the part of
    the graph a new edge touches is re-solved, so the cost of an optimization does not grow with the graph).
    New loop-closure edges go in Gaussian first (a robust kernel far from its basin hardly pulls, and the
    odometry may have drifted by metres), then, once iSAM2 has converged with them, each is swapped for the
    same edge through a robust kernel (`loop_kernel`, width in standard deviations; `robust_loops=False`
    keeps them Gaussian), so that one that disagrees with the rest pulls less the more it disagrees. A
    closure still off by more than `reject_sigmas` (Mahalanobis distance, Gaussian noise) is then taken out
    as false and iSAM2 converges again without it.
    """

    odometry_sigma_m: float = 0.05          # plus odometry_sigma_per_m per metre driven
    odometry_sigma_per_m: float = 0.2
    odometry_sigma_rad: float = 0.02        # plus odometry_sigma_per_rad per radian turned
    odometry_sigma_per_rad: float = 0.2
    match_sigma_m: float = 0.05             # a scan matched to its own submap
    match_sigma_rad: float = 0.01
    loop_sigma_m: float = 0.05              # a scan matched to an older submap
    loop_sigma_rad: float = 0.01
    loop_kernel: str = "cauchy"
    loop_kernel_width: float = 3.0
    robust_loops: bool = True
    reject_sigmas: float = 4.0
    max_iterations: int = 20                # iSAM2 steps per stage of an optimization, at most
    relinearize_threshold: float = 0.01     # iSAM2 relinearizes a pose whose step exceeds this (m, rad)

    def __post_init__(self) -> None:
        if self.loop_kernel not in KERNELS:
            raise ValueError(f"loop_kernel must be one of {', '.join(KERNELS)}, got '{self.loop_kernel}'")
        sigmas = (self.odometry_sigma_m, self.odometry_sigma_rad, self.match_sigma_m, self.match_sigma_rad,
                  self.loop_sigma_m, self.loop_sigma_rad, self.loop_kernel_width, self.reject_sigmas,
                  self.relinearize_threshold)
        if min(sigmas) <= 0 or min(self.odometry_sigma_per_m, self.odometry_sigma_per_rad) < 0:
            raise ValueError("pose graph sigmas, kernel width and thresholds must be positive")
        if self.max_iterations < 1:
            raise ValueError("max_iterations must be >= 1")


@dataclass
class Edge:
    """A measured pose of node `b` in the frame of node `a` ((x, y, theta)), with its standard deviations."""

    a: int
    b: int
    delta: tuple[float, float, float]
    sigmas: tuple[float, float, float]
    loop: bool = False


class NodePoses(Sequence[Pose]):
    """The graph's node poses, read as `Pose`s (the graph keeps them in arrays: an optimization does not
    make a Python object per node)."""

    def __init__(self, graph: PoseGraph) -> None:
        self._graph = graph

    def __len__(self) -> int:
        return self._graph.size

    def __getitem__(self, index):  # type: ignore[override]
        if isinstance(index, slice):
            return [self[k] for k in range(*index.indices(len(self)))]
        n = len(self)
        k = index + n if index < 0 else index
        if not 0 <= k < n:
            raise IndexError(f"node {index} of {n}")
        x, y, theta = self._graph.xyt[k]
        return Pose(float(x), float(y), float(theta), int(self._graph.utimes[k]))

    def __iter__(self) -> Iterator[Pose]:
        return (self[k] for k in range(len(self)))


@dataclass
class PoseGraph:
    """Nodes (scan poses in the map frame) and edges; node 0 is held at its first pose."""

    params: PoseGraphParams = field(default_factory=PoseGraphParams)
    edges: list[Edge] = field(default_factory=list)
    loops_rejected: int = 0
    optimizations: int = 0

    def __post_init__(self) -> None:
        self.size = 0
        self._xyt = np.zeros((64, 3))
        self._utimes = np.zeros(64, np.int64)
        self._isam = None                   # made at the first optimization (gtsam loads only then)
        self._pushed_nodes = 0              # nodes and edges already in iSAM2
        self._pushed_edges = 0
        self._loops: dict[int, tuple[Edge, int]] = {}   # id(edge) -> (loop edge, its factor's index in iSAM2)

    @property
    def xyt(self) -> np.ndarray:
        """(n, 3) x, y (m), theta (rad) of every node (a view: copy it to keep it)."""
        return self._xyt[:self.size]

    @property
    def utimes(self) -> np.ndarray:
        return self._utimes[:self.size]

    @property
    def poses(self) -> NodePoses:
        return NodePoses(self)

    def add_node(self, pose: Pose) -> int:
        """A new node at `pose` (its first estimate); returns its index."""
        if self.size == self._xyt.shape[0]:
            self._xyt = np.concatenate((self._xyt, np.zeros_like(self._xyt)))
            self._utimes = np.concatenate((self._utimes, np.zeros_like(self._utimes)))
        self._xyt[self.size] = (pose.x, pose.y, pose.theta)
        self._utimes[self.size] = pose.utime
        self.size += 1
        return self.size - 1

    def add_odometry(self, a: int, b: int, delta: tuple[float, float, float], path_m: float | None = None,
                     turned_rad: float | None = None) -> None:
        """The odometry's `delta` from node `a` to `b`; its noise grows with the path driven and the turns made
        between them (`path_m`, `turned_rad`; by default the straight distance and turn of `delta`, which
        understate a long way round that came back near `a`)."""
        p = self.params
        distance = float(np.hypot(delta[0], delta[1])) if path_m is None else path_m
        turn = abs(delta[2]) if turned_rad is None else turned_rad
        sigma_m = p.odometry_sigma_m + p.odometry_sigma_per_m * distance
        self.edges.append(Edge(a, b, delta, (sigma_m, sigma_m, p.odometry_sigma_rad + p.odometry_sigma_per_rad * turn)))

    def add_match(self, a: int, b: int, delta: tuple[float, float, float]) -> None:
        p = self.params
        self.edges.append(Edge(a, b, delta, (p.match_sigma_m, p.match_sigma_m, p.match_sigma_rad)))

    def add_loop(self, a: int, b: int, delta: tuple[float, float, float]) -> None:
        p = self.params
        self.edges.append(Edge(a, b, delta, (p.loop_sigma_m, p.loop_sigma_m, p.loop_sigma_rad), loop=True))

    @property
    def loops(self) -> int:
        return len(self._loops)

    def optimize(self) -> None:
        """Hand the new nodes and edges to iSAM2 and converge (new loop edges Gaussian, then robust); then
        take out the loop closures that disagree by more than `reject_sigmas` and converge again."""
        if self.size == 0:
            return
        import gtsam   # here, not at the top: --help and the particle filter's SLAM never load it (85 ms)

        p = self.params
        if self._isam is None:
            isam_params = gtsam.ISAM2Params()
            isam_params.setRelinearizeThreshold(p.relinearize_threshold)
            isam_params.relinearizeSkip = 1
            self._isam = gtsam.ISAM2(isam_params)
        factors, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        if self._pushed_nodes == 0:
            x, y, theta = self._xyt[0]
            factors.add(gtsam.PriorFactorPose2(0, gtsam.Pose2(x, y, theta),
                                               gtsam.noiseModel.Diagonal.Sigmas(np.full(3, 1e-4))))
        for k in range(self._pushed_nodes, self.size):
            values.insert(k, gtsam.Pose2(*self._xyt[k]))
        new_edges = self.edges[self._pushed_edges:]
        for e in new_edges:
            factors.add(self._factor(e, robust=False))
        self._converge(factors, values, [], new_edges)
        self._pushed_nodes, self._pushed_edges = self.size, len(self.edges)
        new_loops = [e for e in new_edges if e.loop]
        if p.robust_loops and new_loops:
            robust = gtsam.NonlinearFactorGraph()
            for e in new_loops:
                robust.add(self._factor(e, robust=True))
            self._converge(robust, gtsam.Values(), [self._loops.pop(id(e))[1] for e in new_loops], new_loops)
        while True:
            loops = [e for e, _ in self._loops.values()]
            false = [e for e, d in zip(loops, self._mahalanobis(loops)) if d > p.reject_sigmas]
            if not false:
                break
            self._converge(gtsam.NonlinearFactorGraph(), gtsam.Values(),
                           [self._loops.pop(id(e))[1] for e in false], [])
            ids = {id(e) for e in false}
            self.edges = [e for e in self.edges if id(e) not in ids]
            self._pushed_edges = len(self.edges)
            self.loops_rejected += len(false)
        self.optimizations += 1

    def _factor(self, edge: Edge, robust: bool):
        import gtsam

        p = self.params
        noise = gtsam.noiseModel.Diagonal.Sigmas(np.array(edge.sigmas))
        if robust:
            kernel = (gtsam.noiseModel.mEstimator.Cauchy if p.loop_kernel == "cauchy"
                      else gtsam.noiseModel.mEstimator.Huber).Create(p.loop_kernel_width)
            noise = gtsam.noiseModel.Robust.Create(kernel, noise)
        return gtsam.BetweenFactorPose2(edge.a, edge.b, gtsam.Pose2(*edge.delta), noise)

    def _converge(self, factors, values, remove: list[int], added: list[Edge]) -> None:
        """One iSAM2 update with these factors and values (removing the factors `remove`), then further
        steps until no pose is relinearized; the estimate is copied into the node arrays."""
        import gtsam

        result = self._isam.update(factors, values, remove)
        indices = result.getNewFactorsIndices()
        offset = len(indices) - len(added)   # the prior, when there is one, comes first
        for e, index in zip(added, list(indices)[offset:]):
            if e.loop:
                self._loops[id(e)] = (e, int(index))
        for _ in range(self.params.max_iterations - 1):
            if self._isam.update().getVariablesRelinearized() == 0:
                break
        estimate = gtsam.utilities.extractPose2(self._isam.calculateEstimate())
        self._xyt[:estimate.shape[0]] = estimate

    def _mahalanobis(self, edges: list[Edge]) -> np.ndarray:
        """How far each edge's measurement is from the poses of its nodes, in standard deviations."""
        if not edges:
            return np.zeros(0)
        a = self._xyt[[e.a for e in edges]]
        b = self._xyt[[e.b for e in edges]]
        delta = np.array([e.delta for e in edges])
        sigmas = np.array([e.sigmas for e in edges])
        error = relative_poses(delta, relative_poses(a, b))
        return np.linalg.norm(error / sigmas, axis=1)

