"""Faults for the simulated stack, by name: a process killed and restarted, a channel silent or frozen, utimes
jumping, messages lost. `mbot mission --fault NAME[:START[:DURATION[:SIZE]]]` runs a mission with them."""

from __future__ import annotations

import argparse
import math
import random
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol

from lcmtypes import lidar_t, odometry_t, pose_xyt_t
from mbot import channels
from mbot.runtime import SimRunner

# What each channel a fault rewrites carries (the fields a fault changes: utime, and a scan's beam times).
_TYPES = {channels.ODOMETRY: odometry_t, channels.LIDAR: lidar_t, channels.TRUE_POSE: pose_xyt_t}
# Stamped by the robot's clock; TRUE_POSE moves with them, as the mission pairs SLAM poses with it by utime.
SENSOR_CHANNELS = (channels.ODOMETRY, channels.LIDAR, channels.TRUE_POSE)


class Restartable(Protocol):
    """A process that a fault can kill (no stop, no last words) and start again."""

    def kill(self) -> None: ...

    def restart(self) -> None: ...


@dataclass(frozen=True)
class Window:
    """From `start_us` (inclusive) to `end_us` (exclusive), simulated time."""

    start_us: int
    end_us: int

    def __contains__(self, utime: int) -> bool:
        return self.start_us <= utime < self.end_us


class Silence:
    """Withholds every message of `names` published in the window (a sensor or process gone quiet)."""

    def __init__(self, names: Iterable[str], window: Window) -> None:
        self.names, self.window = frozenset(names), window

    def __call__(self, channel: str, data: bytes, now_us: int) -> bytes | None:
        return None if channel in self.names and now_us in self.window else data


class Loss:
    """Withholds each message published in the window with `probability` (a lossy network), seeded."""

    def __init__(self, probability: float, window: Window, seed: int = 0) -> None:
        self.probability, self.window = probability, window
        self._rng = random.Random(seed)

    def __call__(self, channel: str, data: bytes, now_us: int) -> bytes | None:
        return None if now_us in self.window and self._rng.random() < self.probability else data


class Freeze:
    """Messages of a pose channel keep coming in the window, with fresh utimes, but every one carries the
    pose of the last message before it (encoders or odometry stuck)."""

    def __init__(self, channel: str, window: Window) -> None:
        self.channel, self.window = channel, window
        self._type = _TYPES[channel]
        self._held: bytes | None = None

    def __call__(self, channel: str, data: bytes, now_us: int) -> bytes | None:
        if channel != self.channel:
            return data
        if now_us not in self.window or self._held is None:
            self._held = data
            return data
        held = self._type.decode(self._held)
        held.utime = self._type.decode(data).utime
        return held.encode()


class UtimeShift:
    """Moves the utimes (and a scan's beam times) of `names` by `offset_us` in the window: a clock stepped."""

    def __init__(self, names: Iterable[str], offset_us: int, window: Window) -> None:
        self.names, self.offset_us, self.window = frozenset(names), int(offset_us), window

    def __call__(self, channel: str, data: bytes, now_us: int) -> bytes | None:
        if channel not in self.names or now_us not in self.window:
            return data
        msg = _TYPES[channel].decode(data)
        msg.utime += self.offset_us
        if isinstance(msg, lidar_t):
            msg.times = [t + self.offset_us for t in msg.times]
        return msg.encode()


@dataclass(frozen=True)
class FaultKind:
    what: str            # {size} stands for the size
    start_s: float       # defaults, simulated seconds after the mission starts
    duration_s: float
    size: float | None = None    # the jump in seconds, the share of messages lost; None: no size


KINDS = {
    "slam-kill": FaultKind("SLAM killed (no stop, no last save) and restarted, resuming from its autosave", 12.0, 3.0),
    "lidar-silent": FaultKind("no LIDAR scans", 12.0, 2.0),
    "odometry-silent": FaultKind("no ODOMETRY", 12.0, 3.0),
    "odometry-frozen": FaultKind("ODOMETRY keeps coming with the pose it had when the fault began", 12.0, 3.0),
    "message-loss": FaultKind("a share {size} of the messages on every channel lost", 0.0, math.inf, 0.1),
    "utime-back": FaultKind(f"utimes of {', '.join(SENSOR_CHANNELS)} {{size}} s back", 12.0, 5.0, 2.0),
    "utime-forward": FaultKind(f"utimes of {', '.join(SENSOR_CHANNELS)} {{size}} s ahead", 12.0, 5.0, 2.0),
}


