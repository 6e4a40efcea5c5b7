"""Where the repository is, and the data folders beside it (the course's `botlab`, the CARMEN `datasets`)."""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def shared_folder(name: str) -> Path:
    """`../shared/NAME` beside the repository, or beside a folder holding it (a git worktree under /work/wt/);
    the first of these that exists, else the one beside the repository (absent)."""
    return next((p / "shared" / name for p in REPO.parents if (p / "shared" / name).is_dir()),
                REPO.parent / "shared" / name)
