"""`mbot launch`: start the whole live stack as separate OS processes, one command, one Ctrl-C to stop."""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from mbot.cli import add_lcm_arguments, positive_float
from mbot.errors import UserError
from mbot.maps.load import load_map
from mbot.stack.processes import (BOARDS, PARTS, PROFILE_INPUTS, LcmOptions, Process, SlamOptions, StackOptions,
                                  WorldOptions, live_stack, simulator, unmet_needs, unmet_text)
from slam.cli import add_method_argument

log = logging.getLogger("mbot.launch")

PORTS_TIMEOUT_S = 60.0   # how long the simulator may take to announce its pseudo-terminals
STOP_GRACE_S = 8.0       # how long children get to stop after SIGTERM before they are killed
PROCESS_NAMES = tuple(PARTS)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_lcm_arguments(parser)
    parser.add_argument("--profile", choices=tuple(PROFILE_INPUTS), default="sim",
                        help="sim: a simulated MBot stands in (default); robot: a real one on serial ports; "
                             "external: another program publishes LIDAR and ODOMETRY and takes MBOT_MOTOR_COMMAND "
                             "(the course's simulator): no simulator, firmware or lidar driver")
    parser.add_argument("--max-range-m", type=positive_float, metavar="M",
                        help="the lidar's maximum range, for SLAM and the viewer (default theirs, the RPLidar A1's "
                             "12 m; the course simulator's is 8)")
    add_method_argument(parser)
    parser.set_defaults(method=None)   # not given: mbot slam's own default, so the command line stays as typed
    parser.add_argument("--world", default="convex", help="sim profile: built-in world (see mbot sim --help)")
    parser.add_argument("--map", help="sim profile: world from a .map or ROS map_server .yaml file instead")
    parser.add_argument("--seed", type=int, default=0, help="sim profile: world and robot variation")
    parser.add_argument("--board", choices=BOARDS, default="serial",
                        help="the robot's board: serial (our serial protocol; `mbot firmware --port`), "
                             "beaglebone (the firmware on this BeagleBone Blue's own hardware, no port) or pico "
                             "(the MBot control board through `mbot bridge`); the sim profile simulates serial "
                             "or pico (default serial)")
    parser.add_argument("--board-port", help="robot profile: the board's serial port (default /dev/ttyS1, "
                                             "/dev/ttyACM0 with --board pico)")
    parser.add_argument("--calibration", help="robot profile: calibration file for the firmware or the bridge")
    parser.add_argument("--lidar-port", help="robot profile: the lidar's serial port (default mbot lidar's, "
                                             "/dev/ttyUSB0)")
    parser.add_argument("--localize", metavar="FILE",
                        help="instead of exploring, localize from an unknown start on this map (.map or ROS .yaml; SLAM global "
                             "localization and the localization driver); then click goals in the viewer")
    parser.add_argument("--without", action="append", default=[], choices=PROCESS_NAMES, metavar="NAME",
                        help=f"leave a process out (repeatable): {', '.join(PROCESS_NAMES)}")
    parser.add_argument("--no-gui", action="store_true", help="same as --without botgui")


def options_from_args(args: argparse.Namespace) -> StackOptions:
    """The stack the arguments describe."""
    left_out = {*args.without, *(("botgui",) if args.no_gui else ())}
    world = WorldOptions(args.world, args.seed, args.map) if args.profile == "sim" else None
    return StackOptions(world=world, profile=args.profile, board=args.board,
                        board_port=args.board_port, lidar_port=args.lidar_port, calibration=args.calibration,
                        max_range_m=args.max_range_m, localize_on=args.localize, slam=SlamOptions(method=args.method),
                        left_out=frozenset(left_out))


def unmet_warning(options: StackOptions) -> str | None:
    """One line on the processes of the stack whose needs nothing left in it gives (with `--without`), or None."""
    unmet = unmet_needs(options.names(), options.inputs())
    if not unmet:
        return None
    return f"without {', '.join(sorted(options.left_out))}: {unmet_text(unmet)}, which nothing started gives"


def plan(args: argparse.Namespace, ports: dict[str, str] | None) -> list[Process]:
    """The processes after the simulator, in start order, for the chosen profile."""
    return live_stack(options_from_args(args), ports)


