"""`mbot logplayer`: replay an LCM log onto live LCM in real time or at a chosen speed, with keyboard control."""

from __future__ import annotations

import argparse
import os
import re
import select
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

import lcm

from mbot.cli import add_lcm_arguments, positive_float
from mbot.errors import UserError
from mbot.runtime.live import resolve_lcm_url
from mbot.runtime.logfeed import LogReader

PublishFn = Callable[[str, bytes], None]


@dataclass(frozen=True)
class PlaybackParams:
    """What to replay and how fast.

    `include`/`exclude` are regular expressions matched against the whole channel name (as LCM matches
    subscriptions and `lcm-logplayer --regexp`). Timing follows every event of the log, filtered or not, so
    a filter never changes when the kept events go out.
    """

    speed: float = 1.0            # 2 plays twice as fast
    include: str | None = None
    exclude: str | None = None
    start_s: float = 0.0          # begin at this log time, in seconds after the log's first event
    loop: bool = False
    paused: bool = False          # begin paused (step with 's')


@dataclass
class PlaybackResult:
    """What a replay did: events published, passes over the log, and whether the user quit."""

    published: int = 0
    passes: int = 0
    quit: bool = False


class KeySource:
    """No keyboard: waiting just sleeps."""

    def wait(self, timeout_s: float) -> str | None:
        """Wait up to `timeout_s` seconds for a key; the key typed, or None."""
        time.sleep(max(0.0, timeout_s))
        return None


class TerminalKeys(KeySource):
    """Single key presses from a terminal on stdin, without Enter or echo, restored on close."""

    def __init__(self, stream=None) -> None:
        import termios
        import tty

        self._stream = stream or sys.stdin
        self._fd = self._stream.fileno()
        self._saved = termios.tcgetattr(self._fd)
        tty.setcbreak(self._fd)

    def wait(self, timeout_s: float) -> str | None:
        readable, _, _ = select.select([self._fd], [], [], max(0.0, timeout_s))
        if not readable:
            return None
        data = os.read(self._fd, 1)
        return data.decode("ascii", "replace") if data else None

    def close(self) -> None:
        import termios

        termios.tcsetattr(self._fd, termios.TCSADRAIN, self._saved)


class Player:
    """Publishes a log's events at their recorded pace divided by the speed; space pauses, 's' steps, 'q' quits.

    `clock` is in seconds and `keys.wait` is the only way it waits, so tests replace both with a simulated
    clock. `progress(line)` is called at most every `progress_period_s` with a one-line report.
    """

    def __init__(self, path: str, params: PlaybackParams, publish: PublishFn, keys: KeySource | None = None,
                 clock: Callable[[], float] = time.monotonic, progress: Callable[[str], None] | None = None,
                 progress_period_s: float = 0.25) -> None:
        self.path, self.params, self.publish = path, params, publish
        self.keys = keys or KeySource()
        self.clock = clock
        self.progress = progress
        self.progress_period_s = progress_period_s
        self._include = _compile(params.include, "include")
        self._exclude = _compile(params.exclude, "exclude")
        self.paused = params.paused
        self.result = PlaybackResult()
        self._last_report = -float("inf")
        self._fraction = 0.0
        self._log_time_s = 0.0
        self._channels_seen: set[str] = set()
        self._anchor: tuple[float, int] | None = None
        self._paused_utime = 0  # the log time at which playback paused

    def wanted(self, channel: str) -> bool:
        return ((self._include is None or self._include.fullmatch(channel) is not None)
                and (self._exclude is None or self._exclude.fullmatch(channel) is None))

    def run(self) -> PlaybackResult:
        """Play the log (again and again with `loop`) until its end, or until the user quits."""
        while not self.result.quit:
            published = self._play_once()
            self.result.passes += 1
            if published == 0:
                if self.result.passes == 1 and not self.result.quit:
                    self._nothing_played()
                break
            if not self.params.loop:
                break
        self._report(force=True)
        return self.result

    def _play_once(self) -> int:
        reader = LogReader(self.path, progress=self._on_fraction)
        published = 0
        first_utime = None
        self._anchor = None  # (clock s, log utime) that map onto each other, set at the first event played
        for event in reader:
            if first_utime is None:
                first_utime = event.utime
            self._channels_seen.add(event.channel)
            self._log_time_s = (event.utime - first_utime) / 1e6
            if self._log_time_s < self.params.start_s:
                continue
            if self._anchor is None:  # the start point of the log plays now
                self._paused_utime = first_utime + round(self.params.start_s * 1e6)
                self._anchor = (self.clock(), self._paused_utime)
            if not self.wanted(event.channel):
                continue
            if not self._wait_for(event.utime):
                return published
            self.publish(event.channel, event.data)
            published += 1
            self.result.published += 1
            self._report()
        if first_utime is None:
            raise UserError(f"{self.path}: no LCM events in this file (is it an LCM log?)")
        return published

    def _wait_for(self, utime: int) -> bool:
        """Wait until the event at `utime` is due, serving keys meanwhile; False when the user quits."""
        while True:
            now = self.clock()
            wall0, utime0 = self._anchor
            due = wall0 + (utime - utime0) / 1e6 / self.params.speed
            if not self.paused and now >= due:
                return True
            key = self.keys.wait(self.progress_period_s if self.paused else min(due - now, self.progress_period_s))
            if key == "q":
                self.result.quit = True
                return False
            if key == " " and self.paused:  # resume where we paused: later events keep their delays
                self.paused = False
                self._anchor = (self.clock(), self._paused_utime)
            elif key in (" ", "s") and not self.paused:
                self._pause()
            elif key == "s":
                self._anchor = (self.clock(), utime)
                self._paused_utime = utime
                return True
            self._report()

    def _pause(self) -> None:
        """Pause; remember the log time reached, so that resuming goes on from there."""
        wall0, utime0 = self._anchor
        self._paused_utime = utime0 + round(max(0.0, self.clock() - wall0) * 1e6 * self.params.speed)
        self.paused = True

    def _on_fraction(self, fraction: float) -> None:
        self._fraction = fraction

    def _report(self, force: bool = False) -> None:
        if self.progress is None:
            return
        now = self.clock()
        if not force and now - self._last_report < self.progress_period_s:
            return
        self._last_report = now
        state = " [paused: space resumes, s steps, q quits]" if self.paused else ""
        self.progress(f"{self._log_time_s:8.2f} s  {100 * self._fraction:5.1f}% of the file  "
                      f"{self.result.published} events  x{self.params.speed:g}"
                      f"{f'  pass {self.result.passes + 1}' if self.params.loop and not force else ''}{state}")

    def _nothing_played(self) -> None:
        if self._log_time_s < self.params.start_s:
            raise UserError(f"--start {self.params.start_s:g} s is past the end of {self.path} "
                            f"({self._log_time_s:.2f} s long)")
        raise UserError(f"no event of {self.path} on a channel matching the filter "
                        f"(its channels: {', '.join(sorted(self._channels_seen))})")


