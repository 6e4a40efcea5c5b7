"""Shared fixtures: a private LCM URL per test, the venv's LCM tools, and the course's sample files."""

from __future__ import annotations

import os
import random
import shutil
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# ../shared/botlab beside the repository, or beside a folder holding it (a git worktree under /work/wt/).
BOTLAB = next((p / "shared" / "botlab" for p in REPO.parents if (p / "shared" / "botlab").is_dir()),
              REPO.parent / "shared" / "botlab")

# ../shared/datasets likewise: the real CARMEN laser logs (Intel, ACES)
DATASETS = next((p / "shared" / "datasets" for p in REPO.parents if (p / "shared" / "datasets").is_dir()),
                REPO.parent / "shared" / "datasets")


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


@pytest.fixture
def botlab() -> Path:
    """The original course's sample maps and poses; the test is skipped where they are absent."""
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


# Property tests draw the same examples on every run (a CI failure can always be reproduced), and no
# per-example deadline (numba compiles on first call; the machine is shared).
from hypothesis import settings  # noqa: E402

settings.register_profile("deterministic", derandomize=True, deadline=None)
settings.load_profile("deterministic")
