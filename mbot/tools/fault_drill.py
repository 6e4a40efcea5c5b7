"""`mbot fault-drill`: the live stack (`mbot launch` with SLAM as a process of its own) put through real faults:
SLAM killed with SIGKILL mid-mission and restarted with --resume from its autosave, processes of the stack frozen
(SIGSTOP, then SIGCONT: the lidar driver or the firmware silent), and optionally real packet loss on a private
network namespace; watches LCM and reports what the robot did."""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import lcm

from lcmtypes import exploration_status_t, pose_xyt_t
from mbot import channels
from mbot.cli import add_lcm_arguments, non_negative_float, output_file, positive_float
from mbot.errors import UserError
from mbot.maps.load import load_map
from mbot.messages import exploration_status_names
from mbot.motion.node import MotionNodeParams
from mbot.robot.sim.worlds import GENERATORS
from mbot.staleness import Staleness
from mbot.stack.processes import (PARTS, LcmOptions, SlamOptions, StackOptions, WorldOptions, launch_process,
                                  slam_process)

NETNS_ENV = "MBOT_DRILL_NETNS"    # set in the copy of the drill that runs inside its network namespace
STOP_TIMEOUT_S = 30.0
TRUE_POSE_RATE_HZ = 50.0         # what `mbot sim` publishes
DEFAULT_WORLD = WorldOptions("maze", 3)
LAUNCH_LEAVES_OUT = frozenset({"botgui", "slam", "planner"})   # SLAM is the drill's own, to kill and restart
PAUSABLE = StackOptions(DEFAULT_WORLD, left_out=LAUNCH_LEAVES_OUT).names()   # what `mbot launch` starts for it
BRAKING_S = 0.5                  # from the controller's stop to a standing robot (the wheels ramp down)
_STARTED = re.compile(r"started (\w+) \(pid (\d+)\)")         # mbot launch's line for each child


@dataclass(frozen=True)
class Pause:
    """Freeze process `name` of the stack `at_s` seconds after exploration began, for `for_s` seconds."""

    name: str
    at_s: float
    for_s: float

    def __str__(self) -> str:
        return f"{self.name}:{self.at_s:g}:{self.for_s:g}"


@dataclass
class PauseReport:
    """What one pause did; times are wall seconds since the drill started, distances from TRUE_POSE."""

    pause: str
    stopped_at_s: float = math.nan
    continued_at_s: float = math.nan
    slam_poses_while_stopped: int = 0     # from 1.5 s after the stop (what was in flight) to SIGCONT
    stand_from_s: float = math.nan        # when the robot must stand: 1.5 s after the stop or, for a freeze the
    #                                       motion controller must stop, when its rule has the SLAM pose stale
    travel_while_stopped_m: float = math.nan   # from then to SIGCONT: the robot must stand
    travel_after_m: float = math.nan      # from SIGCONT to the end of the drill: it goes on


@dataclass
class DrillReport:
    """What happened. Times are wall seconds since the drill started; distances from TRUE_POSE."""

    result: str = "not started"  # completed, failed, stopped (--stop-after-resume), timeout, broken, interrupted
    reason: str = ""
    packet_loss: float = 0.0
    exploring_at_s: float = math.nan
    killed_at_s: float = math.nan
    restarted_at_s: float = math.nan
    resumed_at_s: float = math.nan     # first SLAM_POSE of the restarted SLAM
    slam_poses_while_down: int = 0
    travel_while_down_m: float = math.nan   # from 1.5 s after the kill to the restart: the robot must stand
    resume_error_m: float = math.nan        # the restarted SLAM's first pose against the true pose
    travel_after_m: float = math.nan        # after the resume: the robot goes on
    collisions: int = 0
    true_pose_share: float = math.nan       # TRUE_POSE messages heard of those sent (50 Hz): what got through
    pauses: list[PauseReport] = field(default_factory=list)
    wall_s: float = 0.0
    states: list[str] = field(default_factory=list)

    def text(self) -> str:
        fields = asdict(self)
        pauses = fields.pop("pauses")
        return "\n".join([f"{k:22} {v}" for k, v in fields.items()]
                         + [f"{'pause ' + p.pop('pause'):22} " + ", ".join(f"{k} {v:.4g}" for k, v in p.items())
                            for p in pauses])


