"""Logs whose robot is already turning at the first scan: cuts of a log, each starting while it turns.

    .venv/bin/python scripts/make_turning_logs.py [LOG] [OUT_DIR] [COUNT]

Our own logs all start standing still, which hides how SLAM starts: the first scan needs the moving-scan
correction too, and its start pose interpolated at its time. Each cut keeps every event from a moment the
true pose turns faster than 0.5 rad/s (at least 5 s apart), for 20 s. Replay each with
`mbot slam --log OUT_DIR/turning_K.log --out DIR` for the RMS errors.
"""

from __future__ import annotations

import sys
from pathlib import Path

import lcm
import numpy as np

from lcmtypes import pose_xyt_t


def turning_times_us(path: Path, min_rate_radps: float = 0.5, spacing_s: float = 5.0) -> list[int]:
    """Times of TRUE_POSE samples where the robot turns faster than `min_rate_radps`, `spacing_s` apart."""
    poses = [pose_xyt_t.decode(e.data) for e in lcm.EventLog(str(path), "r") if e.channel == "TRUE_POSE"]
    t = np.array([p.utime for p in poses], float)
    theta = np.unwrap([p.theta for p in poses])
    rate = np.gradient(theta, t * 1e-6)
    out: list[int] = []
    for k in np.flatnonzero(np.abs(rate) > min_rate_radps):
        if not out or t[k] - out[-1] >= spacing_s * 1e6:
            out.append(int(t[k]))
    return out


def cut(path: Path, out: Path, start_us: int, duration_s: float = 20.0) -> int:
    """Write the events of `path` whose log time lies in [start, start + duration) to `out` (our logs' times
    are the robot's clock, the clock of its TRUE_POSE); returns the number of events written."""
    end_us = start_us + round(duration_s * 1e6)
    written = 0
    log = lcm.EventLog(str(out), "w", overwrite=True)
    for event in lcm.EventLog(str(path), "r"):
        if start_us <= event.timestamp < end_us:
            log.write_event(event.timestamp, event.channel, event.data)
            written += 1
    log.close()
    return written


def main(log: str = "logs/obstacle_slam_10mx10m_5cm.log", out_dir: str = "out/turning", count: str = "6") -> int:
    source, out = Path(log), Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for k, start_us in enumerate(turning_times_us(source)[:int(count)]):
        path = out / f"turning_{k}.log"
        print(f"{path}: {cut(path=source, out=path, start_us=start_us)} events from {start_us / 1e6:.3f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(*sys.argv[1:]))
