"""The SLAM node: LIDAR and ODOMETRY in; SLAM_POSE, SLAM_STATUS, SLAM_MAP and SLAM_PARTICLES out."""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from lcmtypes import lidar_t, odometry_t, pose_xyt_t
from mbot import channels
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.messages import (Encoded, MessageError, checked_utime, grid_encoded, particles_encoded, pose_from_msg,
                           pose_to_msg, restamped, scan_from_msg, slam_status_to_msg)
from mbot.runtime import Node, Subscription, Timer
from mbot.scan import LidarScan
from mbot.slam_status import SlamStatus
from slam import autosave
from slam.beams import reference_time_us
from slam.frames import compose, relative_pose
from slam.pose_track import PoseTrack, PoseTrackParams
from slam.graph_slam import GraphSlam
from slam.slam import LOCALIZATION_ONLY, MAPPING_ONLY, Slam, SlamParams, make_slam
from slam.time_order import Order, TimeOrder

POSE_SOURCES = (channels.ODOMETRY, channels.TRUE_POSE, channels.SLAM_POSE)


@dataclass(frozen=True)
class SlamNodeParams:
    """The node around `Slam`: where poses come from, what it publishes how often, what it saves."""

    slam: SlamParams = SlamParams()
    pose_source: str = channels.ODOMETRY   # mapping-only may map from TRUE_POSE or SLAM_POSE instead
    start_pose: Pose | None = None         # None: the true pose at the first scan if TRUE_POSE is heard, else 0 0 0
    map_period_s: float = 1.0
    max_hold_s: float = 0.2                # a source pose older than this is never held for a scan (dropped instead)
    particles_published: int = 200         # at most this many particles in each SLAM_PARTICLES (0: none)
    autosave_prefix: str | None = None     # save map and pose to PREFIX.map and PREFIX.pose ...
    autosave_period_s: float = 5.0         # ... this often, and at stop
    record_trajectory: bool = False        # keep every estimate and TRUE_POSE for evaluation (log replays)
    input_timeout_s: float = 2.0           # LIDAR or the pose source silent this long (once heard) is reported
    seed: int = 0

    def __post_init__(self) -> None:
        if self.pose_source not in POSE_SOURCES:
            raise ValueError(f"pose source must be one of {', '.join(POSE_SOURCES)}, got '{self.pose_source}'")
        if self.pose_source != channels.ODOMETRY and self.slam.mode != MAPPING_ONLY:
            raise ValueError("only mapping-only SLAM takes its poses from a source other than ODOMETRY")
        if not (self.map_period_s > 0 and self.autosave_period_s > 0 and self.particles_published >= 0
                and self.input_timeout_s > 0 and self.max_hold_s >= 0):
            raise ValueError("map and autosave periods and the input timeout must be positive, "
                             "particles_published and max_hold_s non-negative")


@dataclass
class SlamNodeStats:
    """What the node did with its input (running totals); the pose tracks and `Slam` count the rest."""

    scans_received: int = 0
    scans_malformed: int = 0         # num_ranges disagreeing with the arrays (also counted by the runtime)
    scans_repeated: int = 0          # utime equal to the previous scan's: dropped
    scans_out_of_order: int = 0      # utime older than the previous scan's: dropped
    scan_clock_restarts: int = 0     # the lidar's clock went back (see slam.time_order): a new start
    scans_without_pose: int = 0      # no source pose within max_hold_s of the scan (none yet, silent, clocks apart)
    scans_with_held_pose: int = 0    # the source had not reached the scan's time: its latest pose was used
    scans_processed: int = 0
    input_silences: int = 0          # times LIDAR or the pose source fell silent for input_timeout_s


