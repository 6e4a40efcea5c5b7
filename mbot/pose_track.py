"""A time series of poses from one source (odometry, true pose), interpolated at the times scans need."""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from mbot.geometry import Pose, compose, interpolate, relative_pose
from mbot.time_order import Order, TimeOrder

IDENTITY = Pose(0.0, 0.0, 0.0)


@dataclass(frozen=True)
class PoseTrackParams:
    """How much history to keep and what counts as a jump (odometry reset or glitch)."""

    horizon_s: float = 10.0             # poses kept at least this long: how late a scan may come and be placed
    correct_jumps: bool = False         # odometry: continue smoothly across a jump instead of following it
    restart_backstep_s: float = 1.0     # poses this much older than the latest ...
    restart_after: int = 3              # ... this many in a row: the source's clock went back (see TimeOrder)
    jump_min_m: float = 0.05            # a step this long ...
    jump_speed_mps: float = 3.0         # ... faster than this (well above the MBot's ~1 m/s) is a jump
    jump_min_rad: float = 0.2           # likewise for turns
    jump_turn_rate_radps: float = 4 * math.pi


@dataclass
class PoseTrackStats:
    accepted: int = 0
    repeated: int = 0        # a utime already seen: dropped
    out_of_order: int = 0    # a utime older than the latest: dropped (or held, see TimeOrder)
    restarts: int = 0        # the source's clock went back: the track started again
    jumps: int = 0           # steps too large to be motion (corrected when correct_jumps)
    jumps_followed: int = 0  # corrected jumps judged afterwards to be motion (`judge_jump`): followed after all
    not_finite: int = 0


