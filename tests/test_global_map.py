"""Graph SLAM's global map: moving some nodes' scans maps again only the cells they touch, and the grid is then
the one a full rebuild from every node's scan at its map pose gives, cell for cell."""

from __future__ import annotations

import numpy as np

from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from slam.beams import prepare_beams
from slam.global_map import GlobalMap
from slam.mapping import Mapper, MappingParams
from test_graph_slam import loop_path, ring_world, scan_at


def mapped_loop(params: MappingParams = MappingParams()) -> GlobalMap:
    """A lap of the ring world's corridor, a node every 0.2 m."""
    world, rng = ring_world(), np.random.default_rng(5)
    global_map = GlobalMap(params, tolerance_m=0.05)
    for k, pose in enumerate(loop_path(step_m=0.2, laps=1.0)):
        scan = scan_at(world, pose, 1_000_000 + k * 100_000, rng, beams=180)
        global_map.add(prepare_beams(scan, None, pose, None, params.min_range_m, params.max_range_m), pose)
    return global_map


def full_rebuild(global_map: GlobalMap) -> Mapper:
    grid = global_map.grid
    assert grid is not None
    mapper = Mapper(global_map.params, OccupancyGrid.unknown(grid.width, grid.height, grid.meters_per_cell,
                                                             grid.origin_x_m, grid.origin_y_m))
    for beams, xyt in zip(global_map.beams, global_map.poses):
        mapper.update(beams, Pose(*xyt))
    return mapper


def assert_same(global_map: GlobalMap, rebuilt: Mapper) -> None:
    assert global_map.grid is not None and rebuilt.grid is not None
    assert np.array_equal(global_map.grid.cells, rebuilt.grid.cells)
    assert np.array_equal(global_map.mapper.hit_counts, rebuilt.hit_counts)
    np.testing.assert_allclose(global_map.mapper.hit_offsets, rebuilt.hit_offsets, atol=1e-5)


def test_moving_a_stretch_of_nodes_maps_again_only_around_it_and_equals_a_full_rebuild():
    global_map = mapped_loop(MappingParams(max_range_m=1.5))    # short beams: each scan sees its stretch only
    n = len(global_map)
    before = global_map.grid.cells.copy()
    xyt = global_map.poses.copy()
    xyt[40:50] += (0.12, -0.08, 0.03)            # a stretch the graph moved
    xyt[:, :2] += 0.001                          # and every node a little: within the tolerance
    old = global_map.poses.copy()
    version = global_map.mapper.version
    global_map.follow(xyt)
    assert_same(global_map, full_rebuild(global_map))
    np.testing.assert_array_equal(global_map.poses[40:50], xyt[40:50])
    np.testing.assert_array_equal(global_map.poses[:40], old[:40])   # the small moves are left
    assert global_map.windows == 1 and global_map.rebuilds == 0
    assert 10 <= global_map.nodes_remapped < 0.5 * n        # 56 of 121: those whose rays reach the window
    assert global_map.mapper.changed_since(version) is None     # what derives from the grid refreshes
    assert not np.array_equal(before, global_map.grid.cells)
    assert global_map.moved(xyt).size == 0


def test_a_scan_moved_off_the_grid_rebuilds_it_larger_and_still_equal():
    global_map = mapped_loop()
    grid = global_map.grid
    xyt = global_map.poses.copy()
    xyt[-5:, 0] += grid.width_m                  # far beyond the grid's edge
    global_map.follow(xyt)
    assert global_map.rebuilds == 1 and global_map.grid.width > grid.width
    assert_same(global_map, full_rebuild(global_map))


def test_nothing_moved_changes_nothing():
    global_map = mapped_loop()
    cells, version = global_map.grid.cells.copy(), global_map.mapper.version
    global_map.follow(global_map.poses + (0.01, 0.0, 0.0))
    assert global_map.mapper.version == version and np.array_equal(cells, global_map.grid.cells)
    assert global_map.windows == global_map.rebuilds == global_map.nodes_remapped == 0