class _Watch:
    """The drill's LCM listener: exploration states, SLAM poses and true poses, stamped on arrival."""

    def __init__(self, url: str | None, prefix: str) -> None:
        self.lc = lcm.LCM(url) if url else lcm.LCM()
        self.states: list[tuple[float, int, int, str]] = []   # arrival, state, status, state's name
        self.slam: list[tuple[float, float, float, int]] = []
        self.truth: list[tuple[float, float, float, int]] = []
        self.lc.subscribe(prefix + channels.EXPLORATION_STATUS, self._on_status)
        self.lc.subscribe(prefix + channels.SLAM_POSE, lambda _c, d: self.slam.append(self._pose(d)))
        self.lc.subscribe(prefix + channels.TRUE_POSE, lambda _c, d: self.truth.append(self._pose(d)))
        self.t0 = time.monotonic()
        self.t0_wall_us = time.time_ns() // 1000   # the same instant on the clock the stack stamps utimes with

    def now(self) -> float:
        return time.monotonic() - self.t0

    def _pose(self, data: bytes) -> tuple[float, float, float, int]:
        msg = pose_xyt_t.decode(data)
        return self.now(), msg.x, msg.y, msg.utime

    def _on_status(self, _channel: str, data: bytes) -> None:
        msg = exploration_status_t.decode(data)
        if not self.states or self.states[-1][1:3] != (msg.state, msg.status):
            self.states.append((self.now(), msg.state, msg.status, "/".join(exploration_status_names(msg))))

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                self.lc.handle_timeout(max(1, min(50, int(left * 1000))))
            except OSError:
                return  # a signal came (EINTR): the caller looks at why

    def state(self) -> int | None:
        return self.states[-1][1] if self.states else None

    def travel_m(self, from_s: float, to_s: float) -> float:
        """How far the robot got from where it was at `from_s` until `to_s` (drill seconds), judged by when the
        simulator was at each TRUE_POSE (its utime), not when it arrived here: on a loaded machine the poses
        from before a stop can arrive after it."""
        inside = [(x, y) for _, x, y, utime in self.truth if from_s <= (utime - self.t0_wall_us) / 1e6 <= to_s]
        if not inside:
            return math.nan
        return max(math.hypot(x - inside[0][0], y - inside[0][1]) for x, y in inside)

    def slam_stale_at(self, before_s: float) -> float:
        """When the motion controller's rule (`MotionNodeParams.slam_timeout`: a limit that follows the rate
        poses come at) has the last SLAM pose heard before `before_s` stale, judged on the arrivals seen here
        (drill seconds; -inf with none). On a loaded machine poses come slower, and the limit grows with them."""
        staleness = Staleness(MotionNodeParams().slam_timeout)
        heard = [t for t, *_ in self.slam if t < before_s]
        for t in heard:
            staleness.heard(round(t * 1e6))
        return heard[-1] + staleness.limit_s if heard else -math.inf

    def true_at(self, utime: int) -> tuple[float, float] | None:
        if not self.truth:
            return None
        _, x, y, _ = min(self.truth, key=lambda s: abs(s[3] - utime))
        return x, y


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_lcm_arguments(parser)
    parser.add_argument("--world", choices=sorted(GENERATORS), default=DEFAULT_WORLD.name,
                        help=f"built-in world of the simulator (default {DEFAULT_WORLD.name})")
    parser.add_argument("--seed", type=int, default=DEFAULT_WORLD.seed,
                        help=f"world and robot variation (default {DEFAULT_WORLD.seed})")
    parser.add_argument("--map", help="world from a .map or ROS map_server .yaml file instead")
    parser.add_argument("--kill-slam-at", type=non_negative_float, default=20.0, metavar="S",
                        help="SIGKILL SLAM this many seconds after exploration began (default 20)")
    parser.add_argument("--down-for", type=positive_float, default=3.0, metavar="S",
                        help="restart it with --resume this much later (default 3)")
    parser.add_argument("--autosave-period", type=positive_float, default=5.0, metavar="S",
                        help="SLAM's autosave period (default 5, as mbot slam's)")
    parser.add_argument("--pause", type=_pause, action="append", default=[], metavar="NAME:AT:FOR",
                        help=f"freeze a process of the stack ({', '.join(PAUSABLE)}) with SIGSTOP AT seconds after "
                             "exploration began, SIGCONT FOR seconds later (repeatable); lidar: the scans stop, "
                             "firmware: odometry stops and the board stops the motors")
    parser.add_argument("--packet-loss", type=_loss, default=0.0, metavar="P",
                        help="drop each packet with probability P on a private network namespace (needs root, "
                             "unshare and iptables; the host's network is not touched)")
    parser.add_argument("--stop-after-resume", type=positive_float, metavar="S",
                        help="stop S seconds after SLAM resumed (default: when the mission ends)")
    parser.add_argument("--max-time", type=positive_float, default=900.0, metavar="S",
                        help="give up after S wall seconds (default 900)")
    parser.add_argument("--json", metavar="FILE", type=output_file(".json"), help="also write the report here")


