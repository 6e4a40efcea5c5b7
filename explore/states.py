"""What exploration reports and asks for: its states and statuses (exploration_status_t), the commands the
state machine hands its node, and its counters."""

from __future__ import annotations

import enum
from dataclasses import dataclass

from mbot.geometry import Pose


class State(enum.IntEnum):
    """exploration_status_t's STATE_ values. INCOMPLETE_EXPLORATION: home again, with frontiers given up."""

    INITIALIZING = 0
    EXPLORING_MAP = 1
    RETURNING_HOME = 2
    COMPLETED_EXPLORATION = 3
    FAILED_EXPLORATION = 4
    INCOMPLETE_EXPLORATION = 5


class Status(enum.IntEnum):
    """exploration_status_t's STATUS_ values."""

    IN_PROGRESS = 0
    COMPLETE = 1
    FAILED = 2


TERMINAL = (State.COMPLETED_EXPLORATION, State.FAILED_EXPLORATION, State.INCOMPLETE_EXPLORATION)


@dataclass(frozen=True)
class SendPath:
    """Publish `path` on CONTROLLER_PATH with this utime (a re-send keeps the utime)."""

    path: tuple[Pose, ...]
    utime: int


@dataclass(frozen=True)
class Drive:
    """Publish a motor command (m/s, rad/s)."""

    v_mps: float
    w_radps: float


@dataclass(frozen=True)
class Report:
    """Publish an exploration status."""

    state: State
    status: Status


Command = SendPath | Drive | Report


@dataclass
class ExplorerStats:
    paths_sent: int = 0
    resends: int = 0
    targets_chosen: int = 0
    targets_reached: int = 0
    targets_vanished: int = 0
    plans: int = 0
    unsafe_paths: int = 0
    stops: int = 0
    frontier_failures: int = 0
    no_progress: int = 0
    back_offs: int = 0
    rotations: int = 0
    stale_stops: int = 0
    retries: int = 0              # frontiers given up, then tried again (the map around them changed, or another side)
