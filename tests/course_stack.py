"""Test-side helper: the course-simulator stand-in and our stack's processes on one real LCM URL."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from conftest import REPO, subprocess_env, tool
from lcmtypes import exploration_status_t, pose_xyt_t, slam_status_t
from mbot import channels
from mbot.robot.sim.course_client import read_truth
from mbot.stack.processes import LcmOptions, Process
from mbot.testkit.livebus import Listener

class CourseStack:
    """Starts the processes (each its own OS process, output to a file in `folder`), stops them in reverse."""

    def __init__(self, url: str, folder: Path) -> None:
        self.url, self.folder = url, folder
        self.procs: list[tuple[str, subprocess.Popen]] = []
        self.listener = Listener(url, "SLAM_POSE|SLAM_STATUS|SLAM_MAP|EXPLORATION_STATUS|CONTROLLER_STATUS")

    def start(self, name: str, argv: list[str]) -> subprocess.Popen:
        log = open(self.folder / f"{name}.txt", "w")
        proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=subprocess_env(), cwd=REPO)
        self.procs.append((name, proc))
        return proc

    def start_mbot(self, process: Process) -> subprocess.Popen:
        return self.start(process.name, process.argv(LcmOptions(self.url)))

    def start_client(self, *options: str) -> subprocess.Popen:
        return self.start("client", [sys.executable, "-m", "mbot.robot.sim.course_client", "--lcm-url", self.url,
                                     "--truth", str(self.folder / "truth.txt"), *options])

    def start_logger(self, path: Path) -> subprocess.Popen:
        return self.start("logger", [tool("lcm-logger"), "--lcm-url", self.url, "-c", "LIDAR|ODOMETRY", "-f",
                                     str(path)])

    def stop(self, name: str) -> int:
        """Stop one process: SIGTERM, but SIGINT for the logger (it writes what it holds only then)."""
        proc = dict(self.procs)[name]
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT if name == "logger" else signal.SIGTERM)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        return proc.returncode

    def stop_all(self) -> None:
        for name, _proc in reversed(self.procs):
            self.stop(name)

    def output(self, name: str) -> str:
        return (self.folder / f"{name}.txt").read_text()

    # what the stack said

    def states(self) -> list[int]:
        return [exploration_status_t.decode(d).state for d in self.listener.on(channels.EXPLORATION_STATUS)]

    def finished(self) -> bool:
        """The last EXPLORATION_STATUS ends exploration (only it decoded: this runs after every message)."""
        statuses = self.listener.on(channels.EXPLORATION_STATUS)
        ends = (exploration_status_t.STATE_COMPLETED_EXPLORATION, exploration_status_t.STATE_FAILED_EXPLORATION,
                exploration_status_t.STATE_INCOMPLETE_EXPLORATION)
        return bool(statuses) and exploration_status_t.decode(statuses[-1]).state in ends

    def wait_for_poses(self, count: int, timeout_s: float) -> None:
        """Spin until SLAM has published `count` poses: it is up, subscribed and its kernels compiled (a fresh
        clone compiles them on the first scan, seconds on a loaded machine); fail with SLAM's output if not."""
        if not self.listener.spin_until(lambda: len(self.listener.on(channels.SLAM_POSE)) >= count, timeout_s):
            raise AssertionError(f"SLAM published {len(self.listener.on(channels.SLAM_POSE))} poses of {count} "
                                 f"in {timeout_s:g} s:\n" + self._tail("slam") + self._tail("launch"))

    def settle(self, quiet_s: float = 1.0, timeout_s: float = 30.0) -> None:
        """Spin until no SLAM_POSE has come for `quiet_s` (the scans have stopped): SLAM's last poses are all in,
        and the SLAM_STATUS it sends beside each."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            before = len(self.listener.on(channels.SLAM_POSE))
            self.listener.spin(quiet_s)
            if len(self.listener.on(channels.SLAM_POSE)) == before:
                return

    def last_status(self) -> slam_status_t:
        statuses = self.listener.on(channels.SLAM_STATUS)
        assert statuses, "no SLAM_STATUS heard:\n" + self._tail("slam") + self._tail("launch")
        return slam_status_t.decode(statuses[-1])

    def truth(self) -> np.ndarray:
        """The client's truth (utime, x, y, theta rows), written when it exits: stop it first."""
        client = dict(self.procs)["client"]
        assert client.poll() is not None, "the client writes its truth at exit: stop it first"
        path = self.folder / "truth.txt"
        truth = read_truth(path) if path.exists() and path.stat().st_size else np.zeros((0, 4))
        assert truth.shape[0] >= 2 and truth.shape[1] == 4, \
            f"the client (status {client.returncode}) left no truth:\n" + self._tail("client")
        return truth

    def _tail(self, name: str) -> str:
        path = self.folder / f"{name}.txt"
        return f"--- {name}:\n{path.read_text()[-2000:]}\n" if path.exists() else ""

    def driven_m(self) -> float:
        """How far the client's robot drove (m, along its true path)."""
        truth = self.truth()
        return float(np.hypot(np.diff(truth[:, 1]), np.diff(truth[:, 2])).sum())

    def slam_errors(self) -> tuple[float, float, int]:
        """RMS position (m) and heading (rad) error of every SLAM_POSE against the client's truth, and the count."""
        truth = self.truth()
        poses = [pose_xyt_t.decode(d) for d in self.listener.on(channels.SLAM_POSE)]
        t = np.array([p.utime for p in poses], float)
        inside = (t >= truth[0, 0]) & (t <= truth[-1, 0])
        t = t[inside]
        x = np.array([p.x for p in poses])[inside]
        y = np.array([p.y for p in poses])[inside]
        theta = np.array([p.theta for p in poses])[inside]
        tx, ty = np.interp(t, truth[:, 0], truth[:, 1]), np.interp(t, truth[:, 0], truth[:, 2])
        ttheta = np.interp(t, truth[:, 0], np.unwrap(truth[:, 3]))
        dtheta = np.remainder(theta - ttheta + math.pi, 2 * math.pi) - math.pi
        return (float(np.sqrt(np.mean((x - tx) ** 2 + (y - ty) ** 2))), float(np.sqrt(np.mean(dtheta ** 2))),
                int(t.size))