def _loss(text: str) -> float:
    value = non_negative_float(text)
    if not value < 1:
        raise argparse.ArgumentTypeError(f"{text} is not below 1")
    return value


def _pause(text: str) -> Pause:
    name, *numbers = text.split(":")
    if name not in PAUSABLE or len(numbers) != 2:
        raise argparse.ArgumentTypeError(f"'{text}' is not NAME:AT:FOR with NAME one of {', '.join(PAUSABLE)}")
    return Pause(name, non_negative_float(numbers[0]), positive_float(numbers[1]))


def run(args: argparse.Namespace) -> int:
    if args.map:
        load_map(args.map)  # a bad map is one line here, before any process starts
    if args.packet_loss > 0 and os.environ.get(NETNS_ENV) != "1":
        return _in_network_namespace(args)
    if os.environ.get(NETNS_ENV) == "1" and args.packet_loss > 0:
        _lossy_loopback(args.packet_loss)
    report = drill(args)
    print(report.text())
    if args.json:
        Path(args.json).write_text(json.dumps(asdict(report), indent=1) + "\n")
    return 0 if report.result in ("completed", "stopped") and report.collisions == 0 else 1


def packet_loss_available() -> str | None:
    """Why real packet loss cannot be made here, or None when it can."""
    if os.geteuid() != 0:
        return "needs root (a network namespace and an iptables rule)"
    missing = [tool for tool in ("unshare", "ip", "iptables") if shutil.which(tool) is None]
    return f"needs {', '.join(missing)}" if missing else None


def _in_network_namespace(args: argparse.Namespace) -> int:
    """Run this drill again inside a network namespace of its own (gone when it ends)."""
    problem = packet_loss_available()
    if problem is not None:
        raise UserError(f"--packet-loss {problem}")
    argv = [sys.executable, "-m", "mbot.cli", "fault-drill", *_argv(args)]
    env = dict(os.environ, **{NETNS_ENV: "1"})
    return subprocess.run(["unshare", "--net", "--", *argv], env=env).returncode


def _argv(args: argparse.Namespace) -> list[str]:
    out = ["--world", args.world, "--seed", str(args.seed), "--kill-slam-at", str(args.kill_slam_at),
           "--down-for", str(args.down_for), "--autosave-period", str(args.autosave_period),
           "--packet-loss", str(args.packet_loss), "--max-time", str(args.max_time)]
    for pause in args.pause:
        out += ["--pause", str(pause)]
    for flag, value in (("--map", args.map), ("--stop-after-resume", args.stop_after_resume), ("--json", args.json),
                        ("--lcm-url", args.lcm_url), ("--channel-prefix", args.channel_prefix or None)):
        if value is not None:
            out += [flag, str(value)]
    return out


