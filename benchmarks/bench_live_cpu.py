"""CPU use per process of the live stack (`mbot launch`) exploring in real time, viewer included.

    .venv/bin/python benchmarks/bench_live_cpu.py [--seconds 60] [--world maze --seed 3] [--no-gui]

The viewer needs a display: without $DISPLAY the benchmark starts its own Xvfb (Debian package xvfb) when
it is installed, and otherwise leaves the viewer out and says so. CPU is read from /proc/PID/stat (user +
system time) over the measuring window, after the stack has started exploring.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import lcm

from lcmtypes import exploration_status_t
from mbot.stack.processes import LcmOptions, StackOptions, WorldOptions, launch_process

ROOT = Path(__file__).resolve().parents[1]
TICKS_PER_S = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float | None:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / TICKS_PER_S  # utime, stime (fields 14 and 15)


def start_display() -> tuple[dict[str, str], subprocess.Popen | None, str]:
    if os.environ.get("DISPLAY"):
        return {}, None, f"display {os.environ['DISPLAY']}"
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        return {}, None, "no display and no Xvfb: the viewer is left out"
    display = f":{90 + os.getpid() % 9}"
    proc = subprocess.Popen([xvfb, display, "-screen", "0", "1280x1024x24"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    return {"DISPLAY": display, "MPLBACKEND": "TkAgg"}, proc, f"Xvfb {display}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="measuring window (default 60)")
    parser.add_argument("--world", default="maze")
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--no-gui", action="store_true")
    args = parser.parse_args()

    env_extra, xvfb, display_note = ({}, None, "viewer left out (--no-gui)") if args.no_gui else start_display()
    gui = not args.no_gui and (env_extra or os.environ.get("DISPLAY"))
    url = f"udpm://239.255.76.67:{30000 + os.getpid() % 20000}?ttl=0"
    stack = StackOptions(WorldOptions(args.world, args.seed), left_out=frozenset() if gui else frozenset({"botgui"}))
    command = launch_process(stack).argv(LcmOptions(url))
    launcher = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                env={**os.environ, **env_extra}, cwd=ROOT)
    pids: dict[str, int] = {}
    lines: list[str] = []

    def read_output() -> None:
        assert launcher.stdout is not None
        for line in launcher.stdout:
            lines.append(line)
            found = re.search(r"started (\w+) \(pid (\d+)\)", line)
            if found:
                pids[found.group(1)] = int(found.group(2))

    threading.Thread(target=read_output, daemon=True).start()
    lc = lcm.LCM(url)
    states: list[int] = []
    lc.subscribe("EXPLORATION_STATUS", lambda _c, data: states.append(exploration_status_t.decode(data).state))
    try:
        deadline = time.monotonic() + 120
        while exploration_status_t.STATE_EXPLORING_MAP not in states and time.monotonic() < deadline:
            lc.handle_timeout(100)
            if launcher.poll() is not None:
                print("".join(lines[-20:]), file=sys.stderr)
                raise SystemExit("the stack stopped before exploring")
        if exploration_status_t.STATE_EXPLORING_MAP not in states:
            raise SystemExit("the stack never started exploring")
        end_warm = time.monotonic() + 5.0
        while time.monotonic() < end_warm:
            lc.handle_timeout(100)
        everyone = {"launch": launcher.pid, **pids}
        before = {name: cpu_seconds(pid) for name, pid in everyone.items()}
        t0 = time.monotonic()
        while time.monotonic() < t0 + args.seconds:
            lc.handle_timeout(100)
        elapsed = time.monotonic() - t0
        after = {name: cpu_seconds(pid) for name, pid in everyone.items()}
    finally:
        launcher.send_signal(signal.SIGINT)
        try:
            launcher.wait(timeout=60)
        except subprocess.TimeoutExpired:
            launcher.kill()
        if xvfb is not None:
            xvfb.terminate()
    names = {value: name[len("STATE_"):] for name, value in vars(exploration_status_t).items()
             if name.startswith("STATE_")}
    print(f"live stack on '{args.world}' seed {args.seed}, {display_note}; window {elapsed:.0f} s; "
          f"exploration states seen: {', '.join(names[s] for s in sorted(set(states)))}")
    print("| process | CPU (% of one core) |")
    print("|---|---|")
    total = 0.0
    for name in everyone:
        if before[name] is None or after[name] is None:
            print(f"| {name} | (exited during the window) |")
            continue
        share = 100.0 * (after[name] - before[name]) / elapsed
        total += share
        print(f"| {name} | {share:.1f} |")
    print(f"| **all together** | **{total:.1f}** |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