def _compile(pattern: str | None, option: str) -> re.Pattern | None:
    if pattern is None:
        return None
    try:
        return re.compile(pattern)
    except re.error as err:
        raise UserError(f"--{option} '{pattern}' is not a valid regular expression: {err}") from None


def non_negative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not 0 <= value < float("inf"):
        raise argparse.ArgumentTypeError(f"{text} is not a finite number >= 0")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log_file", metavar="FILE", help="an LCM log file")
    parser.add_argument("-s", "--speed", type=positive_float, default=1.0,
                        help="playback speed multiplier (default 1: real time)")
    parser.add_argument("-e", "--regexp", "--include", dest="include", metavar="REGEX",
                        help="play only channels whose whole name matches (as lcm-logplayer --regexp)")
    parser.add_argument("-x", "--exclude", metavar="REGEX", help="never play channels whose whole name matches")
    parser.add_argument("--start", type=non_negative_float, default=0.0, metavar="SECONDS",
                        help="begin this many seconds after the log's first event")
    parser.add_argument("--loop", action="store_true", help="start over at the end, until stopped")
    parser.add_argument("--paused", action="store_true", help="begin paused (keyboard: 's' steps one event)")
    add_lcm_arguments(parser)
    parser.epilog = ("Keys when stdin is a terminal: space pauses and resumes, 's' steps one event while "
                     "paused, 'q' quits.")


def _exit_on_sigterm(_signum, _frame) -> None:
    raise SystemExit(143)  # unwinds, so that the terminal's settings are restored


def run(args: argparse.Namespace) -> int:
    params = PlaybackParams(args.speed, args.include, args.exclude, args.start, args.loop, args.paused)
    url = resolve_lcm_url(args.lcm_url)
    try:
        lc = lcm.LCM(url)
    except Exception as err:  # lcm raises a bare RuntimeError/OSError for a bad URL
        raise UserError(f"cannot open LCM at '{url}': {err}") from None
    prefix = args.channel_prefix
    keys = TerminalKeys() if sys.stdin.isatty() else KeySource()
    on_tty = sys.stderr.isatty()
    if isinstance(keys, TerminalKeys):
        print("keys: space pauses and resumes, s steps one event, q quits", file=sys.stderr, flush=True)
    show = None if args.quiet else _progress_printer(on_tty)
    signal.signal(signal.SIGTERM, _exit_on_sigterm)
    player = Player(args.log_file, params, lambda channel, data: lc.publish(prefix + channel, data), keys,
                    progress=show, progress_period_s=0.25 if on_tty else 5.0)
    try:
        result = player.run()
    finally:
        if isinstance(keys, TerminalKeys):
            keys.close()
        if show is not None and on_tty:
            sys.stderr.write("\n")
    if not args.quiet:
        print(f"published {result.published} events in {result.passes} pass(es)"
              f"{' (quit)' if result.quit else ''}", file=sys.stderr)
    return 0


def _progress_printer(on_tty: bool) -> Callable[[str], None]:
    """One line rewritten in place on a terminal, a line now and then otherwise."""
    def show(line: str) -> None:
        sys.stderr.write(f"\r{line}\x1b[K" if on_tty else line + "\n")
        sys.stderr.flush()
    return show