def _lossy_loopback(probability: float) -> None:
    """Inside the namespace: loopback up, multicast routed on it, and each packet in dropped with `probability`."""
    for command in (["ip", "link", "set", "lo", "up"], ["ip", "route", "add", "224.0.0.0/4", "dev", "lo"],
                    ["iptables", "-A", "INPUT", "-m", "statistic", "--mode", "random", "--probability",
                     f"{probability}", "-j", "DROP"]):
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0:
            raise UserError(f"{' '.join(command)}: {done.stderr.strip() or 'failed'}")


def drill(args: argparse.Namespace) -> DrillReport:
    report = DrillReport(packet_loss=args.packet_loss, pauses=[PauseReport(str(p)) for p in args.pause])
    lcm = LcmOptions(args.lcm_url, args.channel_prefix)
    stack = StackOptions(WorldOptions(args.world, args.seed, args.map), left_out=LAUNCH_LEAVES_OUT)
    watch = _Watch(args.lcm_url, args.channel_prefix)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    with tempfile.TemporaryDirectory(prefix="mbot-drill-") as tmp:
        prefix = str(Path(tmp) / "slam")
        slam_options = SlamOptions(autosave=prefix, autosave_period_s=args.autosave_period)
        slam_cmd = slam_process(slam_options).argv(lcm)
        resume_cmd = slam_process(replace(slam_options, resume=prefix)).argv(lcm)
        launch = subprocess.Popen(launch_process(stack).argv(lcm),
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                                  start_new_session=True, errors="replace")
        lines: list[str] = []
        threading.Thread(target=_collect, args=(launch, lines), daemon=True).start()
        slam = [subprocess.Popen(slam_cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                                 start_new_session=True)]   # the running SLAM, replaced when restarted
        stop = threading.Event()
        previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
        try:
            _timeline(args, watch, report, launch, lines, resume_cmd, prefix, env, slam, stop)
        finally:
            _continue_all(args.pause, report, lines)
            for proc in (slam[0], launch):
                _stop(proc)
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        report.collisions = sum("touched a wall" in line for line in lines)
    report.wall_s = watch.now()
    if len(watch.truth) > 1:
        span_s = watch.truth[-1][0] - watch.truth[0][0]
        report.true_pose_share = (len(watch.truth) - 1) / (span_s * TRUE_POSE_RATE_HZ) if span_s > 0 else math.nan
    report.states = [f"{t:.1f} s {name}" for t, _, _, name in watch.states]
    return report


