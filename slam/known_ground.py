"""Graph SLAM's known ground: the finished submap that covers a place, and whether a match there is trusted."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from mbot.geometry import Pose, relative_pose
from slam.submap import Submap

if TYPE_CHECKING:
    from slam.graph_slam import GraphSlamParams


class KnownGround:
    """The finished submaps, and the places their nodes cover (`GraphSlamParams.cover_*`).

    `blocked`: known ground disagreed with the graph's chain (drift no closure has corrected yet), so no place
    counts as covered until a closure is accepted.
    """

    def __init__(self, params: GraphSlamParams) -> None:
        self.params = params
        self.finished: list[Submap] = []
        self.blocked = False
        self._finished_of = np.full(64, -1, np.int64)   # per node: index in `finished` of a submap holding it

    def add_node(self, node: int) -> None:
        """Make room for node `node` (not yet in a finished submap)."""
        if node >= self._finished_of.size:
            self._finished_of = np.concatenate((self._finished_of, np.full_like(self._finished_of, -1)))

    def finish(self, submap: Submap) -> None:
        """Finish `submap`: it takes no more scans, and its nodes' places count as covered."""
        submap.finish()
        self._finished_of[submap.nodes] = len(self.finished)
        self.finished.append(submap)

    def covering(self, pose: Pose, xyt: np.ndarray, path_since_closure_m: float) -> Submap | None:
        """The finished submap of the nearest node (poses `xyt`, (n, 3)) within `cover_m` and `cover_rad` of
        `pose`, if the graph was tied to old ground within the last `cover_after_closure_m` of path (else None)."""
        g, n = self.params, xyt.shape[0]
        if n == 0 or self.blocked or path_since_closure_m > g.cover_after_closure_m:
            return None
        home = self._finished_of[:n]
        distance = np.hypot(xyt[:, 0] - pose.x, xyt[:, 1] - pose.y)
        turn = np.abs(np.remainder(xyt[:, 2] - pose.theta + np.pi, 2 * np.pi) - np.pi)
        near = np.flatnonzero((home >= 0) & (distance <= g.cover_m) & (turn <= g.cover_rad))
        if near.size == 0:
            return None
        return self.finished[home[near[np.argmin(distance[near])]]]

    def agrees(self, predicted: Pose, matched: Pose) -> bool:
        """Whether a match on known ground moved the pose from the prediction within `cover_agree_m` and
        `cover_agree_rad`."""
        dx, dy, dtheta = relative_pose(predicted, matched)
        return math.hypot(dx, dy) <= self.params.cover_agree_m and abs(dtheta) <= self.params.cover_agree_rad

    @property
    def nbytes(self) -> int:
        return sum(s.nbytes for s in self.finished)
