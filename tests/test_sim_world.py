"""Simulated worlds: walls from .map files, floor patches, and the built-in generators."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mbot.errors import UserError
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.maps.mapfile import write_map
from mbot.robot.params import RobotParams
from mbot.robot.sim.world import CARPET, FLOOR, TILE, SurfacePatch, World
from mbot.robot.sim.worlds import GENERATORS, LARGE_GENERATORS, make_world

RADIUS = RobotParams().robot_radius_m


def test_occupied_cells_of_a_map_file_are_walls(tmp_path):
    cells = np.full((20, 30), -100, np.int8)
    cells[5, 7] = 3           # any positive log-odds is a wall
    cells[6, 7] = 0           # unknown is open floor
    path = tmp_path / "w.map"
    write_map(OccupancyGrid(cells, -1.0, 2.0, 0.05), path)
    world = World.from_map_file(path)
    assert world.walls.sum() == 1 and world.walls[5, 7]
    assert world.cell_of(-1.0 + 7.5 * 0.05, 2.0 + 5.5 * 0.05) == (7, 5)
    assert world.to_grid().cells[5, 7] == 127 and world.to_grid().cells[6, 7] == -128


def test_course_map_world_keeps_the_robot_inside_its_walls(botlab):
    world = World.from_map_file(botlab / "convex.map")
    start = Pose(0.0, 0.0, 0.0)
    reach = world.reachable(start, RADIUS)
    assert reach.sum() > 1000
    ys, xs = np.nonzero(reach)
    # the convex room is walled in: the reachable area stays well inside the 10 m grid
    assert xs.min() > 0 and ys.min() > 0 and xs.max() < world.width - 1 and ys.max() < world.height - 1


def test_patches_change_the_surface_and_the_last_one_wins():
    world = World(np.zeros((40, 40), bool), 0.0, 0.0, 0.05).with_patches(
        SurfacePatch(0.0, 0.0, 1.0, 2.0, CARPET), SurfacePatch(0.5, 0.0, 2.0, 1.0, TILE))
    assert world.surface_at(0.2, 1.5) == CARPET
    assert world.surface_at(0.7, 0.5) == TILE
    assert world.surface_at(1.5, 1.5) == FLOOR


def test_a_start_in_a_wall_is_refused_in_one_line():
    world = World(np.ones((10, 10), bool), 0.0, 0.0, 0.05)
    with pytest.raises(UserError, match="in a wall or off the map"):
        world.check_start(Pose(0.25, 0.25, 0.0), RADIUS)


def test_unreachable_pockets_are_walled_in():
    walls = np.zeros((40, 60), bool)
    walls[0, :] = walls[-1, :] = walls[:, 0] = walls[:, -1] = True
    walls[:, 30] = True                               # a wall splits the room in two
    world = World(walls, 0.0, 0.0, 0.05)
    start = Pose(0.5, 1.0, 0.0)
    filled = world.fill_unreachable(start, RADIUS)
    assert filled.walls[:, 31:].all()                 # the far half is now solid
    assert np.array_equal(filled.walls[:, :31], world.walls[:, :31])
    assert (filled.configuration_space(RADIUS) == filled.reachable(start, RADIUS)).all()


@pytest.mark.parametrize("name", sorted(GENERATORS))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_generated_worlds_are_connected_safe_and_modest(name, seed):
    world, start = make_world(name, seed)
    assert world.meters_per_cell == 0.05 and (max(world.size_m) <= 8.0 or name in LARGE_GENERATORS)
    assert world.disc_is_free(start.x, start.y, RADIUS) and math.isfinite(start.theta)
    free = world.configuration_space(RADIUS)
    reach = world.reachable(start, RADIUS)
    assert reach.sum() > 200
    assert (free == reach).all(), "every place the robot fits is reachable from the start"
    near = world.swept(reach, RADIUS + world.meters_per_cell)
    assert (near | (world.walls != 0)).all(), "the robot's body comes within a cell of every floor cell"


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_generators_are_deterministic_per_seed_and_vary_between_seeds(name):
    a, start_a = make_world(name, 4)
    b, start_b = make_world(name, 4)
    assert np.array_equal(a.walls, b.walls) and start_a == start_b and a.patches == b.patches
    others = [make_world(name, s) for s in (5, 6)]
    assert any(not np.array_equal(a.walls, w.walls) or w.patches != a.patches for w, _ in others)


def test_unknown_world_name_is_a_user_error():
    with pytest.raises(UserError, match="unknown world 'moon'"):
        make_world("moon")
