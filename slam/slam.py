"""SLAM without LCM: `Slam(params).update(scan, odometry_pose) -> Pose`, mapping and localizing in turn.

The loop of seed Fig. 4: each scan is scored by the sensor model against the map built from every earlier
scan, and then integrated into that map at the pose the filter estimated for it. (Read as a cycle, that is
the figure's "map, then localize against the updated map": the mapping of scan k at its estimated pose
comes before the localization of scan k+1; mapping a scan before localizing it would score it against
itself at the predicted pose and pin the filter to odometry.)
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, replace

import numpy as np

from mbot.geometry import Pose, compose, relative_pose
from mbot.grid import OccupancyGrid
from mbot.scan import LidarScan
from mbot.slam_status import MAPPING, SlamStatus
from slam.action_model import ActionModel, ActionModelParams
from slam.beams import BeamCounts, beams_at_rest, prepare_beams, reference_time_us
from slam.fixed_map_field import FixedMapField
from slam.graph_slam import GraphSlam, GraphSlamParams
from slam.global_localization import GlobalLocalizationParams, RelocalizingFilter, global_sensor_params
from slam.mapping import Mapper, MappingParams
from slam.particle_filter import ParticleFilter, ParticleFilterParams
from slam.sensor_model import SensorModelParams, make_sensor_model

class Mode(str, enum.Enum):
    """What SLAM does; the values are the names used in files and messages."""

    __str__ = str.__str__     # prints as its value

    FULL = "full"                              # map and localize
    MAPPING_ONLY = "mapping_only"              # map from poses given as truth (no filter)
    LOCALIZATION_ONLY = "localization_only"    # localize on a fixed map
    ACTION_ONLY = "action_only"                # dead reckoning through the action model; the map follows it


class Method(str, enum.Enum):
    """How full SLAM is done."""

    __str__ = str.__str__

    PF = "pf"                          # the particle filter (seed II.B)
    GRAPH = "graph"                    # submaps and a pose graph (slam.graph_slam)


FULL, MAPPING_ONLY, LOCALIZATION_ONLY, ACTION_ONLY = Mode
MODES = tuple(mode.value for mode in Mode)
PF, GRAPH = Method
METHODS = tuple(method.value for method in Method)


@dataclass(frozen=True)
class SlamParams:
    """Every SLAM setting: the mode and one parameter set per component."""

    mode: Mode = FULL
    method: Method = PF                   # how full SLAM is done; the other modes always use the particle filter's parts
    mapping: MappingParams = MappingParams()
    action: ActionModelParams = ActionModelParams()
    sensor: SensorModelParams = SensorModelParams()
    filter: ParticleFilterParams = ParticleFilterParams()
    global_localization: GlobalLocalizationParams = GlobalLocalizationParams()  # localization-only mode
    graph: GraphSlamParams = GraphSlamParams()  # method graph
    max_scan_interval_s: float = 1.0   # longer gaps between scans get no moving-scan correction
    # Once the robot has driven, full SLAM and action-only map a scan only when the odometry moved (by the
    # filter's update thresholds) since the last scan mapped: should the odometry be stuck while the robot
    # moves, scans laid down at the stuck pose would draw the walls a second time, askew. Standing scans add
    # nothing once the robot has driven; before it first moves, every scan goes into the first map (that makes
    # it better: 5.5 mm mean RMS in x and y over 12 replays of the obstacle-circuit logs, 10.7 mm without).
    map_while_still: bool = False

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"SLAM mode must be one of {', '.join(MODES)}, got '{self.mode}'")
        if self.method not in METHODS:
            raise ValueError(f"SLAM method must be one of {', '.join(METHODS)}, got '{self.method}'")
        # a name given as a string is kept as its enum member
        object.__setattr__(self, "mode", Mode(self.mode))
        object.__setattr__(self, "method", Method(self.method))


@dataclass
class SlamStats:
    """What happened to the scans given to `Slam.update` (running totals)."""

    scans: int = 0
    filter_updates: int = 0
    scans_without_beams: int = 0       # nothing usable left after the bad beams were dropped
    scans_with_bad_pose: int = 0       # a non-finite odometry pose: the scan is skipped
    scans_not_mapped: int = 0          # taken while the odometry stood, once the robot had driven
    beams: BeamCounts = field(default_factory=BeamCounts)


class Slam:
    """Occupancy-grid SLAM with a particle filter (seed II.B), or one of its parts alone (see `SlamParams.mode`).

    `start_pose` is the map-frame pose of the first scan, which is also the first pose returned.
    `grid` is the map to start from: required for localization-only, optional otherwise (a resumed run).
    """

    def __init__(self, params: SlamParams = SlamParams(), start_pose: Pose = Pose(0.0, 0.0, 0.0),
                 grid: OccupancyGrid | None = None, seed: int = 0) -> None:
        if params.mode == LOCALIZATION_ONLY and grid is None:
            raise ValueError("localization-only SLAM needs a map")
        self.params = params
        self.start_pose = start_pose
        self.mapper = Mapper(params.mapping, None if grid is None else grid.copy())
        action, sensor, rng = ActionModel(params.action), make_sensor_model(params.sensor), np.random.default_rng(seed)
        if params.mode == LOCALIZATION_ONLY:  # on a fixed map: global localization and kidnapping recovery
            assert grid is not None
            global_sensor = FixedMapField(grid, global_sensor_params(params.sensor, params.global_localization))
            self.filter: ParticleFilter = RelocalizingFilter(params.filter, params.global_localization, action,
                                                             sensor, global_sensor, rng, grid)
        else:
            self.filter = ParticleFilter(params.filter, action, sensor, rng)
        self.stats = SlamStats()
        self.pose: Pose | None = None          # the latest estimate
        self._odometry: Pose | None = None     # the odometry at the previous scan
        self._time_us: int | None = None       # the previous scan's reference time
        self._anchor: Pose | None = None       # the estimate at the last filter update
        self._mapped_odometry: Pose | None = None   # the odometry of the last scan mapped after a move
        self._driven = False                        # whether it has moved at all (the first map takes every scan)

    @property
    def grid(self) -> OccupancyGrid | None:
        return self.mapper.grid

    @property
    def last_odometry(self) -> Pose | None:
        """The odometry (or, mapping-only, source) pose given with the latest scan."""
        return self._odometry

    @property
    def maps(self) -> bool:
        return self.params.mode != LOCALIZATION_ONLY

    def break_continuity(self) -> None:
        """The motion since the previous scan was not made while the next scan was taken (the sender's clock
        stepped, or a jump of the odometry was followed): that scan gets no moving-scan correction, which would
        spread its beams over that motion."""
        self._time_us = None

    def scan_log_likelihood(self, scan: LidarScan, poses: np.ndarray, weights: np.ndarray | None = None) -> float | None:
        """Log-likelihood of `scan` on the map were the robot at one of `poses` ((n, 3), map frame, with
        `weights`, uniform by default); None when there is nothing to judge by (no map, no returns)."""
        p = self.params
        if p.mode not in (FULL, LOCALIZATION_ONLY) or self.grid is None:
            return None
        beams = beams_at_rest(scan, p.mapping.min_range_m, p.mapping.max_range_m, p.mapping.max_range_tolerance_m)
        if not beams.hits.any():
            return None
        n = poses.shape[0]
        log_weights = np.full(n, -np.log(n)) if weights is None else np.log(np.maximum(weights, 1e-300))
        scores = self.filter.sensor_model.log_weights(np.ascontiguousarray(poses, np.float64), beams, self.mapper)
        return float(np.logaddexp.reduce(scores + log_weights))

    def rays_through_walls(self, scan: LidarScan, pose: Pose) -> float | None:
        """The share of `scan`'s returns whose ray would pass through an occupied cell of the map before its
        end were the robot at `pose`: near 0 where the robot can be, large where it cannot (the rays go through
        walls). It is not fooled where the map does not reach yet, as a likelihood is. None without a map or
        returns."""
        grid, p = self.grid, self.params.mapping
        if grid is None:
            return None
        beams = beams_at_rest(scan, p.min_range_m, p.max_range_m, p.max_range_tolerance_m)
        starts, ends = beams.transformed(pose)
        starts, ends = starts[beams.hits], ends[beams.hits]
        if ends.shape[0] == 0:
            return None
        mpc = grid.meters_per_cell
        # points every half cell from the robot to 1.5 cells short of the return (its own cell may be a wall)
        lengths = np.linalg.norm(ends - starts, axis=1)
        steps = np.arange(0.0, max(float(lengths.max()), 0.0), mpc / 2)
        along = steps[None, :] <= (lengths - 1.5 * mpc)[:, None]
        unit = (ends - starts) / np.maximum(lengths, 1e-9)[:, None]
        xs = starts[:, 0, None] + unit[:, 0, None] * steps[None, :]
        ys = starts[:, 1, None] + unit[:, 1, None] * steps[None, :]
        cols = np.floor((xs - grid.origin_x_m) / mpc).astype(np.int64)
        rows = np.floor((ys - grid.origin_y_m) / mpc).astype(np.int64)
        inside = along & (cols >= 0) & (cols < grid.width) & (rows >= 0) & (rows < grid.height)
        wall = np.zeros_like(inside)
        wall[inside] = grid.cells[rows[inside], cols[inside]] > 0
        return float(wall.any(axis=1).mean())

    def agrees_better(self, scan: LidarScan, odometry: Pose, alternative: Pose) -> bool:
        """Whether `scan` agrees better with the particles moved to the odometry pose `alternative` than to
        `odometry` (both at the scan's time): how an odometry jump is judged, a reset (to be ignored) or
        motion the odometry missed. False when there is nothing to judge by."""
        pf = self.filter
        if pf.odometry is None:
            return False
        stay, moved = (self.scan_log_likelihood(scan, _moved(pf.poses, relative_pose(pf.odometry, pose)), pf.weights)
                       for pose in (odometry, alternative))
        return stay is not None and moved is not None and moved > stay

    def particles(self) -> tuple[np.ndarray, np.ndarray]:
        """The filter's particles ((n, 3) map frame) and weights ((n,))."""
        return self.filter.poses, self.filter.weights

    def status(self, utime: int) -> SlamStatus:
        """Whether the pose can be trusted: always when SLAM makes its own map, else as the filter says."""
        if isinstance(self.filter, RelocalizingFilter):
            return self.filter.status(utime)
        return SlamStatus(int(utime), MAPPING, True, num_particles=int(self.filter.poses.shape[0]))

    def update(self, scan: LidarScan, odometry: Pose, sweep_start: Pose | None = None) -> Pose:
        """Take one scan and the odometry pose at its reference time; return the map-frame pose then.

        In mapping-only mode `odometry` is the pose to map from (true pose, another SLAM's pose).
        The moving-scan correction interpolates the beams' poses from the previous scan's odometry; for the
        first scan, and one more than `max_scan_interval_s` after the previous (a 1 Hz lidar), from
        `sweep_start` (the odometry at the scan's oldest beam) when given. After `break_continuity` the next
        scan gets none.
        """
        t_ref = reference_time_us(scan)
        self.stats.scans += 1
        if not odometry.is_finite():
            self.stats.scans_with_bad_pose += 1
            return replace(self.start_pose if self.pose is None else self.pose, utime=t_ref)
        p = self.params
        previous, previous_us = self._odometry, self._time_us
        max_interval_us = round(p.max_scan_interval_s * 1e6)
        # the first scan (a robot may be turning already), and one long after the previous (a 1 Hz lidar)
        if sweep_start is not None and (previous is None or (previous_us is not None
                                                             and t_ref - previous_us > max_interval_us)):
            previous, previous_us = sweep_start, sweep_start.utime
        beams = prepare_beams(scan, previous, odometry, previous_us, p.mapping.min_range_m,
                              p.mapping.max_range_m, max_interval_us, p.mapping.max_range_tolerance_m)
        self.stats.beams.add(beams.counts)
        if len(beams) == 0:
            self.stats.scans_without_beams += 1
        if self._odometry is None:
            pose = self._begin(odometry, t_ref)
        else:
            pose = self._localize(odometry, beams, t_ref)
        if self.maps and len(beams):
            if self._map_this_scan(odometry):
                self.mapper.update(beams, pose)
            else:
                self.stats.scans_not_mapped += 1
        self._odometry, self._time_us, self.pose = odometry, t_ref, pose
        return pose

    def _map_this_scan(self, odometry: Pose) -> bool:
        """Whether to map the scan taken at `odometry`: always before the robot first moves and in mapping-only
        mode, else only when the odometry moved (by the filter's update thresholds) since the last scan mapped."""
        last, f = self._mapped_odometry, self.params.filter
        if self.params.map_while_still or self.params.mode == MAPPING_ONLY or last is None:
            self._mapped_odometry = last or odometry
            return True
        dx, dy, dtheta = relative_pose(last, odometry)
        moved = math.hypot(dx, dy) >= f.min_motion_m or abs(dtheta) >= f.min_rotation_rad
        if moved:
            self._mapped_odometry, self._driven = odometry, True
        return moved or not self._driven

    def _begin(self, odometry: Pose, t_ref: int) -> Pose:
        if self.params.mode == MAPPING_ONLY:
            return replace(odometry, utime=t_ref)
        pose = replace(self.start_pose, utime=t_ref)
        if isinstance(self.filter, RelocalizingFilter) and self.params.global_localization.unknown_start:
            self.filter.start_global(odometry)
            pose = self.filter.estimate(t_ref)
        else:
            self.filter.initialize_gaussian(pose, odometry)
        self._anchor = pose
        return pose

    def _localize(self, odometry: Pose, beams, t_ref: int) -> Pose:
        mode = self.params.mode
        if mode == MAPPING_ONLY:
            return replace(odometry, utime=t_ref)
        pf = self.filter
        assert pf.odometry is not None and self._anchor is not None
        if not pf.has_moved(odometry):
            return compose(self._anchor, relative_pose(pf.odometry, odometry), t_ref)
        if mode == ACTION_ONLY or not beams.hits.any() or self.grid is None:
            pf.predict(odometry)
            self._anchor = pf.estimate(t_ref)
        else:
            self._anchor = replace(pf.update(odometry, beams, self.mapper), utime=t_ref)
            self.stats.filter_updates += 1
        return self._anchor


def make_slam(params: SlamParams = SlamParams(), start_pose: Pose = Pose(0.0, 0.0, 0.0),
              grid: OccupancyGrid | None = None, seed: int = 0) -> Slam | GraphSlam:
    """The SLAM of `params`: graph SLAM for full SLAM with method graph from no map, else `Slam`."""
    if params.mode == FULL and params.method == GRAPH and grid is None:
        return GraphSlam(params, start_pose)
    return Slam(params, start_pose, grid, seed)


def _moved(poses: np.ndarray, delta: tuple[float, float, float]) -> np.ndarray:
    """Particles (n, 3) each moved by `delta` (x, y, theta) in its own frame."""
    dx, dy, dtheta = delta
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    return np.column_stack((poses[:, 0] + c * dx - s * dy, poses[:, 1] + s * dx + c * dy, poses[:, 2] + dtheta))