class SlamNode(Node):
    """Runs `Slam` on each scan with the source pose interpolated at the scan's reference time.

    A scan waits until the pose source has a sample at or after its time (odometry usually lags the lidar
    by a few milliseconds); if the next scan arrives first, the latest source pose is held, when it is at most
    `max_hold_s` older than the scan. Otherwise the scan is dropped: a scan laid on the map at a pose from
    before the source fell silent would draw walls where the robot has since turned, and without SLAM_POSE
    the robot stops.
    """

    name = "slam"

    def __init__(self, params: SlamNodeParams = SlamNodeParams(), grid: OccupancyGrid | None = None,
                 resume: autosave.SavedState | None = None) -> None:
        super().__init__()
        if params.slam.mode == LOCALIZATION_ONLY and grid is None and resume is None:
            raise ValueError("localization-only SLAM needs a map")
        self.params = params
        self.map = grid
        self.resume = resume
        self.slam: Slam | GraphSlam | None = None
        self.stats = SlamNodeStats()
        self.odometry = PoseTrack(PoseTrackParams(correct_jumps=True))
        self.true_pose = PoseTrack()
        self.slam_pose_in = PoseTrack()
        self.source = {channels.ODOMETRY: self.odometry, channels.TRUE_POSE: self.true_pose,
                       channels.SLAM_POSE: self.slam_pose_in}[params.pose_source]
        self.trajectory: list[Pose] = []   # every estimate, with record_trajectory
        self.dead_reckoning: list[Pose] = []  # the source pose at each scan, moved to start where SLAM did
        self.truth: list[Pose] = []        # every TRUE_POSE, with record_trajectory
        self._pending: deque[LidarScan] = deque()
        self._scan_order = TimeOrder()
        self._stepped_scan_utime: int | None = None   # the first scan accepted after a run of them
        self._first_source: Pose | None = None
        self._published_updates = 0
        self._status: SlamStatus | None = None   # the last status published
        self._map_encoded: tuple[tuple, Encoded] | None = None  # (map version, its SLAM_MAP bytes)
        self._warned: set[str] = set()
        self._heard_us: dict[str, int] = {}    # the inputs watched for silence: when each was last heard
        self._silent: set[str] = set()

    def subscriptions(self) -> Iterable[Subscription]:
        subs = [Subscription(channels.LIDAR, lidar_t, self.on_lidar),
                Subscription(channels.ODOMETRY, odometry_t, self.on_odometry),
                Subscription(channels.TRUE_POSE, pose_xyt_t, self.on_true_pose)]
        if self.params.pose_source == channels.SLAM_POSE:
            subs.append(Subscription(channels.SLAM_POSE, pose_xyt_t, self.on_slam_pose))
        return subs

    def timers(self) -> Iterable[Timer]:
        timers = [Timer(self.params.map_period_s, self.publish_map),
                  Timer(self.params.input_timeout_s / 4, self.watch_inputs)]
        if self.params.autosave_prefix:
            timers.append(Timer(self.params.autosave_period_s, self.save))
        return timers

    def stop(self) -> None:
        self._process(flush=True)
        if self.params.autosave_prefix:
            self.save()
        problems = {k: v for k, v in self.counts().items() if v and k not in ("scans_received", "scans_processed",
                                                                              "filter_updates", "beams_used",
                                                                              "scans_not_mapped")}
        self.log.info("%d scans, %d processed%s", self.stats.scans_received, self.stats.scans_processed,
                      "; " + ", ".join(f"{k} {v}" for k, v in problems.items()) if problems else "")

    # input

    def on_lidar(self, msg: lidar_t) -> None:
        self._heard(channels.LIDAR)
        self.stats.scans_received += 1
        try:
            scan = scan_from_msg(msg)
        except MessageError:
            self.stats.scans_malformed += 1
            raise  # the runtime counts and logs it as a malformed message
        checked_utime(scan.utime, "lidar_t")
        order = self._scan_order.offer(scan.utime, scan)
        if order is Order.RESTART:
            # the lidar's clock went back (or the scans before were stamped far ahead): start again there
            self.stats.scan_clock_restarts += 1
            self.stats.scans_out_of_order -= self._scan_order.restart_after - 1  # counted when held
            self.stats.scans_without_pose += len(self._pending)
            self._pending.clear()
            self._pending.extend(self._scan_order.take_held())
            self._warn_once("scan_restart", "scan utimes went back by more than a second: starting again there")
        elif order is not Order.NEXT:
            if order is Order.REPEATED:
                self.stats.scans_repeated += 1
            else:
                self.stats.scans_out_of_order += 1
            self._warn_once("scan_order", "dropping scans whose utime does not increase")
            return
        else:
            if self._scan_order.stepped:  # the lidar's clock stepped back a little: it does not follow the last
                self._stepped_scan_utime = scan.utime
            self._pending.append(scan)
        self._process()

    def on_odometry(self, msg: odometry_t) -> None:
        self._heard(channels.ODOMETRY)
        if not self.odometry.add(pose_from_msg(msg)):
            self._warn_once("odometry_order", "dropping odometry whose utime does not increase")
        elif self.odometry.stats.jumps and "odometry_jump" not in self._warned:
            self._warn_once("odometry_jump", "odometry jumped (reset?); continuing from the pose before the jump")
        if self.source is self.odometry:
            self._process()

    def on_true_pose(self, msg: pose_xyt_t) -> None:
        self._heard(channels.TRUE_POSE)
        pose = pose_from_msg(msg)
        if self.true_pose.add(pose) and self.params.record_trajectory:
            self.truth.append(pose)
        if self.source is self.true_pose:
            self._process()

    def on_slam_pose(self, msg: pose_xyt_t) -> None:
        self._heard(channels.SLAM_POSE)
        self.slam_pose_in.add(pose_from_msg(msg))
        self._process()

    def watch_inputs(self) -> None:
        """Say when LIDAR or the pose source, once heard, has been silent for `input_timeout_s`."""
        now = self.now_us()
        for channel, heard_us in self._heard_us.items():
            quiet_s = (now - heard_us) / 1e6
            if quiet_s >= self.params.input_timeout_s and channel not in self._silent:
                self._silent.add(channel)
                self.stats.input_silences += 1
                self.log.warning("no %s for %.1f s: SLAM is %s", channel, quiet_s,
                                 "blind" if channel == channels.LIDAR else "without poses")

    def _heard(self, channel: str) -> None:
        if channel not in (channels.LIDAR, self.params.pose_source):
            return
        now = self.now_us()
        if channel in self._silent:
            self._silent.discard(channel)
            self.log.info("%s is back after %.1f s", channel, (now - self._heard_us[channel]) / 1e6)
        self._heard_us[channel] = now

    # processing

    def _process(self, flush: bool = False) -> None:
        hold_us = self.params.max_hold_s * 1e6
        while self._pending:
            scan = self._pending[0]
            t_ref = reference_time_us(scan)
            pose = self.source.at(t_ref)
            if pose is None and len(self._pending) == 1 and not flush:
                return  # wait for the source to pass this scan's time
            latest, earliest = self.source.latest, self.source.earliest
            if latest is None or t_ref - latest.utime > hold_us or earliest.utime - t_ref > hold_us:
                # nothing near the scan's time: the source fell silent, or its clock and the lidar's differ
                self._pending.popleft()
                self.stats.scans_without_pose += 1
                self._warn_once("no_pose", f"no {self.params.pose_source} near the scans' times: dropping scans")
                continue
            if pose is None:
                pose = self.source.at(t_ref, hold=True)
                self.stats.scans_with_held_pose += 1
            self._pending.popleft()
            self._handle(scan, self._judge_jump(scan, t_ref, pose))

    def _judge_jump(self, scan: LidarScan, t_ref: int, pose: Pose) -> Pose:
        """The odometry pose for a scan, after the scan has judged an odometry jump before it: a reset stays
        corrected; motion the odometry missed (it stood frozen while the robot moved) is followed."""
        track = self.odometry
        jump_utime = track.unjudged_jump_utime
        if self.source is not track or jump_utime is None or t_ref < jump_utime or self.slam is None:
            return pose
        alternative = track.as_if_followed(pose)
        follow = self.slam.agrees_better(scan, pose, alternative)
        track.judge_jump(follow)
        if follow:
            self.log.warning("the odometry jump was motion the odometry had missed (the scan says so): following it")
            # when the robot made that motion is unknown: spreading it over this scan's beams would skew them
            self.slam.break_continuity()
            return alternative
        return pose

    def _handle(self, scan: LidarScan, source_pose: Pose) -> None:
        if self.slam is None:
            self.slam = self._make_slam(scan, source_pose, reference_time_us(scan))
        elif scan.utime == self._stepped_scan_utime:
            self.slam.break_continuity()
        before = dataclasses.replace(self.slam.stats.beams)
        pose = self.slam.update(scan, source_pose)
        self.stats.scans_processed += 1
        self._warn_bad_beams(before)
        if self.params.record_trajectory:
            self.trajectory.append(pose)
            first_estimate, first_source = self.trajectory[0], self._first_source or source_pose
            self._first_source = first_source
            self.dead_reckoning.append(compose(first_estimate, relative_pose(first_source, source_pose), pose.utime))
        if self.params.pose_source != channels.SLAM_POSE:
            self.publish(channels.SLAM_POSE, pose_to_msg(pose))
        self._publish_status(pose)
        if self.slam.stats.filter_updates != self._published_updates:
            self._published_updates = self.slam.stats.filter_updates
            self.publish_particles(pose.utime)

    def _make_slam(self, scan: LidarScan, source_pose: Pose, t_ref: int) -> Slam | GraphSlam:
        p = self.params
        if self.resume is None:
            start = p.start_pose if p.start_pose is not None else self.true_pose.at(t_ref, hold=True)
            return make_slam(p.slam, start_pose=start or Pose(0.0, 0.0, 0.0), grid=self.map, seed=p.seed)
        candidates = self.resume.resume_candidates(source_pose)
        slam = Slam(p.slam, start_pose=candidates[0], grid=self.resume.grid, seed=p.seed)
        # the first scan on the saved map says which: moved by the odometry since the save, or not moved
        through_walls = [slam.rays_through_walls(scan, c) for c in candidates]
        if None not in through_walls:
            slam.start_pose = candidates[int(np.argmin(through_walls))]
        start = slam.start_pose
        self.log.info("resuming at (%.3f, %.3f, %.3f) on the saved map", start.x, start.y, start.theta)
        return slam

    # output

    def publish_map(self) -> None:
        """SLAM_MAP; encoded again only when the map has changed since the last one (a big map is megabytes)."""
        if self.slam is not None and self.slam.grid is not None:
            key = (self.slam.mapper.version, id(self.slam.grid))
            if self._map_encoded is None or self._map_encoded[0] != key:
                self._map_encoded = (key, grid_encoded(self.slam.grid, self.now_us()))
            self.publish(channels.SLAM_MAP, restamped(self._map_encoded[1], self.now_us()))

    def _publish_status(self, pose: Pose) -> None:
        assert self.slam is not None
        status = self.slam.status(pose.utime)
        before = self._status
        if before is not None and status.recoveries > before.recoveries:
            self.log.warning("the scans no longer fit the particles (kidnapped?): spreading them over the map")
        elif status.localized and before is not None and not before.localized:
            self.log.info("localized at (%.2f, %.2f, %.2f); particle spread %.3f m, %.3f rad", pose.x, pose.y,
                          pose.theta, status.position_spread_m, status.heading_spread_rad)
        self._status = status
        self.publish(channels.SLAM_STATUS, slam_status_to_msg(status))

    def publish_particles(self, utime: int) -> None:
        count = self.params.particles_published
        if count == 0 or self.slam is None:
            return
        poses, weights = self.slam.particles()
        stride = max(1, math.ceil(poses.shape[0] / count))
        self.publish(channels.SLAM_PARTICLES, particles_encoded(poses[::stride], weights[::stride], utime))

    def save(self) -> None:
        """Write the map and the latest pose (with its odometry) under the autosave prefix."""
        slam = self.slam
        if self.params.autosave_prefix and slam is not None and slam.grid is not None and slam.pose is not None:
            odometry = slam.last_odometry
            assert odometry is not None
            try:
                autosave.save(self.params.autosave_prefix, slam.grid, slam.pose, odometry)
            except OSError as err:
                self._warn_once("autosave", f"cannot autosave to {self.params.autosave_prefix}: {err}")

    # accounting

    def counts(self) -> dict[str, int]:
        """Every counter of the node, its pose tracks and its Slam, by name."""
        out = dataclasses.asdict(self.stats)
        for label, track in (("odometry", self.odometry), ("true_pose", self.true_pose),
                             ("slam_pose_in", self.slam_pose_in)):
            for key, value in dataclasses.asdict(track.stats).items():
                if key != "accepted":
                    out[f"{label}_{key}"] = value
        if self.slam is not None:
            s = self.slam.stats
            out.update(filter_updates=s.filter_updates, scans_without_beams=s.scans_without_beams,
                       scans_with_bad_pose=s.scans_with_bad_pose, scans_not_mapped=s.scans_not_mapped,
                       map_grown=self.slam.mapper.times_grown,
                       beams_clipped=self.slam.mapper.beams_clipped)
            out.update({f"beams_{k}": v for k, v in dataclasses.asdict(s.beams).items()})
            if isinstance(self.slam, GraphSlam):
                out.update(graph_nodes=s.nodes, submaps=s.submaps, tracking_failures=s.tracking_failures,
                           loop_closures_found=s.loop_closures_found, loop_closures_accepted=s.loop_closures_accepted)
        return out

    def _warn_bad_beams(self, before) -> None:
        beams = self.slam.stats.beams if self.slam is not None else before
        if beams.not_finite > before.not_finite or beams.negative > before.negative:
            self._warn_once("bad_beams", "dropping beams with NaN, infinite or negative ranges")

    def _warn_once(self, key: str, message: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.log.warning("%s (counted; see the summary at exit)", message, extra={"limit_key": key})
