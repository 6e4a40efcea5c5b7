"""`mbot import carmen SRC OUT.log`: a CARMEN laser log converted to an LCM log of LIDAR, ODOMETRY, TRUE_POSE."""

from __future__ import annotations

import argparse
import os
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import lcm
import numpy as np

from lcmtypes import odometry_t, pose_xyt_t
from mbot import channels
from mbot.cli import output_file, positive_float
from mbot.errors import UserError
from mbot.geometry import Pose
from mbot.messages import pose_to_msg, scan_to_msg
from mbot.tools.carmen_log import (FRONT, ODOMETRY_TIMES, REAR, CarmenLog, CarmenParams, between_anchors,
                                   distinct_stamps, fast_share, in_odometry_frame, laser_scan, read_carmen,
                                   robot_pose)

FORMATS = ("carmen",)
# CARMEN stamps are seconds, often from a small origin; an LCM utime must be a positive clock reading,
# so stamps below one second are moved up to start at one second
_MIN_FIRST_UTIME_US = 1_000_000


@dataclass
class ImportSummary:
    """What an import wrote: events per channel, the span of the log, and what it adjusted or skipped."""

    events: dict[str, int]
    first_utime: int
    last_utime: int
    moved: int                 # events not at their own stamp (equal or bursty stamps spread, odometry retimed)
    reordered: int             # events stamped before the line before them: given its stamp, kept in place
    echoes: int                # ODOM lines repeating the corrected pose of the laser line before them: skipped
    no_returns: int            # beams at or beyond the maximum range (or 0): written as range 0
    ignored: dict[str, int]
    odometry_between_scans: bool  # ODOM lines timed evenly between the scans around them, not by their stamps

    def line(self) -> str:
        """The summary in one line."""
        counts = ", ".join(f"{n} {c}" for c, n in self.events.items())
        timing = "evenly between the scans" if self.odometry_between_scans else "by its stamps"
        ignored = ", ".join(f"{n} {name}" for name, n in sorted(self.ignored.items()))
        return (f"{counts} over {(self.last_utime - self.first_utime) / 1e6:.1f} s; "
                f"{self.no_returns} no-return beams; {self.moved} events moved off their stamps, "
                f"{self.reordered} stamped before the line before them; odometry timed {timing}; "
                f"{self.echoes} ODOM lines echoing a corrected pose skipped"
                + (f"; ignored {ignored}" if ignored else ""))


@dataclass(frozen=True)
class _Event:
    utime: int
    channel: str
    data: bytes


def convert(log: CarmenLog, params: CarmenParams = CarmenParams(), rear_channel: str = channels.LIDAR
            ) -> tuple[list[_Event], ImportSummary]:
    """The LCM events of a parsed log, in time order, and a summary.

    Every line gets a distinct utime (`_timeline`). TRUE_POSE is the robot's pose from each FLASER line's
    corrected laser pose, moved rigidly so that at the first front scan it equals the odometry there.
    """
    items, stamps, between_scans = _timeline(log, params)
    raw = np.array([log.odometry[k][0] if kind == 0 else log.lasers[k].stamp_s for kind, k in items])
    moved = int(np.count_nonzero(stamps != raw))
    streams = [[stamp for stamp, _pose, _line in log.odometry]]
    streams += [[laser.stamp_s for laser in log.lasers if laser.laser == name] for name in (FRONT, REAR)]
    reordered = sum(int(np.count_nonzero(np.diff(stream) < 0)) for stream in streams if stream)
    shift_us = max(0, _MIN_FIRST_UTIME_US - round(float(stamps[0]) * 1e6))
    utimes = np.round(stamps * 1e6).astype(np.int64) + shift_us
    steps = np.arange(utimes.size)
    utimes = np.maximum.accumulate(utimes - steps) + steps  # strictly increasing even where rounding ties

    odometry: list[Pose] = []
    truth: list[Pose] = []
    events: list[_Event] = []
    no_returns = 0
    for position, (kind, k) in enumerate(items):
        utime = int(utimes[position])
        if kind == 0:
            pose = replace(log.odometry[k][1], utime=utime)
            odometry.append(pose)
            events.append(_Event(utime, channels.ODOMETRY, pose_to_msg(pose, odometry_t).encode()))
            continue
        laser = log.lasers[k]
        scan = laser_scan(laser, utime, log.offsets_m[laser.laser], params, log.max_ranges_m.get(laser.laser))
        no_returns += int(np.count_nonzero(scan.ranges_m == 0))
        events.append(_Event(utime, channels.LIDAR if laser.laser == FRONT else rear_channel,
                             scan_to_msg(scan).encode()))
        if laser.laser == FRONT:
            truth.append(replace(robot_pose(laser, log.offsets_m[FRONT]), utime=utime))
    # TRUE_POSE just before its scan at the same utime: mapping from it never waits for the next pose
    truth_events = [_Event(p.utime, channels.TRUE_POSE, pose_to_msg(p, pose_xyt_t).encode())
                    for p in in_odometry_frame(truth, odometry)]
    events = _merge(truth_events, events)
    counts: dict[str, int] = {}
    for event in events:
        counts[event.channel] = counts.get(event.channel, 0) + 1
    summary = ImportSummary(counts, events[0].utime, events[-1].utime, moved, reordered, log.echoes, no_returns,
                            dict(log.ignored), between_scans)
    return events, summary


