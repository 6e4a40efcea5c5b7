"""A submap: a local occupancy grid in the frame of its first scan, built from a fixed number of scans."""

from __future__ import annotations

from dataclasses import replace

from mbot.geometry import Pose, relative_pose
from slam.beams import Beams
from slam.mapping import Mapper, MappingParams
from slam.scan_matcher import MatchGrid
from slam.sensor_model import LikelihoodField, SensorModelParams


class Submap:
    """Scans mapped in the frame of the submap's anchor node (the pose graph node of its first scan).

    While active it owns a `Mapper` (its grid grows as needed) and a `LikelihoodField` that keeps, per cell,
    the nearest obstacle point up to `reach_m` (updated incrementally as scans go in). Once finished, only the
    `MatchGrid` is kept, for loop closures: the mapper and the field are dropped.
    """

    def __init__(self, anchor_node: int, mapping: MappingParams, reach_m: float, sigma_m: float,
                 size_m: float) -> None:
        self.anchor_node = anchor_node
        self.nodes: list[int] = []
        self.travel_m = 0.0              # the path length over its scans' poses
        self._last: Pose | None = None
        self.finished = False
        self._sigma_m = sigma_m
        # a square of size_m centred on the anchor (the submap's origin), grown when a beam leaves it
        self.mapper: Mapper | None = Mapper(replace(mapping, width_m=size_m, height_m=size_m, origin_x_m=None,
                                                    origin_y_m=None))
        self.mapper.ensure_grid(Pose(0.0, 0.0, 0.0))
        self._field: LikelihoodField | None = LikelihoodField(SensorModelParams(max_distance_m=reach_m))
        self._grid: MatchGrid | None = None
        self._grid_version = -1

    def __len__(self) -> int:
        return len(self.nodes)

    def insert(self, node: int, beams: Beams, anchor_pose: Pose, pose: Pose) -> None:
        """Map the scan of `node`, taken at `pose`, with the anchor at `anchor_pose` (both in the map frame)."""
        assert self.mapper is not None, "a finished submap takes no scans"
        local = Pose(*relative_pose(anchor_pose, pose))
        self.mapper.update(beams, local)
        self.nodes.append(node)
        if self._last is not None:
            self.travel_m += local.distance_to(self._last)
        self._last = local

    def match_grid(self) -> MatchGrid:
        """The grid to match against, in the submap's frame (remade after each insertion while active)."""
        if self.mapper is not None and self._grid_version != self.mapper.version:
            assert self._field is not None and self.mapper.grid is not None
            grid = self.mapper.grid
            nearest = self._field.nearest_points(self.mapper)
            self._grid = MatchGrid(nearest, grid.origin_x_m, grid.origin_y_m, grid.meters_per_cell, self._sigma_m)
            self._grid_version = self.mapper.version
        assert self._grid is not None
        return self._grid

    def finish(self) -> None:
        """Stop taking scans: keep the match grid, drop the mapper."""
        self.match_grid()
        self.finished, self.mapper, self._field = True, None, None

    @property
    def nbytes(self) -> int:
        """Memory held by the submap's grids (bytes)."""
        total = self._grid.nbytes if self._grid is not None else 0
        if self.mapper is not None and self.mapper.grid is not None:
            total += self.mapper.grid.cells.size * 10  # log-odds, hit means, counts
        return total