@dataclass(frozen=True)
class FaultSpec:
    """One fault: its kind (a key of `KINDS`), from `start_s` after the mission starts, for `duration_s`,
    of `size` (None: the kind's default)."""

    kind: str
    start_s: float
    duration_s: float
    size: float | None = None

    def __post_init__(self) -> None:
        kind = KINDS.get(self.kind)
        if kind is None:
            raise ValueError(f"unknown fault '{self.kind}'")
        if not (self.start_s >= 0 and self.duration_s > 0):
            raise ValueError("a fault starts at 0 s or later and lasts a positive time")
        if self.size is not None and (kind.size is None or not math.isfinite(self.size) or self.size <= 0
                                      or (self.kind == "message-loss" and self.size >= 1)):
            raise ValueError(f"{self.kind} takes no size" if kind.size is None else
                             f"{self.kind}: size must be a positive number" +
                             (" below 1" if self.kind == "message-loss" else ""))
        if self.size is None and kind.size is not None:
            object.__setattr__(self, "size", kind.size)

    def __str__(self) -> str:
        size = "" if self.size is None else f":{self.size:g}"
        return f"{self.kind}:{self.start_s:g}:{self.duration_s:g}{size}"

    def window(self, t0_us: int) -> Window:
        start = t0_us + round(self.start_s * 1e6)
        end = start + round(self.duration_s * 1e6) if math.isfinite(self.duration_s) else 2 ** 62
        return Window(start, end)


def parse_fault(text: str) -> FaultSpec:
    """argparse type: NAME[:START[:DURATION[:SIZE]]] (seconds; SIZE: the kind's); omitted parts take the kind's
    defaults."""
    name, *numbers = text.split(":")
    kind = KINDS.get(name)
    if kind is None:
        raise argparse.ArgumentTypeError(f"unknown fault '{name}' (one of {', '.join(KINDS)})")
    if len(numbers) > 3:
        raise argparse.ArgumentTypeError(f"'{text}' is not NAME[:START[:DURATION[:SIZE]]]")
    try:
        values = [float(v) for v in numbers]
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}': START, DURATION and SIZE are numbers") from None
    try:
        return FaultSpec(name, *values, *(kind.start_s, kind.duration_s, None)[len(values):])
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"'{text}': {err}") from None


def describe(name: str) -> str:
    """One line on a fault kind and its defaults, for help texts."""
    kind = KINDS[name]
    size = "" if kind.size is None else f", size {kind.size:g}"
    return f"{name}: {kind.what.format(size='SIZE')} (default from {kind.start_s:g} s for {kind.duration_s:g} s{size})"


def install(spec: FaultSpec, runner: SimRunner, t0_us: int, slam: Restartable | None = None, seed: int = 0) -> None:
    """Arrange the fault on the runner, timed from `t0_us`; `slam` is what slam-kill kills and restarts."""
    window = spec.window(t0_us)
    if spec.kind == "slam-kill":
        if slam is None:
            raise ValueError("slam-kill needs the SLAM process to kill")
        runner.call_at(window.start_us, slam.kill)
        runner.call_at(window.end_us, slam.restart)
    elif spec.kind == "lidar-silent":
        runner.add_filter(Silence([channels.LIDAR], window))
    elif spec.kind == "odometry-silent":
        runner.add_filter(Silence([channels.ODOMETRY], window))
    elif spec.kind == "odometry-frozen":
        runner.add_filter(Freeze(channels.ODOMETRY, window))
    elif spec.kind == "message-loss":
        runner.add_filter(Loss(spec.size, window, seed))
    else:
        sign = 1 if spec.kind == "utime-forward" else -1
        runner.add_filter(UtimeShift(SENSOR_CHANNELS, round(sign * spec.size * 1e6), window))

