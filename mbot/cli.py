"""The `mbot` command: one subcommand per process or tool, each implemented in its own module."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import logging
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from types import ModuleType

from mbot.errors import UserError

# name -> (module defining add_arguments(parser) and run(args) -> int, one-line summary)
COMMANDS: dict[str, tuple[str, str]] = {
    "sim": ("mbot.robot.sim.cli", "simulated MBot process: its serial board and RPLidar on pseudo-terminals"),
    "firmware": ("mbot.robot.firmware.cli", "Beaglebone-side loop: wheel control, odometry, gyrodometry"),
    "bridge": ("mbot.robot.bridge.cli", "MBot control board (RP2040) on USB serial to LCM: odometry, IMU, motor commands"),
    "lidar": ("mbot.robot.lidar.cli", "RPLidar A1 driver: serial port to LIDAR messages"),
    "motion": ("mbot.motion.cli", "Pi-side motion controller: follows CONTROLLER_PATH"),
    "calibrate": ("mbot.tools.calibrate", "motor calibration sweep and linear fit per wheel"),
    "step-test": ("mbot.tools.step_test", "wheel-speed step response of a controller"),
    "drive-square": ("mbot.tools.drive_square", "drive a 1 m square and report its error"),
    "scenario": ("mbot.tools.scenario", "headless simulated-robot scenario, recorded to a log"),
    "slam": ("slam.cli", "SLAM: occupancy-grid mapping and Monte Carlo localization"),
    "localize": ("explore.localize", "while SLAM is not localized, drive toward long free beams for evidence"),
    "planner": ("planner.cli", "A* planner process: goals to CONTROLLER_PATH"),
    "astar-test": ("planner.astar_test", "the original course's A* test on .map and poses files"),
    "explore": ("explore.cli", "frontier exploration and return home"),
    "mission": ("explore.mission", "whole stack on the simulated runner: explore a world headlessly"),
    "botgui": ("botgui.cli", "BotGUI viewer: map, poses, lidar, particles, paths; teleop"),
    "logplayer": ("mbot.tools.logplayer", "replay an LCM log onto live LCM"),
    "launch": ("mbot.stack.launch", "start the whole live stack as separate processes"),
    "fault-drill": ("mbot.tools.fault_drill",
                    "live stack put through faults: SLAM killed, processes frozen, packets lost"),
    "map": ("mbot.maps.cli", "inspect a map (.map or ROS .yaml), render it as PNG, convert between the two"),
    "import": ("mbot.tools.import_carmen", "convert a CARMEN laser log (ODOM, FLASER, RLASER) to an LCM log"),
}


class ArgumentParser(argparse.ArgumentParser):
    """argparse that reports a wrong argument in one line and exits with status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is not at least 1")
    return value


def finite_float(text: str) -> float:
    """argparse type: a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"{text} is not a finite number")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    value = finite_float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text} is not a positive finite number")
    return value


def non_negative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    value = finite_float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"{text} is not a finite number >= 0")
    return value


def output_file(suffix: str | None = None) -> Callable[[str], str]:
    """argparse type: a file to write, checked before any work is done: it is not a folder, it ends in
    `suffix` (e.g. '.png') when one is given, and its folder may be written (it is made when missing)."""
    def output_file(text: str) -> str:
        path = Path(text)
        if suffix is not None and path.suffix.lower() != suffix:
            raise argparse.ArgumentTypeError(f"'{text}' does not end in {suffix}")
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"'{text}' is a folder")
        folder = path.parent
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise argparse.ArgumentTypeError(f"cannot write '{text}': {err.strerror or err}") from None
        if not os.access(folder, os.W_OK | os.X_OK):
            raise argparse.ArgumentTypeError(f"cannot write '{text}': folder '{folder}' is not writable")
        return text
    return output_file


def make_output_folder(path: str | Path, option: str) -> Path:
    """Make the folder an option names for output (with its parents), before any work; UserError if not."""
    try:
        Path(path).mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UserError(f"{option} {path}: cannot make the folder: {err.strerror or err}") from None
    return Path(path)


LCM_PROVIDERS = ("udpm", "mpudpm", "tcpq", "memq", "file")


def lcm_url(text: str) -> str:
    """argparse type: an LCM URL, provider://network?options."""
    if text.split("://", 1)[0] not in LCM_PROVIDERS or "://" not in text:
        providers = ", ".join(p + "://..." for p in LCM_PROVIDERS)
        raise argparse.ArgumentTypeError(f"'{text}' is not an LCM URL ({providers})")
    return text


