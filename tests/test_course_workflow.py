"""The course's workflow on real LCM: `lcm-logplayer logs/<log>` in one process, `mbot slam` in another."""

from __future__ import annotations


import numpy as np

from conftest import REPO
from lcmtypes import occupancy_grid_t, pose_xyt_t
from mbot.maps.mapfile import read_map
from mbot.messages import grid_from_msg
from mbot.testkit.livebus import Listener

LOG = REPO / "logs" / "obstacle_slam_10mx10m_5cm.log"
WORLD = REPO / "logs" / "obstacle_slam_10mx10m_5cm.map"


def _walls_found(slam_map, world) -> tuple[float, float]:
    """(fraction of SLAM-occupied cells that lie on or next to a world wall, fraction of seen world walls)."""
    walls = world.cells > 0
    near_wall = walls.copy()
    for dj, di in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        near_wall |= np.roll(walls, (dj, di), axis=(0, 1))
    i0, j0 = world.cell_of(slam_map.origin_x_m + 1e-6, slam_map.origin_y_m + 1e-6)
    occupied = np.zeros_like(walls)
    h, w = slam_map.height, slam_map.width
    occupied[j0:j0 + h, i0:i0 + w] = slam_map.cells[: walls.shape[0] - j0, : walls.shape[1] - i0] > 0
    precision = (occupied & near_wall).sum() / max(1, occupied.sum())
    return float(precision), int(occupied.sum())


def test_mapping_only_builds_the_map_from_the_logs_poses_over_real_lcm(lcm_url, children):
    listener = Listener(lcm_url, "SLAM_.*")
    # the 42 s log plays in 5.3 s (mapping only keeps up with 56 scans a second); the last map goes out within a
    # second after it
    status = children.slam_behind_logplayer(listener, lcm_url, LOG, 8, ["--mapping-only"],
                                            lambda player: player.poll() is not None, 120, linger_s=1.5)
    assert status == 0
    maps = [occupancy_grid_t.decode(d) for d in listener.on("SLAM_MAP")]
    poses = [pose_xyt_t.decode(d) for d in listener.on("SLAM_POSE")]
    assert len(maps) >= 2  # about 1 Hz of wall-clock time while the 42 s log plays in 5.3 s
    assert len(poses) > 250  # one per scan (296 in the log)
    precision, occupied = _walls_found(grid_from_msg(maps[-1]), read_map(WORLD))
    assert occupied > 300 and precision > 0.97
