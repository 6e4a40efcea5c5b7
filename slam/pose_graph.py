"""The pose graph of graph SLAM, optimized with GTSAM: scan poses as nodes, odometry, scan-match and loop edges."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mbot.geometry import Pose

KERNELS = ("cauchy", "huber")


@dataclass(frozen=True)
class PoseGraphParams:
    """Noise of each kind of edge (standard deviations) and how loop closures are judged.

    Each optimization runs Levenberg-Marquardt twice: with every loop-closure edge Gaussian (a robust kernel
    far from its basin hardly pulls, and the odometry may have drifted by metres), then from there with the
    loop edges through a robust kernel (`loop_kernel`, width in standard deviations), so that one that
    disagrees with the rest pulls less the more it disagrees. A closure still off by more than
    `reject_sigmas` (Mahalanobis distance, Gaussian noise) is then taken out as false, and the graph is
    optimized again without it.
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
    reject_sigmas: float = 4.0
    max_iterations: int = 100

    def __post_init__(self) -> None:
        if self.loop_kernel not in KERNELS:
            raise ValueError(f"loop_kernel must be one of {', '.join(KERNELS)}, got '{self.loop_kernel}'")
        sigmas = (self.odometry_sigma_m, self.odometry_sigma_rad, self.match_sigma_m, self.match_sigma_rad,
                  self.loop_sigma_m, self.loop_sigma_rad, self.loop_kernel_width, self.reject_sigmas)
        if min(sigmas) <= 0 or min(self.odometry_sigma_per_m, self.odometry_sigma_per_rad) < 0:
            raise ValueError("pose graph sigmas, kernel width and rejection threshold must be positive")


@dataclass
class Edge:
    """A measured pose of node `b` in the frame of node `a` ((x, y, theta)), with its standard deviations."""

    a: int
    b: int
    delta: tuple[float, float, float]
    sigmas: tuple[float, float, float]
    loop: bool = False


@dataclass
class PoseGraph:
    """Nodes (scan poses in the map frame) and edges; node 0 is held at its first pose."""

    params: PoseGraphParams = field(default_factory=PoseGraphParams)
    poses: list[Pose] = field(default_factory=list)
    edges: list[Edge] = field(default_factory=list)
    loops_rejected: int = 0
    optimizations: int = 0

    def add_node(self, pose: Pose) -> int:
        """A new node at `pose` (its first estimate); returns its index."""
        self.poses.append(pose)
        return len(self.poses) - 1

    def add_odometry(self, a: int, b: int, delta: tuple[float, float, float]) -> None:
        p = self.params
        distance, turn = float(np.hypot(delta[0], delta[1])), abs(delta[2])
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
        return sum(e.loop for e in self.edges)

    def optimize(self) -> None:
        """Levenberg-Marquardt over every node from the current estimates; then take out the loop closures
        that still disagree by more than `reject_sigmas` and optimize again without them."""
        if not self.poses:
            return
        start = list(self.poses)
        while True:
            self.poses = list(start)
            self._solve(robust=False)
            self._solve(robust=True)
            false = {id(e) for e in self.edges if e.loop and _mahalanobis(e, self.poses) > self.params.reject_sigmas}
            if not false:
                return
            self.edges = [e for e in self.edges if id(e) not in false]
            self.loops_rejected += len(false)

    def _solve(self, robust: bool) -> None:
        import gtsam   # here, not at the top: --help and the particle filter's SLAM never load it (85 ms)

        p = self.params
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        first = self.poses[0]
        graph.add(gtsam.PriorFactorPose2(0, gtsam.Pose2(first.x, first.y, first.theta),
                                         gtsam.noiseModel.Diagonal.Sigmas(np.full(3, 1e-4))))
        kernel = (gtsam.noiseModel.mEstimator.Cauchy if p.loop_kernel == "cauchy"
                  else gtsam.noiseModel.mEstimator.Huber).Create(p.loop_kernel_width)
        for e in self.edges:
            noise = gtsam.noiseModel.Diagonal.Sigmas(np.array(e.sigmas))
            if e.loop and robust:
                noise = gtsam.noiseModel.Robust.Create(kernel, noise)
            graph.add(gtsam.BetweenFactorPose2(e.a, e.b, gtsam.Pose2(*e.delta), noise))
        for i, pose in enumerate(self.poses):
            values.insert(i, gtsam.Pose2(pose.x, pose.y, pose.theta))
        lm = gtsam.LevenbergMarquardtParams()
        lm.setMaxIterations(p.max_iterations)
        result = gtsam.LevenbergMarquardtOptimizer(graph, values, lm).optimize()
        for i, pose in enumerate(self.poses):
            q = result.atPose2(i)
            self.poses[i] = Pose(q.x(), q.y(), q.theta(), pose.utime)
        self.optimizations += 1


def _mahalanobis(edge: Edge, poses: list[Pose]) -> float:
    """How far the edge's measurement is from the poses of its nodes, in standard deviations."""
    import gtsam

    a, b = poses[edge.a], poses[edge.b]
    predicted = gtsam.Pose2(a.x, a.y, a.theta).between(gtsam.Pose2(b.x, b.y, b.theta))
    error = gtsam.Pose2(*edge.delta).between(predicted)
    whitened = np.array([error.x(), error.y(), error.theta()]) / np.array(edge.sigmas)
    return float(np.linalg.norm(whitened))
