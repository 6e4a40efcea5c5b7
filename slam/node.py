"""The SLAM node: LIDAR and ODOMETRY in; SLAM_POSE, SLAM_STATUS, SLAM_MAP and SLAM_PARTICLES out."""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Iterable
from dataclasses import dataclass

from lcmtypes import lidar_t, odometry_t, pose_xyt_t
from mbot import channels
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.messages import (MessageError, grid_to_msg, particles_encoded, pose_from_msg, pose_to_msg, scan_from_msg,
                           slam_status_to_msg)
from mbot.runtime import Node, Subscription, Timer
from mbot.scan import LidarScan
from mbot.slam_status import GLOBAL, MAPPING, SlamStatus
from mbot.staleness import SilenceWatch, StalenessParams
from slam import autosave
from mbot.pose_track import PoseTrack, PoseTrackParams
from slam.graph_slam import GraphSlam
from slam.resume import resumed_slam
from slam.scan_sync import WHY, Drop, Placed, ScanSync, ScanSyncParams
from slam.evaluation import Recording
from slam.slam import LOCALIZATION_ONLY, MAPPING_ONLY, Slam, SlamParams, make_slam
from slam.truth_map import TruthMapParams, TruthMapper


class PoseSource(str, enum.Enum):
    """Where SLAM takes the pose at each scan from; the value is the channel."""

    ODOMETRY = channels.ODOMETRY
    TRUE_POSE = channels.TRUE_POSE     # mapping-only: the simulator's or a dataset's true pose
    SLAM_POSE = channels.SLAM_POSE     # mapping-only: another SLAM's poses


POSE_SOURCES = tuple(source.value for source in PoseSource)


@dataclass(frozen=True)
class SlamNodeParams:
    """The node around `Slam`: where poses come from, what it publishes how often, what it saves."""

    slam: SlamParams = SlamParams()
    pose_source: PoseSource = PoseSource.ODOMETRY   # mapping-only may map from TRUE_POSE or SLAM_POSE instead
    start_pose: Pose | None = None         # None: the true pose at the first scan if TRUE_POSE is heard, else 0 0 0
    map_period_s: float = 1.0
    sync: ScanSyncParams = ScanSyncParams()   # how long a pose is held for a scan, how late a scan may come
    particles_published: int = 200         # at most this many particles in each SLAM_PARTICLES (0: none)
    autosave_prefix: str | None = None     # save map and pose to PREFIX.map and PREFIX.pose ...
    autosave_period_s: float = 5.0         # ... this often, and at stop
    record_trajectory: bool = False        # keep every estimate and TRUE_POSE for evaluation (log replays)
    # also map scans at the TRUE_POSE (`SlamNode.truth_map`): the world as the lidar saw it, whatever SLAM made
    # of it, for evaluation (what was explored, where SLAM's own map is shifted by its drift)
    truth_map: TruthMapParams | None = None
    input_timeout: StalenessParams = StalenessParams(floor_s=2.0)   # LIDAR or the pose source silent this long
                                                                    # (once heard) is reported
    seed: int = 0

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "pose_source", PoseSource(self.pose_source))
        except ValueError:
            raise ValueError(f"pose source must be one of {', '.join(POSE_SOURCES)}, got '{self.pose_source}'") \
                from None
        if self.pose_source is not PoseSource.ODOMETRY and self.slam.mode != MAPPING_ONLY:
            raise ValueError("only mapping-only SLAM takes its poses from a source other than ODOMETRY")
        if not (self.map_period_s > 0 and self.autosave_period_s > 0 and self.particles_published >= 0):
            raise ValueError("map and autosave periods must be positive, particles_published non-negative")


@dataclass
class SlamNodeStats:
    """What the node did with the scans placed (running totals); `ScanSync`, the pose tracks and `Slam`
    count the rest."""

    scans_processed: int = 0
    input_silences: int = 0          # times LIDAR or the pose source fell silent for the input timeout


