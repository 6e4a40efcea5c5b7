"""`mbot botgui`: the live viewer window, or a headless snapshot of what arrives on LCM (`--snapshot`)."""

from __future__ import annotations

import argparse
import logging
import os
import signal
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from mbot.cli import add_lcm_arguments, output_file, positive_float
from mbot.errors import UserError
from mbot.runtime import LiveRunner
from mbot.runtime.live import wall_clock_us
from mbot.scan import RPLIDAR_MAX_RANGE_M

if TYPE_CHECKING:  # the viewer's modules load matplotlib: imported where they are used, not for --help
    from botgui.node import ViewerNode
    from botgui.viewer import Viewer

log = logging.getLogger("mbot.botgui")

PUMP_PERIOD_S = 0.02     # the GUI timer handles LCM this often
MAX_EVENTS_PER_PUMP = 500  # so that a flood of messages cannot freeze the window


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--snapshot", metavar="PNG", type=output_file(),
                        help="no window: listen, then write one frame to this PNG and exit")
    parser.add_argument("--duration", type=positive_float, metavar="S",
                        help="with --snapshot: listen this many seconds (default: until the first map)")
    parser.add_argument("--timeout", type=positive_float, default=30.0, metavar="S",
                        help="with --snapshot and no --duration: give up waiting for a map after S s (default 30)")
    parser.add_argument("--fps", type=positive_float, default=10.0, help="window frames per second (default 10)")
    parser.add_argument("--max-range-m", type=positive_float, default=RPLIDAR_MAX_RANGE_M, metavar="M",
                        help="the lidar's maximum range: beams reading it are no-returns, drawn as no ray "
                             f"(default {RPLIDAR_MAX_RANGE_M:g}, the RPLidar A1's; the course simulator's is 8)")
    parser.add_argument("--save-dir", default=".", help="where the save key writes the map (default .)")
    add_lcm_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from botgui.node import ViewerNode
    from botgui.state import ViewerState

    node = ViewerNode(ViewerState())
    runner = LiveRunner([node], args.lcm_url, args.channel_prefix)
    if args.snapshot:
        return _snapshot(runner, node, args)
    return _window(runner, node, args)


def pump(runner: LiveRunner) -> int:
    """Handle what is due and waiting on LCM without blocking; returns how many events ran."""
    count = 0
    while count < MAX_EVENTS_PER_PUMP and runner.step(0.0):
        count += 1
    return count


def frame_ticker(runner: LiveRunner, viewer: Viewer, fps: float) -> Callable[[], None]:
    """The GUI timer's callback: handle LCM (messages and node timers), then draw a frame if one is due."""
    frame_period_us = round(1e6 / fps)
    last_frame_us = 0

    def tick() -> None:
        nonlocal last_frame_us
        pump(runner)
        now = wall_clock_us()
        if now - last_frame_us >= frame_period_us:
            last_frame_us = now
            viewer.update(now)
            viewer.draw()

    return tick


def _snapshot(runner: LiveRunner, node: ViewerNode, args: argparse.Namespace) -> int:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from botgui.render import RenderParams
    from botgui.viewer import Viewer

    params = RenderParams(max_range_m=args.max_range_m)
    figure = Figure(figsize=params.figure_size_in, dpi=params.dpi)
    FigureCanvasAgg(figure)
    viewer = Viewer(figure, node, args.save_dir, params)
    runner.open()
    try:
        start = wall_clock_us()
        end = start + round((args.duration or args.timeout) * 1e6)
        while (now := wall_clock_us()) < end:
            if args.duration is None and node.state.grid is not None:
                pump(runner)  # take what arrived with the map too
                break
            runner.step(min(0.05, (end - now) / 1e6))
        if node.state.grid is None:
            log.warning("no map arrived on SLAM_MAP; the snapshot shows no map")
        viewer.update(wall_clock_us())
        try:
            Path(args.snapshot).parent.mkdir(parents=True, exist_ok=True)
            figure.savefig(args.snapshot)
        except (OSError, ValueError) as err:
            raise UserError(f"cannot write {args.snapshot}: {err}") from None
    finally:
        runner.close()
    counts = node.state.activity.counts
    log.info("wrote %s after %s", args.snapshot, ", ".join(f"{n} {ch}" for ch, n in sorted(counts.items())) or
             "no messages")
    return 0


def _window(runner: LiveRunner, node: ViewerNode, args: argparse.Namespace) -> int:
    import matplotlib

    import matplotlib.pyplot as plt

    from botgui.render import RenderParams
    from botgui.viewer import Viewer

    _release_default_keys(matplotlib.rcParams)
    params = RenderParams(max_range_m=args.max_range_m)
    # Without a display matplotlib picks a non-interactive canvas, or, when a GUI backend was asked for and the
    # display cannot be reached, either falls back to one or refuses (ImportError), depending on what is loaded.
    try:
        figure = plt.figure("BotGUI", figsize=params.figure_size_in, dpi=params.dpi)
    except ImportError:
        figure = None
    if figure is None or figure.canvas.required_interactive_framework is None:
        raise UserError(f"no display for a window (DISPLAY {os.environ.get('DISPLAY', 'not set')}, matplotlib "
                        f"backend {matplotlib.get_backend()}); use --snapshot PNG to render headlessly")
    viewer = Viewer(figure, node, args.save_dir, params)
    viewer.connect()
    tick = frame_ticker(runner, viewer, args.fps)
    # GUI main loops swallow exceptions from callbacks, so Ctrl-C and SIGTERM close the window instead
    stop_requested = []
    previous = {sig: signal.signal(sig, lambda *_: stop_requested.append(True))
                for sig in (signal.SIGINT, signal.SIGTERM)}

    def on_timer() -> None:
        if stop_requested:
            plt.close(figure)
        else:
            tick()

    runner.open()
    try:
        timer = figure.canvas.new_timer(interval=round(PUMP_PERIOD_S * 1000))
        timer.add_callback(on_timer)
        timer.start()
        plt.show()
    finally:
        runner.close()  # a stop command goes out if the keyboard was driving
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0


def _release_default_keys(rc) -> None:
    """Take the viewer's keys away from matplotlib's default shortcuts ('l' log scale, 's' save, ...)."""
    from botgui.viewer import KEY_ACTIONS

    ours = set(KEY_ACTIONS)
    for name in [n for n in rc if n.startswith("keymap.")]:
        rc[name] = [key for key in rc[name] if key not in ours]