def _timeline(args, watch: _Watch, report: DrillReport, launch: subprocess.Popen, lines: list[str],
              resume_cmd: list[str], prefix: str, env: dict, slam: list[subprocess.Popen],
              stop: threading.Event) -> None:
    end = args.max_time
    while watch.now() < end:
        watch.spin(0.1)
        if stop.is_set():
            report.result, report.reason = "interrupted", "stopped by a signal"
            break
        if launch.poll() is not None:
            report.result, report.reason = "broken", f"mbot launch exited with status {launch.returncode}"
            return
        now, state = watch.now(), watch.state()
        if math.isnan(report.exploring_at_s) and state == exploration_status_t.STATE_EXPLORING_MAP:
            report.exploring_at_s = now
        if state == exploration_status_t.STATE_INCOMPLETE_EXPLORATION:
            report.result, report.reason = "incomplete", "exploration gave frontiers up (see mbot explore's log)"
            break
        if state in (exploration_status_t.STATE_COMPLETED_EXPLORATION, exploration_status_t.STATE_FAILED_EXPLORATION):
            report.result = "completed" if state == exploration_status_t.STATE_COMPLETED_EXPLORATION else "failed"
            report.reason = "" if report.result == "completed" else "exploration reported FAILED (see mbot explore's log)"
            break
        if math.isnan(report.exploring_at_s):
            continue
        _pauses(args.pause, report, lines, now)
        if math.isnan(report.killed_at_s) and now >= report.exploring_at_s + args.kill_slam_at:
            if not Path(prefix + ".pose").exists():
                continue   # nothing saved yet: wait for the first autosave
            slam[0].send_signal(signal.SIGKILL)
            slam[0].wait()
            report.killed_at_s = now
        if not math.isnan(report.killed_at_s) and math.isnan(report.restarted_at_s) \
                and now >= report.killed_at_s + args.down_for:
            slam[0] = subprocess.Popen(resume_cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                                       start_new_session=True)
            report.restarted_at_s = now
        if not math.isnan(report.restarted_at_s) and math.isnan(report.resumed_at_s):
            later = [s for s in watch.slam if s[0] > report.restarted_at_s]
            if later:
                report.resumed_at_s = later[0][0]
                truth = watch.true_at(later[0][3])
                if truth is not None:
                    report.resume_error_m = math.hypot(later[0][1] - truth[0], later[0][2] - truth[1])
        if args.stop_after_resume is not None and not math.isnan(report.resumed_at_s) \
                and now >= report.resumed_at_s + args.stop_after_resume:
            report.result = "stopped"
            break
    else:
        report.result, report.reason = "timeout", f"still running after {args.max_time:.0f} s"
    if not math.isnan(report.killed_at_s):
        down_end = report.restarted_at_s if not math.isnan(report.restarted_at_s) else watch.now()
        report.slam_poses_while_down = sum(report.killed_at_s + 0.2 < t < down_end for t, *_ in watch.slam)
        report.travel_while_down_m = watch.travel_m(report.killed_at_s + 1.5, down_end)
    if not math.isnan(report.resumed_at_s):
        report.travel_after_m = watch.travel_m(report.resumed_at_s, watch.now())
    for pause in report.pauses:
        if math.isnan(pause.stopped_at_s):
            continue
        end = pause.continued_at_s if not math.isnan(pause.continued_at_s) else watch.now()
        pause.slam_poses_while_stopped = sum(pause.stopped_at_s + 1.5 < t < end for t, *_ in watch.slam)
        # a frozen board process (firmware, bridge) passes no command on: the board's own watchdog stops the
        # wheels; any other freeze is stopped by the motion controller once its SLAM pose is stale
        board = "wheels" in PARTS[pause.pause.split(":")[0]].gives
        pause.stand_from_s = pause.stopped_at_s + 1.5 if board else \
            max(pause.stopped_at_s + 1.5, watch.slam_stale_at(end) + BRAKING_S)
        pause.travel_while_stopped_m = watch.travel_m(pause.stand_from_s, end)
        if not math.isnan(pause.continued_at_s):
            pause.travel_after_m = watch.travel_m(pause.continued_at_s, watch.now())


def _pids(lines: list[str]) -> dict[str, int]:
    """The stack's processes by name, from mbot launch's output."""
    return {m.group(1): int(m.group(2)) for line in list(lines) if (m := _STARTED.search(line))}


def _pauses(pauses: list[Pause], report: DrillReport, lines: list[str], now: float) -> None:
    """SIGSTOP and SIGCONT the processes whose times have come (`now` in drill seconds)."""
    began = report.exploring_at_s
    for pause, done in zip(pauses, report.pauses):
        if math.isnan(done.stopped_at_s) and now >= began + pause.at_s:
            pid = _pids(lines).get(pause.name)
            if pid is None:
                raise UserError(f"--pause {pause}: mbot launch did not say it started {pause.name}")
            os.kill(pid, signal.SIGSTOP)
            done.stopped_at_s = now
        elif math.isnan(done.continued_at_s) and not math.isnan(done.stopped_at_s) \
                and now >= done.stopped_at_s + pause.for_s:
            os.kill(_pids(lines)[pause.name], signal.SIGCONT)
            done.continued_at_s = now


def _continue_all(pauses: list[Pause], report: DrillReport, lines: list[str]) -> None:
    """However the drill ends, no process of the stack is left stopped (it could not be stopped cleanly)."""
    for pause, done in zip(pauses, report.pauses):
        if not math.isnan(done.stopped_at_s) and math.isnan(done.continued_at_s):
            try:
                os.kill(_pids(lines)[pause.name], signal.SIGCONT)
            except ProcessLookupError:
                pass


def _collect(proc: subprocess.Popen, lines: list[str]) -> None:
    assert proc.stdout is not None
    for line in proc.stdout:
        lines.append(line)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
