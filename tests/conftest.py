"""Shared fixtures: a private LCM URL per test, the venv's LCM tools, child processes, and the course's sample
files."""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from mbot.testkit.repo import REPO, shared_folder

BOTLAB = shared_folder("botlab")
DATASETS = shared_folder("datasets")   # the real CARMEN laser logs (Intel, ACES)


@pytest.fixture
def lcm_url() -> str:
    """A multicast URL on a port of this test's own, ttl=0 so nothing leaves the host."""
    port = random.Random(os.getpid() * 7919 + id(object())).randrange(20000, 60000)
    return f"udpm://239.255.76.67:{port}?ttl=0"


def tool(name: str) -> str:
    """Path of an LCM command-line tool installed by the lcm wheel beside this Python."""
    candidate = Path(sys.executable).parent / name
    found = str(candidate) if candidate.exists() else shutil.which(name)
    if found is None:
        pytest.fail(f"{name} is not installed; the lcm wheel should provide it")
    return found


@pytest.fixture(params=["made", "course"])
def botlab(request, tmp_path_factory) -> Path:
    """A folder of sample maps and poses in the course's layout: ours, made here (so the test runs anywhere),
    and the original course's (skipped where it is absent)."""
    if request.param == "made":
        from mbot.testkit.course_samples import write_course_samples
        return write_course_samples(tmp_path_factory.mktemp("botlab"))
    if not BOTLAB.is_dir():
        pytest.skip(f"{BOTLAB} is not present")
    return BOTLAB


def subprocess_env(**extra: str) -> dict[str, str]:
    """The environment for child processes: this repo importable, unbuffered output."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONUNBUFFERED"] = "1"
    env.update(extra)
    return env


class Children:
    """The OS processes a test starts; whatever is still running at the test's end is stopped (SIGCONT, then
    SIGTERM, then SIGKILL after `grace_s`) and reaped, so no test leaves a process behind."""

    grace_s = 10.0

    def __init__(self) -> None:
        self.started: list[subprocess.Popen] = []

    def start(self, args: list[str], **popen: object) -> subprocess.Popen:
        """Popen(args) with the child environment unless `env` is given."""
        popen.setdefault("env", subprocess_env())
        proc = subprocess.Popen(args, **popen)
        self.started.append(proc)
        return proc

    def mbot(self, *args: str, **popen: object) -> subprocess.Popen:
        """`python -m mbot.cli ARGS...` as a child."""
        return self.start([sys.executable, "-m", "mbot.cli", *args], **popen)

    @staticmethod
    def wait_for_line(proc: subprocess.Popen, words: str) -> None:
        """Read the child's stderr (a text pipe) until a line holding `words`, or its end."""
        for line in proc.stderr:
            if words in line:
                return

    def interrupt(self, proc: subprocess.Popen, timeout_s: float = 30.0) -> int:
        """Ctrl-C the child and wait for its exit status."""
        proc.send_signal(signal.SIGINT)
        return proc.wait(timeout=timeout_s)

    def stop_all(self) -> None:
        running = [proc for proc in self.started if proc.poll() is None]
        for proc in running:
            proc.send_signal(signal.SIGCONT)
            proc.terminate()
        for proc in running:
            try:
                proc.wait(timeout=self.grace_s)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


    def slam_behind_logplayer(self, listener, lcm_url: str, log: Path, speed: float, slam_args: list[str],
                              played: Callable[[subprocess.Popen], bool], timeout_s: float,
                              linger_s: float = 0.0) -> int | None:
        """The course's workflow: `mbot slam SLAM_ARGS` listening, then `lcm-logplayer LOG` at `speed`, until
        `played(player)` holds (spinning `listener`) or `timeout_s`, and `linger_s` more; then the player is
        stopped and SLAM is Ctrl-C'd, which must exit 0. Returns the player's own exit status (None: stopped)."""
        slam = self.mbot("slam", *slam_args, "--lcm-url", lcm_url, "-v", stderr=subprocess.PIPE, text=True)
        self.wait_for_line(slam, "live on")   # the runner logs this once it listens
        player = self.start([tool("lcm-logplayer"), f"--lcm-url={lcm_url}", f"--speed={speed:g}", str(log)])
        listener.spin_until(lambda: played(player), timeout_s)
        listener.spin(linger_s)
        status = player.poll()
        player.kill()
        player.wait()
        assert self.interrupt(slam) == 0
        return status

@pytest.fixture
def children():
    """Start child processes with `children.start(args)` / `children.mbot(*args)`; all stopped at the end."""
    kids = Children()
    yield kids
    kids.stop_all()


# Property tests draw the same examples on every run (a CI failure can always be reproduced), and no
# per-example deadline (numba compiles on first call; the machine is shared).
from hypothesis import settings  # noqa: E402

settings.register_profile("deterministic", derandomize=True, deadline=None)
settings.load_profile("deterministic")
