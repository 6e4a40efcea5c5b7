"""Who drives the motors: the motion controller while it has a path; a direct driver (exploration's recovery
manoeuvres, the localization driver, teleop) only after it has stopped the controller and the controller has
fallen silent. The hand-over's times and the stop request are defined here once."""

from __future__ import annotations

from dataclasses import dataclass

from mbot.geometry import Pose


@dataclass(frozen=True)
class Handover:
    """`stop_hold_s`: after a stop the motion controller sends zero commands this long, then sends nothing;
    `margin_s`: a direct driver waits this much longer before its first command (the controller's last zero
    may still be on its way)."""

    stop_hold_s: float = 0.5
    margin_s: float = 0.1

    @property
    def controller_silent_after_s(self) -> float:
        """Seconds after a stop request from which the controller sends no more commands."""
        return self.stop_hold_s + self.margin_s


def stop_path(here: Pose, utime: int) -> list[Pose]:
    """The stop request for the motion controller: a CONTROLLER_PATH of the robot's own pose alone (a path of
    length 1 means "no path", SPEC section 1). The controller stops on the length; the pose tells a viewer
    where the robot stood."""
    return [Pose(here.x, here.y, here.theta, utime)]
