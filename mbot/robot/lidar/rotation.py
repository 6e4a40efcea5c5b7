"""One lidar rotation at a time: the driver's measurement nodes gathered into a LidarScan, with beam times fitted
to when their bytes arrived."""

from __future__ import annotations

import logging
import math

import numpy as np

from mbot.robot.lidar import protocol as rp
from mbot.scan import LidarScan

log = logging.getLogger("mbot.lidar")


class RotationAssembler:
    """Gathers nodes until a rotation ends (a start flag, or the angle coming round), then makes its scan.

    Rotations of fewer than `min_beams` (cut short by a stall) or more than `max_beams` (a stalled head whose
    angle never comes round) are dropped and counted in `stats.dropped_rotations`; `stats` is the driver's.
    `node_us` is how long one node takes on the line, in microseconds.
    """

    def __init__(self, stats, min_beams: int, max_beams: int, node_us: float) -> None:
        self.stats = stats
        self.min_beams = min_beams
        self.max_beams = max_beams
        self.node_us = node_us
        self.beams: list[tuple[float, float, int, float]] | None = None   # angle, mm, quality, arrival us
        self._last_angle: float | None = None
        self._stalled = False              # a rotation too long was dropped since the last scan

    def reset(self, forget_angle: bool = False) -> None:
        """Drop the rotation under way (the stream broke off); with `forget_angle`, a new stream begins."""
        self.beams = None
        if forget_angle:
            self._last_angle = None

    def add(self, node: rp.ScanNode, arrival_us: float) -> LidarScan | None:
        """One node, received no later than `arrival_us`; the scan of the rotation it ends, if any."""
        self.stats.nodes += 1
        boundary = node.start or (self._last_angle is not None and node.angle_deg < self._last_angle - 180.0)
        self._last_angle = node.angle_deg
        scan = None
        if boundary:
            if self.beams is not None:
                if len(self.beams) >= self.min_beams:
                    scan = self._finish(self.beams)
                else:
                    self.stats.dropped_rotations += 1
            self.beams = []
        if self.beams is not None:
            if len(self.beams) >= self.max_beams:
                self.stats.dropped_rotations += 1
                if not self._stalled:
                    log.warning("a rotation of more than %d beams (a stalled head?) dropped", self.max_beams)
                self._stalled = True
                self.beams = []
            self.beams.append((node.angle_deg, node.distance_mm, node.quality, arrival_us))
        return scan

    def _finish(self, beams: list[tuple[float, float, int, float]]) -> LidarScan:
        angles, mm, quality, arrival = (np.array(col, np.float64) for col in zip(*beams))
        angles = np.unwrap(np.radians(angles))             # a rotation's angles grow from ~0 toward 2 pi
        # The bytes of each node arrived no later than estimated; the head turns steadily: fit a line in angle
        # and lower it onto the earliest-looking nodes, then take off one node's time on the line.
        if len(angles) >= 3 and np.ptp(angles) > 0.5:
            slope, offset = np.polyfit(angles, arrival, 1)
            fitted = offset + slope * angles
            times = fitted + np.min(arrival - fitted)
        else:
            times = arrival
        times = np.round(times - self.node_us).astype(np.int64)
        self.stats.scans += 1
        self._stalled = False
        return LidarScan(int(times[-1]), (mm / 1000.0).astype(np.float32),
                         np.mod(angles, 2 * math.pi).astype(np.float32), times, quality.astype(np.float32))
