"""The goal the robot drives to and the path to it: paths out through the courier (a stop is a path of one
pose, the robot's), following one, and checking the rest of it on a newer map (`explore.path_check`)."""

from __future__ import annotations

from dataclasses import dataclass

from explore.courier import PathCourier
from explore.frontiers import Frontier
from explore.path_check import first_unsafe_m, path_ahead
from explore.states import Command, ExplorerStats
from mbot.geometry import Pose
from mbot.motion.handover import stop_path
from planner.distance import DistanceGrid


@dataclass
class Goal:
    """Where the robot is driving: a frontier (or home when `frontier` is None), and the path to it."""

    pose: Pose
    frontier: Frontier | None
    path: list[Pose] | None = None
    path_utime: int = 0
    segment: int = 0


class Navigator:
    """Holds the `goal`; appends the paths it sends to `commands` and counts them in `stats`."""

    def __init__(self, courier: PathCourier, commands: list[Command], stats: ExplorerStats) -> None:
        self.courier = courier
        self.commands = commands
        self.stats = stats
        self.goal: Goal | None = None

    def send(self, path: list[Pose], now_us: int) -> int:
        """Send `path`; its utime."""
        command = self.courier.send(path, now_us)
        self.commands.append(command)
        self.stats.paths_sent += 1
        return command.utime

    def resend(self, now_us: int) -> str:
        """Send the last path again when due; why the courier gave up, or ""."""
        command = self.courier.resend(now_us)
        if command is not None:
            self.stats.resends += 1
            self.commands.append(command)
        return self.courier.failure

    def stop(self, here: Pose, now_us: int) -> None:
        """A path of one pose, `here` (the robot's): the motion controller stops. The goal is kept, its path
        dropped."""
        self.send(stop_path(here, now_us), now_us)
        self.stats.stops += 1
        if self.goal is not None:
            self.goal.path = None

    def follow(self, goal: Goal, path: list[Pose], now_us: int) -> None:
        goal.path, goal.segment = path, 0
        goal.path_utime = self.send(path, now_us)
        self.goal = goal

    def following(self, path_utime: int) -> bool:
        """Whether `path_utime` is the path to the current goal."""
        return self.goal is not None and self.goal.path is not None and path_utime == self.goal.path_utime

    def unsafe_ahead_m(self, pose: Pose, distances: DistanceGrid, radius_m: float) -> float | None:
        """Metres ahead of `pose` where the rest of the path first comes within `radius_m` of an obstacle
        of `distances`' map, or None when it is safe."""
        goal = self.goal
        assert goal is not None and goal.path is not None
        goal.segment, ahead = path_ahead(goal.path, pose.x, pose.y, goal.segment)
        if distances.distance_at(ahead[0].x, ahead[0].y) <= radius_m:
            ahead = ahead[1:]  # the robot is off the safe space already: judge the way out from the next pose
        return first_unsafe_m(ahead, distances, radius_m)
