"""A live node process for the transport tests: answers PING with PONG and counts what it receives."""

from __future__ import annotations

import logging
import sys

from lcmtypes import pose_xyt_t, timestamp_t
from mbot.runtime import LiveRunner, Node, Subscription, Timer


class EchoNode(Node):
    name = "echo"

    def __init__(self):
        super().__init__()
        self.pings = 0

    def subscriptions(self):
        return [Subscription("PING", timestamp_t, self.on_ping)]

    def timers(self):
        return [Timer(0.05, self.heartbeat)]

    def on_ping(self, msg):
        self.pings += 1
        out = pose_xyt_t()
        out.utime, out.x = msg.utime, float(self.pings)
        self.publish("PONG", out)

    def heartbeat(self):
        out = timestamp_t()
        out.utime = self.now_us()
        self.publish("HEARTBEAT", out)

    def stop(self):
        print(f"stopped after {self.pings} pings", flush=True)


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, stream=sys.stdout, format="%(name)s %(levelname)s: %(message)s")
    LiveRunner([EchoNode()], lcm_url=sys.argv[1], channel_prefix=sys.argv[2] if len(sys.argv) > 2 else "").run()
