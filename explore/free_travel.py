"""How far the robot can drive straight in each direction before its disc would touch a point of the scan."""

from __future__ import annotations

import numpy as np

from mbot.scan import RPLIDAR_MAX_RANGE_M, LidarScan


def scan_points(scan: LidarScan, min_range_m: float, max_range_m: float = RPLIDAR_MAX_RANGE_M) -> np.ndarray:
    """(n, 2) robot-frame end points (x forward, y left, metres) of the beams with a return beyond
    `min_range_m` and short of the lidar's `max_range_m` (a reading there is a no-return: nothing in the way);
    the RPLidar's angles grow clockwise, hence the minus sign."""
    valid = scan.returns_mask(min_range_m, max_range_m)
    r = scan.ranges_m[valid].astype(np.float64)
    angle = -scan.thetas_rad[valid].astype(np.float64)
    return np.column_stack((r * np.cos(angle), r * np.sin(angle)))


def free_travel(points: np.ndarray, headings_rad: np.ndarray, clearance_m: float, max_travel_m: float) -> np.ndarray:
    """(k,) distance in metres the robot can drive straight along each robot-frame heading before a disc of
    radius `clearance_m` around it touches one of `points` ((n, 2), robot frame), at most `max_travel_m`.

    A point at distance `along` ahead and `lateral` beside the line of travel is touched after
    along - sqrt(clearance^2 - lateral^2); points behind the robot never block. A point already inside the
    disc ahead of the robot gives 0.
    """
    headings_rad = np.asarray(headings_rad, np.float64)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"points must be (n, 2), got {points.shape}")
    ux, uy = np.cos(headings_rad)[:, None], np.sin(headings_rad)[:, None]
    along = ux * points[None, :, 0] + uy * points[None, :, 1]
    lateral = -uy * points[None, :, 0] + ux * points[None, :, 1]
    inside = np.abs(lateral) < clearance_m
    blocks = inside & (along > 0)
    contact = along - np.sqrt(np.where(inside, clearance_m ** 2 - lateral ** 2, 0.0))
    contact = np.where(blocks, np.maximum(contact, 0.0), np.inf)
    return np.minimum(contact.min(axis=1, initial=np.inf), max_travel_m)
