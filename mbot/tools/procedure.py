"""A calibration procedure: a node that drives a Board directly on a timer until it is done."""

from __future__ import annotations

from collections.abc import Callable, Iterable

from mbot.robot.board import Board
from mbot.runtime import Node, Timer


class BoardProcedure(Node):
    """Subclasses implement `tick()` and call `finish()` at the end; the motors are stopped then, and when
    the runner stops. `on_done()` (e.g. a live runner's `request_stop`) is called once finished."""

    def __init__(self, board: Board, rate_hz: float, on_done: Callable[[], None] | None = None) -> None:
        super().__init__()
        self.board = board
        self.rate_hz = rate_hz
        self.on_done = on_done
        self.done = False

    def timers(self) -> Iterable[Timer]:
        return (Timer(1.0 / self.rate_hz, self._tick),)

    def stop(self) -> None:
        self.board.set_duty(0.0, 0.0)

    def tick(self) -> None:
        raise NotImplementedError

    def finish(self) -> None:
        self.board.set_duty(0.0, 0.0)
        self.done = True
        if self.on_done is not None:
            self.on_done()

    def _tick(self) -> None:
        if not self.done:
            self.tick()