class PoseTrack:
    """Poses in time order; `at(utime)` interpolates between the two around `utime`.

    With `correct_jumps`, a step no robot can make (an odometry reset, say) is taken as no motion: later
    poses are re-expressed so that the track continues from where it was.

    When the source's clock goes back (`TimeOrder`), the track goes on from the new poses. When they are older
    than all of it (a log looped), or several poses lie after their time and the raw pose goes on from where
    it was (the clock stepped back), every older pose is dropped (nothing is interpolated across the step) and,
    with `correct_jumps`, the track goes on from its latest pose; else the poses after their time are dropped
    (garbage utimes far ahead) and it goes on from where it was at their time. A pose accepted after a run of poses dropped as a little late (the clock stepped
    back by less than `restart_backstep_s`) likewise starts the history again, and its step is never taken
    for a jump: the utimes say nothing of how long the robot took to make it.

    A corrected jump may also be motion the odometry missed (it stood frozen while the robot moved): until
    `judge_jump` settles it, `unjudged_jump_utime` says from when, and `as_if_followed` gives any later pose
    as it would be had the jump been followed.
    """

    def __init__(self, params: PoseTrackParams = PoseTrackParams()) -> None:
        self.params = params
        self.stats = PoseTrackStats()
        self._utimes: list[int] = []
        self._poses: list[Pose] = []
        self._correction = IDENTITY   # corrected pose = correction composed with the raw pose
        self._last_raw: Pose | None = None
        self._order = TimeOrder(round(params.restart_backstep_s * 1e6), params.restart_after)
        self._unjudged: tuple[int, Pose, Pose] | None = None   # last corrected jump: utime, correction before, after
        self.trimmed = False          # whether poses older than the horizon were ever let go

    def __len__(self) -> int:
        return len(self._poses)

    @property
    def latest(self) -> Pose | None:
        return self._poses[-1] if self._poses else None

    @property
    def earliest(self) -> Pose | None:
        return self._poses[0] if self._poses else None

    def add(self, pose: Pose) -> bool:
        """Append a pose (its `utime` is its time); False when it was dropped."""
        if not pose.is_finite():
            self.stats.not_finite += 1
            return False
        order = self._order.offer(pose.utime, pose)
        if order is Order.REPEATED:
            self.stats.repeated += 1
            return False
        if order in (Order.LATE, Order.HELD):
            self.stats.out_of_order += 1
            return False
        if order is Order.RESTART:
            self._restart(self._order.take_held())
            return True
        if self._order.stepped:   # the clock stepped back a little: nothing before follows this pose
            self._last_raw = None
            del self._utimes[:], self._poses[:]
        self._append(pose)
        return True

    def _restart(self, poses: list[Pose]) -> None:
        self.stats.restarts += 1
        first = poses[0]
        keep = bisect.bisect_left(self._utimes, first.utime)
        # the clock stepped back (poses of the old clock after the new ones' time, the raw pose going on where
        # it was), or a log looped; else the newest were garbage utimes far ahead, to be dropped
        last = self._last_raw
        going_on = last is not None and math.hypot(first.x - last.x, first.y - last.y) <= self.params.jump_min_m \
            and abs(math.remainder(first.theta - last.theta, 2 * math.pi)) <= self.params.jump_min_rad
        stepped = keep == 0 or (going_on and len(self._utimes) - keep > 1)
        if self.params.correct_jumps:
            here = self.latest if stepped else self.at(first.utime)
            self._correction = compose(here, relative_pose(first, IDENTITY))
        self._last_raw = None
        del self._utimes[0 if stepped else keep:], self._poses[0 if stepped else keep:]
        for pose in poses:
            self._append(pose)
        self.stats.out_of_order -= len(poses) - 1  # counted when held; taken after all

    def _append(self, pose: Pose) -> None:
        if self._last_raw is not None and self._is_jump(self._last_raw, pose):
            self.stats.jumps += 1
            if self.params.correct_jumps:
                # choose the correction that maps this raw pose onto the previous corrected one
                before = self._correction
                self._correction = compose(self._poses[-1], relative_pose(pose, IDENTITY))
                self._unjudged = (pose.utime, before, self._correction)
        self._last_raw = pose
        corrected = (pose if self._correction is IDENTITY
                     else compose(self._correction, pose))
        self._utimes.append(pose.utime)
        self._poses.append(corrected)
        self.stats.accepted += 1
        self._trim()

    @property
    def unjudged_jump_utime(self) -> int | None:
        return None if self._unjudged is None else self._unjudged[0]

    def as_if_followed(self, pose: Pose) -> Pose:
        """`pose` (of this track, after the unjudged jump) as it would be had the jump been followed."""
        assert self._unjudged is not None
        _, before, after = self._unjudged
        return compose(before, relative_pose(after, pose), pose.utime)

    def judge_jump(self, follow: bool) -> None:
        """Settle the unjudged jump: `follow` it after all (it was motion), or keep it corrected (a reset)."""
        assert self._unjudged is not None
        utime = self._unjudged[0]
        if follow:
            self.stats.jumps_followed += 1
            self._poses = [self.as_if_followed(p) if t >= utime else p for t, p in zip(self._utimes, self._poses)]
            self._correction = self._unjudged[1]
        self._unjudged = None

    def at(self, utime: int, hold: bool = False) -> Pose | None:
        """The pose at `utime`, interpolated; before the first sample, the first.

        After the latest sample: None (not known yet), or with `hold` the latest (the robot assumed still).
        """
        if not self._poses:
            return None
        k = bisect.bisect_left(self._utimes, utime)
        if k == len(self._utimes):
            last = self._poses[-1]
            return Pose(last.x, last.y, last.theta, int(utime)) if hold else None
        if self._utimes[k] == utime or k == 0:
            p = self._poses[k]
            return Pose(p.x, p.y, p.theta, int(utime))
        return interpolate(self._poses[k - 1], self._poses[k], utime)

    def _is_jump(self, a: Pose, b: Pose) -> bool:
        p = self.params
        dt_s = (b.utime - a.utime) * 1e-6
        step = math.hypot(b.x - a.x, b.y - a.y)
        turn = abs(math.remainder(b.theta - a.theta, 2 * math.pi))
        return ((step > p.jump_min_m and step > p.jump_speed_mps * dt_s)
                or (turn > p.jump_min_rad and turn > p.jump_turn_rate_radps * dt_s))

    def _trim(self) -> None:
        horizon_us = round(self.params.horizon_s * 1e6)
        cut = bisect.bisect_left(self._utimes, self._utimes[-1] - horizon_us)
        # the poses before the latest stay whatever their age: if the latest is a garbage utime far ahead,
        # a restart goes on from them
        cut = min(cut, len(self._utimes) - 8)
        if cut > 64:  # trim in batches: deleting one at a time from the front is quadratic
            del self._utimes[:cut], self._poses[:cut]
            self.trimmed = True