def _timeline(log: CarmenLog, params: CarmenParams) -> tuple[list[tuple[int, int]], np.ndarray, bool]:
    """Every line as (kind: 0 ODOM, 1 laser; index) in time order, their stamps (s, non-decreasing), and
    whether the odometry was timed between the scans.

    Each stream's stamps are made increasing in the file's order (Intel's ODOM stamps go back by up to 0.9 s
    where its wheels did not) and their equal runs spread, then the streams are merged, the file's order
    breaking ties. Timed between the scans, the ODOM lines keep the file's order among the laser lines.
    """
    odometry_stamps = distinct_stamps([stamp for stamp, _pose, _line in log.odometry], params.same_stamp_s)
    laser_stamps = np.zeros(len(log.lasers))
    for name in (FRONT, REAR):  # the two lasers scan at the same time: each its own stream
        mine = [k for k, laser in enumerate(log.lasers) if laser.laser == name]
        if mine:
            laser_stamps[mine] = distinct_stamps([log.lasers[k].stamp_s for k in mine], params.same_stamp_s)
    between_scans = params.odometry_times == "scans" or (params.odometry_times == "auto" and fast_share(
        odometry_stamps, [pose for _stamp, pose, _line in log.odometry], params.fast_mps) > params.max_fast_share)
    lines = [(line, 0, k) for k, (_s, _pose, line) in enumerate(log.odometry)]
    lines += [(laser.line, 1, k) for k, laser in enumerate(log.lasers)]
    if not between_scans:
        own = [float(odometry_stamps[k] if kind == 0 else laser_stamps[k]) for _line, kind, k in lines]
        merged = sorted(zip(own, lines))
        return [(kind, k) for _s, (_line, kind, k) in merged], np.array([s for s, _item in merged]), False
    lines.sort()
    values = np.array([laser_stamps[k] if kind == 1 else odometry_stamps[k] for _line, kind, k in lines])
    anchors = np.array([kind == 1 for _line, kind, _k in lines])
    values[0] = min(values[0], laser_stamps.min())     # odometry before the first scan and after the last
    values[-1] = max(values[-1], laser_stamps.max())
    return [(kind, k) for _line, kind, k in lines], between_anchors(values, anchors), True


def _merge(first: list[_Event], rest: list[_Event]) -> list[_Event]:
    """Both time-ordered lists as one; at equal utimes `first`'s events come first."""
    return sorted(first + rest, key=lambda e: e.utime)  # stable: `first` precedes at ties


def write_log(events: list[_Event], out: Path) -> None:
    """Write the events as an LCM log, atomically: a temporary file beside `out`, renamed when complete."""
    handle, temporary = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".part", dir=out.parent)
    os.close(handle)
    try:
        writer = lcm.EventLog(temporary, "w", overwrite=True)
        for event in events:
            writer.write_event(event.utime, event.channel, event.data)
        writer.close()
        os.replace(temporary, out)
    except OSError as err:
        raise UserError(f"{out}: cannot write: {err.strerror or err}") from None
    finally:
        if os.path.exists(temporary):
            os.unlink(temporary)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("format", choices=FORMATS, help="the source's format")
    parser.add_argument("source", metavar="SRC", help="the log to convert (CARMEN: plain text or .gz)")
    parser.add_argument("out", metavar="OUT.log", type=output_file(), help="the LCM log to write")
    parser.add_argument("--max-range", type=positive_float, default=CarmenParams.max_range_m, metavar="M",
                        help="readings at or beyond this are no-returns, unless a PARAM robot_front_laser_max "
                             f"says otherwise (default {CarmenParams.max_range_m:g})")
    parser.add_argument("--odometry-times", choices=ODOMETRY_TIMES, default=CarmenParams.odometry_times,
                        help="ODOM lines at their stamps, or spread evenly between the laser lines around them "
                             "(stamps that arrived in bursts); auto: between the scans when the stamps would "
                             f"make over {100 * CarmenParams.max_fast_share:g} %% of the odometry's steps faster "
                             f"than {CarmenParams.fast_mps:g} m/s (default {CarmenParams.odometry_times})")
    parser.add_argument("--rear-channel", default=channels.LIDAR, metavar="CHANNEL",
                        help=f"channel for RLASER scans (default {channels.LIDAR}, beside the front scans)")


def run(args: argparse.Namespace) -> int:
    log = read_carmen(args.source)
    if not any(laser.laser == FRONT for laser in log.lasers) and args.rear_channel != channels.LIDAR:
        raise UserError(f"{args.source}: no FLASER line, and RLASER goes to {args.rear_channel}: nothing for LIDAR")
    params = CarmenParams(max_range_m=args.max_range, odometry_times=args.odometry_times)
    events, summary = convert(log, params, args.rear_channel)
    write_log(events, Path(args.out))
    rear = sum(1 for laser in log.lasers if laser.laser == REAR)
    print(f"wrote {args.out}: {summary.line()}" + (f" ({rear} of the scans from RLASER)" if rear else ""))
    return 0