class Stack:
    """The running children: started in order, their output prefixed with their names, stopped together."""

    def __init__(self, lcm: LcmOptions) -> None:
        self.lcm = lcm
        self.children: list[tuple[Process, subprocess.Popen]] = []
        self._print_lock = threading.Lock()
        self.width = max(len(n) for n in PROCESS_NAMES)

    def start(self, spec: Process) -> subprocess.Popen:
        command = spec.argv(self.lcm)
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        # A session of its own: Ctrl-C in the terminal reaches the launcher only, which stops the
        # children in order instead of all of them racing each other.
        proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                env=env, start_new_session=True, errors="replace")
        self.children.append((spec, proc))
        threading.Thread(target=self._relay, args=(spec.name, proc), daemon=True).start()
        log.info("started %s (pid %d): mbot %s", spec.name, proc.pid, " ".join(spec.command))
        return proc

    def _relay(self, name: str, proc: subprocess.Popen) -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            with self._print_lock:
                sys.stdout.write(f"{name:>{self.width}} | {line}")
                sys.stdout.flush()

    def first_dead(self) -> tuple[Process, int] | None:
        for spec, proc in self.children:
            code = proc.poll()
            if code is not None:
                return spec, code
        return None

    def stop(self) -> None:
        """Stop the children last started first, each with SIGTERM and, after the grace time, SIGKILL.

        One at a time, so a consumer (the driver) is gone before its device (the simulator) closes. SIGTERM
        rather than SIGINT: a child still importing then ends quietly instead of with a traceback.
        """
        for spec, proc in reversed(self.children):
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout=STOP_GRACE_S)
                except subprocess.TimeoutExpired:
                    log.warning("%s did not stop within %.0f s; killing it", spec.name, STOP_GRACE_S)
                    proc.kill()
                    proc.wait()


def _wait_for_ports(path: Path, sim: subprocess.Popen, stop: threading.Event) -> dict[str, str]:
    deadline = time.monotonic() + PORTS_TIMEOUT_S
    while time.monotonic() < deadline and not stop.is_set():
        if sim.poll() is not None:
            raise UserError(f"the simulator exited with status {sim.returncode} before announcing its ports")
        try:
            ports = json.loads(path.read_text())
        except (OSError, ValueError):   # not written yet, or half written
            ports = None
        if isinstance(ports, dict) and all(isinstance(ports.get(k), str) and ports[k] for k in ("board", "lidar")):
            return ports
        time.sleep(0.05)
    raise UserError("the simulator did not announce its ports" + ("" if not stop.is_set() else " before stop"))


def run(args: argparse.Namespace) -> int:
    if args.localize:
        load_map(args.localize)  # a bad map is one line here, before any process starts
    options = options_from_args(args)
    stack = Stack(LcmOptions(args.lcm_url, args.channel_prefix))
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    failed: tuple[Process, int] | None = None
    try:
        with tempfile.TemporaryDirectory(prefix="mbot-launch-") as tmp:
            ports = None
            if args.profile == "sim":
                if "sim" not in options.names():
                    raise UserError("the sim profile needs its simulator; use --profile robot without one")
                if args.board == "beaglebone":
                    raise UserError("the sim profile simulates a serial or a pico board, not a BeagleBone; "
                                    "use --profile robot --board beaglebone on one")
                if args.map:
                    load_map(args.map)  # a bad map is one line here, before any process starts
                ports_file = Path(tmp) / "ports.json"
                sim = stack.start(simulator(options, str(ports_file)))
                ports = _wait_for_ports(ports_file, sim, stop)
            warning = unmet_warning(options)
            if warning:
                log.warning("%s", warning)
            for spec in live_stack(options, ports):
                if not stop.is_set():
                    stack.start(spec)
            while not stop.is_set():
                failed = stack.first_dead()
                if failed is not None:
                    break
                stop.wait(0.1)
    finally:
        stack.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if failed is not None:
        spec, code = failed
        print(f"mbot launch: {spec.name} exited with status {code}; stopped the stack", file=sys.stderr)
        return 1
    return 0