def add_lcm_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of every process that talks LCM."""
    parser.add_argument("--lcm-url", default=None, type=lcm_url,
                        help="LCM URL (default: $LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=0)")
    parser.add_argument("--channel-prefix", default="",
                        help="prefix added to every channel on the wire, e.g. 'ROBOT2_' (default none)")


def _top_parser() -> ArgumentParser:
    parser = ArgumentParser(prog="mbot", description="The MBot robot stack. Run 'mbot COMMAND --help' for a command.")
    sub = parser.add_subparsers(title="commands", metavar="COMMAND")
    for name, (_module, summary) in COMMANDS.items():
        sub.add_parser(name, help=summary)
    return parser


def _configure_logging(verbose: bool, quiet: bool) -> None:
    level = logging.DEBUG if verbose else logging.WARNING if quiet else logging.INFO
    logging.basicConfig(level=level, format="%(asctime)s %(levelname)s %(name)s: %(message)s", force=True)
    # -v is for the stack's own debug lines: numba alone writes thousands while it compiles a kernel
    for library in ("numba", "matplotlib", "PIL"):
        logging.getLogger(library).setLevel(max(level, logging.INFO))


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        _top_parser().print_help()
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"mbot: error: unknown command '{name}' (see mbot --help)", file=sys.stderr)
        return 2
    try:
        return _run_command(name, rest)
    except KeyboardInterrupt:
        return 130


class _DeferredKernels(importlib.abc.MetaPathFinder):
    """Loads kernel modules (a module named `*kernels`: numba kernels) lazily, at the first use of one of their
    names: importing numba and its kernels takes longer than answering --help, which needs none of them."""

    def find_spec(self, fullname, path, target=None):  # type: ignore[no-untyped-def]
        if not fullname.rsplit(".", 1)[-1].endswith("kernels"):
            return None
        spec = importlib.machinery.PathFinder.find_spec(fullname, path, target)
        if spec is not None and spec.loader is not None:
            spec.loader = importlib.util.LazyLoader(spec.loader)
        return spec


@contextlib.contextmanager
def _kernels_deferred(defer: bool):
    """While importing a command's module for --help only: its kernel modules are not run."""
    finder = _DeferredKernels()
    if defer:
        sys.meta_path.insert(0, finder)
    try:
        yield
    finally:
        if defer:
            sys.meta_path.remove(finder)


def command_parser(name: str, module: ModuleType | None = None) -> ArgumentParser:
    """The argument parser of `mbot NAME` (its module imported unless given): what the command parses."""
    module_name, summary = COMMANDS[name]
    module = importlib.import_module(module_name) if module is None else module
    parser = ArgumentParser(prog=f"mbot {name}", description=summary)
    module.add_arguments(parser)
    noise = parser.add_mutually_exclusive_group()
    noise.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    noise.add_argument("-q", "--quiet", action="store_true", help="log only warnings and errors")
    return parser


def _run_command(name: str, rest: list[str]) -> int:
    module_name = COMMANDS[name][0]
    try:
        with _kernels_deferred("-h" in rest or "--help" in rest):
            module = importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        if err.name and module_name.startswith(err.name):
            print(f"mbot {name}: error: not available in this build", file=sys.stderr)
            return 2
        raise
    args = command_parser(name, module).parse_args(rest)
    _configure_logging(args.verbose, args.quiet)
    try:
        return int(module.run(args) or 0)
    except UserError as err:
        print(f"mbot {name}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