class SlamNode(Node):
    """Runs `Slam` on each scan with the source pose interpolated at the scan's reference time.

    `slam.scan_sync.ScanSync` places each scan on the pose source's clock (by its beam times, however late it
    arrives, else by utime), holds the source's latest pose briefly when the source lags, and drops (counting
    each by reason) what it cannot place: a scan laid on the map at a pose from before the source fell
    silent would draw walls where the robot has since turned, and without SLAM_POSE the robot stops.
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
        horizon = PoseTrackParams(horizon_s=params.sync.max_lateness_s)   # the history late scans are placed in
        self.odometry = PoseTrack(dataclasses.replace(horizon, correct_jumps=True))
        self.true_pose = PoseTrack(horizon)
        self.slam_pose_in = PoseTrack(horizon)
        self.tracks = {PoseSource.ODOMETRY: self.odometry, PoseSource.TRUE_POSE: self.true_pose,
                       PoseSource.SLAM_POSE: self.slam_pose_in}
        self.source = self.tracks[params.pose_source]
        self.sync = ScanSync(self.source, params.sync)
        self.record = Recording()          # filled with record_trajectory
        self.truth_map = None if params.truth_map is None else TruthMapper(params.truth_map, params.slam)
        self._published_updates = 0
        self._status: SlamStatus | None = None   # the last status published
        self._warned: set[str] = set()
        self.inputs = SilenceWatch((channels.LIDAR, params.pose_source.value), params.input_timeout)

    def subscriptions(self) -> Iterable[Subscription]:
        subs = [Subscription(channels.LIDAR, lidar_t, self.on_lidar),
                Subscription(channels.ODOMETRY, odometry_t, self.on_odometry),
                Subscription(channels.TRUE_POSE, pose_xyt_t, self.on_true_pose)]
        if self.params.pose_source is PoseSource.SLAM_POSE:
            subs.append(Subscription(channels.SLAM_POSE, pose_xyt_t, self.on_slam_pose))
        return subs

    def timers(self) -> Iterable[Timer]:
        timers = [Timer(self.params.map_period_s, self.publish_map),
                  Timer(self.params.input_timeout.floor_s / 4, self.watch_inputs)]
        if self.params.autosave_prefix:
            timers.append(Timer(self.params.autosave_period_s, self.save))
        return timers

    def stop(self) -> None:
        self._process(flush=True)
        if self.params.autosave_prefix:
            self.save()
        self.log.info("%s", self.summary())

    def summary(self) -> str:
        """One line: scans received and processed, the drops by reason, and every other problem counted."""
        return summary_line(self.counts(), self.sync.stats.dropped)

    # input

    def on_lidar(self, msg: lidar_t) -> None:
        self._heard(channels.LIDAR)
        try:
            scan = scan_from_msg(msg)
        except MessageError:
            self.sync.offer(None)
            raise  # the runtime counts and logs it as a malformed message
        self.sync.offer(scan)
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
            self.record.truth.append(pose)
        if self.source is self.true_pose or self.slam is None:   # the first scan may wait for its start pose
            self._process()

    def on_slam_pose(self, msg: pose_xyt_t) -> None:
        self._heard(channels.SLAM_POSE)
        self.slam_pose_in.add(pose_from_msg(msg))
        self._process()

    def watch_inputs(self) -> None:
        """Say when LIDAR or the pose source, once heard, has been silent for longer than its input timeout."""
        for channel, age in self.inputs.newly_silent(self.now_us()):
            self.stats.input_silences += 1
            self.log.warning("no %s for %.1f s: SLAM is %s", channel, age,
                             "blind" if channel == channels.LIDAR else "without poses")

    def _heard(self, channel: str) -> None:
        back_after_s = self.inputs.heard(channel, self.now_us())
        if back_after_s is not None:
            self.log.info("%s is back after %.1f s", channel, back_after_s)

    # processing

    def _process(self, flush: bool = False) -> None:
        start_track = self.true_pose if self.slam is None and self.params.start_pose is None else None
        while True:
            placed = self.sync.next_placed(flush, also_covered_by=start_track)
            self._warn_drops()
            if placed is None:
                return
            self._handle(placed, self._judge_jump(placed.scan, placed.scan.utime, placed.pose))
            start_track = None

    def _warn_drops(self) -> None:
        source = self.params.pose_source.value
        for drop in self.sync.take_drops():
            message = WHY[drop].format(source=source, horizon=self.params.sync.max_lateness_s)
            if drop is Drop.BEFORE_FIRST_POSE:   # every start-up has some: the lidar wakes before the odometry
                if "before_first_pose" not in self._warned:
                    self._warned.add("before_first_pose")
                    self.log.info("%s", message)
            else:
                self._warn_once(f"drop_{drop.value}", message)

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

    def _handle(self, placed: Placed, source_pose: Pose) -> None:
        scan = placed.scan
        if self.slam is None:
            self.slam = first_slam(self.params, scan, source_pose, self.true_pose, self.map, self.resume)
            if self.resume is not None:
                start = self.slam.start_pose
                self.log.info("resuming at (%.3f, %.3f, %.3f) on the saved map", start.x, start.y, start.theta)
        elif not placed.continuous:
            self.slam.break_continuity()
        before = dataclasses.replace(self.slam.stats.beams)
        pose = self.slam.update(scan, source_pose, sweep_start=placed.sweep_start)
        self.stats.scans_processed += 1
        if self.truth_map is not None:
            self.truth_map.add(scan, self.true_pose)
        self._warn_bad_beams(before)
        if self.params.record_trajectory:
            self.record.add_estimate(pose, source_pose)
        if isinstance(self.slam, GraphSlam) and self.slam.map_corrected:
            self.publish_map()   # a loop closure moved the map: the corrected map goes out with the corrected pose
        if self.params.pose_source is not PoseSource.SLAM_POSE:
            self.publish(channels.SLAM_POSE, pose_to_msg(pose))
        self._publish_status(pose)
        if self.slam.stats.filter_updates != self._published_updates:
            self._published_updates = self.slam.stats.filter_updates
            self.publish_particles(pose.utime)

    # output

    def publish_map(self) -> None:
        """SLAM_MAP (numpy-encoded in one block, `GridMessage`); a SLAM_STATUS saying why while no scan is usable."""
        if self.slam is not None and self.slam.grid is not None:
            self.publish(channels.SLAM_MAP, grid_to_msg(self.slam.grid, self.now_us()))
        elif self.sync.stats.scans_received:
            # scans come and none could be processed: say so (the viewer shows why) rather than stay silent
            mode = GLOBAL if self.params.slam.mode == LOCALIZATION_ONLY else MAPPING
            status = self._counted(SlamStatus(self.now_us(), mode, False))
            self.publish(channels.SLAM_STATUS, slam_status_to_msg(status))

    def _counted(self, status: SlamStatus) -> SlamStatus:
        sync = self.sync.stats
        closures = getattr(self.slam.stats, "loop_closures_accepted", 0) if self.slam is not None else 0
        return dataclasses.replace(status, scans_processed=self.stats.scans_processed,
                                   scans_dropped=sync.scans_dropped, main_drop_reason=sync.main_drop_reason,
                                   loop_closures=closures)

    def _publish_status(self, pose: Pose) -> None:
        assert self.slam is not None
        status = self._counted(self.slam.status(pose.utime))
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
        out = dataclasses.asdict(self.sync.stats)
        out.update(dataclasses.asdict(self.stats), scans_dropped=self.sync.stats.scans_dropped)
        for label, track in (("odometry", self.odometry), ("true_pose", self.true_pose),
                             ("slam_pose_in", self.slam_pose_in)):
            for key, value in dataclasses.asdict(track.stats).items():
                if key != "accepted":
                    out[f"{label}_{key}"] = value
        if self.slam is not None:
            out.update(slam_counts(self.slam))
        return out

    def _warn_bad_beams(self, before) -> None:
        beams = self.slam.stats.beams if self.slam is not None else before
        if beams.not_finite > before.not_finite or beams.negative > before.negative:
            self._warn_once("bad_beams", "dropping beams with NaN, infinite or negative ranges")

    def _warn_once(self, key: str, message: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.log.warning("%s (counted; see the summary at exit)", message, extra={"limit_key": key})


def slam_counts(slam: Slam | GraphSlam) -> dict[str, int]:
    """The counters of a running SLAM (either method), by name."""
    s = slam.stats
    out = dict(filter_updates=s.filter_updates, scans_without_beams=s.scans_without_beams,
               scans_with_bad_pose=s.scans_with_bad_pose, scans_not_mapped=s.scans_not_mapped,
               map_grown=slam.mapper.times_grown, beams_clipped=slam.mapper.beams_clipped)
    out.update({f"beams_{k}": v for k, v in dataclasses.asdict(s.beams).items()})
    if isinstance(slam, GraphSlam):
        out.update(graph_nodes=s.nodes, submaps=s.submaps, tracking_failures=s.tracking_failures,
                   loop_closures_found=s.loop_closures_found, loop_closures_accepted=s.loop_closures_accepted)
    return out


def summary_line(counts: dict[str, int], dropped: dict[str, int]) -> str:
    """One line from a node's `counts()` and its drops by reason: scans received, processed and dropped (why),
    then every other counter that is not zero."""
    reasons = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in dropped.items())
    quiet = {"scans_received", "scans_processed", "scans_placed", "scans_dropped", "filter_updates",
             "beams_used", "scans_not_mapped", *(f"scans_{k}" for k in dropped)}
    others = ", ".join(f"{k} {v}" for k, v in counts.items() if v and k not in quiet)
    return (f"{counts['scans_received']} scans, {counts['scans_processed']} processed, {counts['scans_dropped']} "
            "dropped" + (f" ({reasons})" if reasons else "") + (f"; {others}" if others else ""))


def first_slam(p: SlamNodeParams, scan: LidarScan, source_pose: Pose, true_pose: PoseTrack,
               grid: OccupancyGrid | None, resume: autosave.SavedState | None) -> Slam | GraphSlam:
    """The SLAM the first scan starts: on the saved state when resuming, else at `p.start_pose`, the true pose
    at the scan's time, or the origin."""
    if resume is not None:
        return resumed_slam(p.slam, resume, scan, source_pose, p.seed)
    start = p.start_pose if p.start_pose is not None else true_pose.at(scan.utime, hold=True)
    return make_slam(p.slam, start_pose=start or Pose(0.0, 0.0, 0.0), grid=grid, seed=p.seed)
