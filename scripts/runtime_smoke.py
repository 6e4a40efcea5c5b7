"""Smoke of the runtime: two nodes on the simulated bus for 10 simulated seconds, recorded and read back."""

from __future__ import annotations

import sys
from pathlib import Path

import lcm

from lcmtypes import timestamp_t
from mbot.runtime import Node, SimRunner, Subscription, Timer


class Clock(Node):
    name = "clock"

    def timers(self):
        return [Timer(0.5, self.tick)]

    def tick(self):
        msg = timestamp_t()
        msg.utime = self.now_us()
        self.publish("MBOT_TIMESYNC", msg)


class Counter(Node):
    name = "counter"

    def __init__(self):
        super().__init__()
        self.count = 0

    def subscriptions(self):
        return [Subscription("MBOT_TIMESYNC", timestamp_t, self.on_sync)]

    def on_sync(self, _msg):
        self.count += 1


def main(out_dir: str) -> int:
    path = Path(out_dir) / "runtime_smoke.log"
    path.parent.mkdir(parents=True, exist_ok=True)
    counter = Counter()
    with SimRunner([Clock(), counter], record=path) as sim:
        sim.run_for(10.0)
    events = list(lcm.EventLog(str(path), "r"))
    print(f"simulated 10 s: {counter.count} messages delivered, {len(events)} recorded in {path}")
    return 0 if counter.count == len(events) == 20 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "out"))
