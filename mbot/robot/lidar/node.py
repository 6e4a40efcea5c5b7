"""The lidar node: polls the RPLidar driver on a timer and publishes each rotation on LIDAR."""

from __future__ import annotations

from collections.abc import Iterable

from mbot import channels
from mbot.robot.lidar.driver import RplidarDriver
from mbot.messages import scan_to_msg
from mbot.runtime import Node, Timer


class LidarNode(Node):
    """Publishes one lidar_t per rotation. The driver's port is non-blocking, so each poll returns at once;
    polling every 5 ms keeps the kernel's receive buffer far from full at 115200 baud."""

    name = "lidar"

    def __init__(self, driver: RplidarDriver, poll_period_s: float = 0.005) -> None:
        super().__init__()
        self.driver = driver
        self.poll_period_s = poll_period_s

    def timers(self) -> Iterable[Timer]:
        return (Timer(self.poll_period_s, self._poll),)

    def start(self) -> None:
        self.driver.start(self.now_us())

    def stop(self) -> None:
        self.driver.close()
        stats = self.driver.stats
        self.log.info("stopped after %d scans (%d nodes, %d resyncs, %d silences, %d port failures)", stats.scans,
                      stats.nodes, self.driver.nodes.resyncs, stats.silences, stats.port_failures)

    def _poll(self) -> None:
        for scan in self.driver.poll(self.now_us()):
            self.publish(channels.LIDAR, scan_to_msg(scan))
