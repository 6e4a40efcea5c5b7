"""LiveRunner driven in steps from a caller's own loop (what the viewer's GUI timer does), on real LCM."""

from __future__ import annotations

import time

from lcmtypes import timestamp_t
from mbot.runtime import LiveRunner, Node, Subscription, Timer
from mbot.testkit.livebus import Listener


class Counter(Node):
    name = "counter"

    def __init__(self):
        super().__init__()
        self.pings, self.beats, self.stopped = [], 0, False

    def subscriptions(self):
        return [Subscription("PING", timestamp_t, lambda msg: self.pings.append(msg.utime))]

    def timers(self):
        return [Timer(0.01, self.beat)]

    def beat(self):
        self.beats += 1

    def stop(self):
        self.stopped = True


def test_open_step_close_delivers_messages_and_fires_timers(lcm_url):
    node = Counter()
    runner = LiveRunner([node], lcm_url)
    runner.open()
    listener = Listener(lcm_url)
    try:
        for k in range(3):
            msg = timestamp_t()
            msg.utime = k
            listener.publish("PING", msg)
        deadline = time.monotonic() + 10
        while (len(node.pings) < 3 or node.beats < 2) and time.monotonic() < deadline:
            runner.step(0.02)
        assert node.pings == [0, 1, 2] and node.beats >= 2
    finally:
        runner.close()
    assert node.stopped
