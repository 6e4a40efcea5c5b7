"""SLAM without LCM: `Slam(params).update(scan, odometry_pose) -> Pose`, mapping and localizing in turn.

The loop of seed Fig. 4: each scan is scored by the sensor model against the map built from every earlier
scan, and then integrated into that map at the pose the filter estimated for it. (Read as a cycle, that is
the figure's "map, then localize against the updated map": the mapping of scan k at its estimated pose
comes before the localization of scan k+1; mapping a scan before localizing it would score it against
itself at the predicted pose and pin the filter to odometry.)
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.scan import LidarScan
from mbot.slam_status import MAPPING, SlamStatus
from slam.action_model import ActionModel, ActionModelParams
from slam.beams import BeamCounts, prepare_beams, reference_time_us
from slam.fixed_map_field import FixedMapField
from slam.frames import compose, relative_pose
from slam.global_localization import GlobalLocalizationParams, RelocalizingFilter, global_sensor_params
from slam.mapping import Mapper, MappingParams
from slam.particle_filter import ParticleFilter, ParticleFilterParams
from slam.sensor_model import SensorModelParams, make_sensor_model

FULL = "full"                      # map and localize
MAPPING_ONLY = "mapping_only"      # map from poses given as truth (no filter)
LOCALIZATION_ONLY = "localization_only"  # localize on a fixed map
ACTION_ONLY = "action_only"        # dead reckoning through the action model; the map follows it
MODES = (FULL, MAPPING_ONLY, LOCALIZATION_ONLY, ACTION_ONLY)


@dataclass(frozen=True)
class SlamParams:
    """Every SLAM setting: the mode and one parameter set per component."""

    mode: str = FULL
    mapping: MappingParams = MappingParams()
    action: ActionModelParams = ActionModelParams()
    sensor: SensorModelParams = SensorModelParams()
    filter: ParticleFilterParams = ParticleFilterParams()
    global_localization: GlobalLocalizationParams = GlobalLocalizationParams()  # localization-only mode
    max_scan_interval_s: float = 1.0   # longer gaps between scans get no moving-scan correction

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"SLAM mode must be one of {', '.join(MODES)}, got '{self.mode}'")


@dataclass
class SlamStats:
    """What happened to the scans given to `Slam.update` (running totals)."""

    scans: int = 0
    filter_updates: int = 0
    scans_without_beams: int = 0       # nothing usable left after the bad beams were dropped
    scans_with_bad_pose: int = 0       # a non-finite odometry pose: the scan is skipped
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

    def status(self, utime: int) -> SlamStatus:
        """Whether the pose can be trusted: always when SLAM makes its own map, else as the filter says."""
        if isinstance(self.filter, RelocalizingFilter):
            return self.filter.status(utime)
        return SlamStatus(int(utime), MAPPING, True, num_particles=int(self.filter.poses.shape[0]))

    def update(self, scan: LidarScan, odometry: Pose) -> Pose:
        """Take one scan and the odometry pose at its reference time; return the map-frame pose then.

        In mapping-only mode `odometry` is the pose to map from (true pose, another SLAM's pose).
        """
        t_ref = reference_time_us(scan)
        self.stats.scans += 1
        if not odometry.is_finite():
            self.stats.scans_with_bad_pose += 1
            return replace(self.start_pose if self.pose is None else self.pose, utime=t_ref)
        p = self.params
        beams = prepare_beams(scan, self._odometry, odometry, self._time_us, p.mapping.min_range_m,
                              p.mapping.max_range_m, round(p.max_scan_interval_s * 1e6))
        self.stats.beams.add(beams.counts)
        if len(beams) == 0:
            self.stats.scans_without_beams += 1
        if self._odometry is None:
            pose = self._begin(odometry, t_ref)
        else:
            pose = self._localize(odometry, beams, t_ref)
        if self.maps and len(beams):
            self.mapper.update(beams, pose)
        self._odometry, self._time_us, self.pose = odometry, t_ref, pose
        return pose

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
