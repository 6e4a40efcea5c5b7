"""The Pi's clock for the firmware: a timestamp on MBOT_TIMESYNC every second, so board utimes become Pi time."""

from __future__ import annotations

from collections.abc import Iterable

from mbot import channels
from mbot.messages import timestamp_to_msg
from mbot.runtime import Node, Timer


class TimesyncNode(Node):
    name = "timesync"

    def __init__(self, period_s: float = 1.0) -> None:
        super().__init__()
        self.period_s = period_s

    def timers(self) -> Iterable[Timer]:
        return (Timer(self.period_s, self.tick),)

    def start(self) -> None:
        self.tick()

    def tick(self) -> None:
        self.publish(channels.MBOT_TIMESYNC, timestamp_to_msg(self.now_us()))
