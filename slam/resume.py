"""Where a resumed SLAM starts on its saved map: moved by the odometry since the save, or not, as the first scan says."""

from __future__ import annotations

import numpy as np

from mbot.geometry import Pose
from mbot.scan import LidarScan
from slam.autosave import SavedState
from slam.slam import Slam, SlamParams


def resumed_slam(params: SlamParams, saved: SavedState, scan: LidarScan, source_pose: Pose, seed: int = 0) -> Slam:
    """SLAM on the saved map, started at the candidate (`SavedState.resume_candidates`) through whose walls the
    fewest of the first scan's rays would pass: a likelihood is fooled where the saved map does not reach."""
    candidates = saved.resume_candidates(source_pose)
    slam = Slam(params, start_pose=candidates[0], grid=saved.grid, seed=seed)
    through_walls = [slam.rays_through_walls(scan, c) for c in candidates]
    if None not in through_walls:
        slam.start_pose = candidates[int(np.argmin(through_walls))]
    return slam
