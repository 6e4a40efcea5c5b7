"""The process runtime: nodes, and the live, simulated and log-fed runners that host them."""

from mbot.runtime.node import Node, Subscription, Timer
from mbot.runtime.live import LiveRunner, resolve_lcm_url, DEFAULT_LCM_URL
from mbot.runtime.sim import SimRunner
from mbot.runtime.logfeed import feed_log

__all__ = ["Node", "Subscription", "Timer", "LiveRunner", "SimRunner", "feed_log", "resolve_lcm_url",
           "DEFAULT_LCM_URL"]
