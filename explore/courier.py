"""The path courier: sends each path on CONTROLLER_PATH with a fresh utime, and the latest again every
`confirm_timeout_s` until MSG_CONFIRM acknowledges it; after `max_sends` sends without one it gives up."""

from __future__ import annotations

from dataclasses import dataclass

from explore.checks import require_at_least_one, require_positive
from explore.states import SendPath
from mbot.geometry import Pose


@dataclass(frozen=True)
class CourierParams:
    confirm_timeout_s: float = 0.5        # wait this long for an acknowledgement before sending again
    max_sends: int = 20                   # sends of one path without an acknowledgement before giving up

    def __post_init__(self) -> None:
        require_positive(self, "confirm_timeout_s")
        require_at_least_one(self, "max_sends")


@dataclass
class _Outgoing:
    send: SendPath
    sends: int
    last_send_us: int
    confirmed: bool = False


class PathCourier:
    """`send` a path, `confirm` what MSG_CONFIRM acknowledges, call `resend` now and then; `failure` says
    why the courier gave up ("" while it has not)."""

    def __init__(self, params: CourierParams = CourierParams()) -> None:
        self.params = params
        self.failure = ""
        self._outgoing: _Outgoing | None = None
        self._last_utime = 0

    def send(self, path: list[Pose], now_us: int) -> SendPath:
        """The command sending `path`; its utime is `now_us`, or one more than the last one sent (unique)."""
        utime = max(now_us, self._last_utime + 1)
        self._last_utime = utime
        command = SendPath(tuple(path), utime)
        self._outgoing = _Outgoing(command, 1, now_us)
        return command

    def confirm(self, creation_time: int) -> bool:
        """True when `creation_time` acknowledges the latest path for the first time."""
        out = self._outgoing
        if out is None or out.confirmed or creation_time != out.send.utime:
            return False
        out.confirmed = True
        return True

    @property
    def confirmed(self) -> bool:
        """Whether the latest path was acknowledged."""
        return self._outgoing is not None and self._outgoing.confirmed

    def resend(self, now_us: int) -> SendPath | None:
        """The latest path again when its acknowledgement is overdue; None when none is due, or when the
        courier gives up (then `failure` says why)."""
        out = self._outgoing
        if out is None or out.confirmed or self.failure or \
                now_us - out.last_send_us < self.params.confirm_timeout_s * 1e6:
            return None
        if out.sends >= self.params.max_sends:
            self.failure = f"the motion controller acknowledged none of {out.sends} sends of a path on CONTROLLER_PATH"
            return None
        out.sends += 1
        out.last_send_us = now_us
        return out.send
