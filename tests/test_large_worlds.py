"""The large generated worlds (office floor, warehouse, building of loops, cluttered home): their sizes, doors
and rooms, all of their floor reachable; and small versions of each explored to completion on the simulated
runner."""

from __future__ import annotations

import numpy as np
import pytest

from explore.mission import MissionParams, run_mission
from mbot.robot.params import RobotParams
from mbot.robot.sim import worlds
from mbot.robot.sim.worlds import LARGE_GENERATORS

RADIUS = RobotParams().robot_radius_m
# the small versions keep their layouts (the share of the floor behind openings narrower than 0.8 m: office
# 0.47, warehouse 0 (aisles), building 0.42, home 0.37) and take 90-150 s of exploring on the simulated runner
SMALL = {"office": (10.0, 8.0), "warehouse": (11.0, 8.0), "building": (12.0, 9.0), "home": (6.0, 5.0)}


def test_default_sizes_are_large():
    office, _ = worlds.office(0)
    assert office.size_m[0] >= 40.0 and office.size_m[1] >= 30.0
    warehouse, _ = worlds.warehouse(0)
    assert warehouse.size_m[0] * warehouse.size_m[1] == pytest.approx(1500.0)
    building, _ = worlds.loops(0)
    home, _ = worlds.home(0)
    assert building.size_m == pytest.approx((30.0, 24.0)) and home.size_m == pytest.approx((12.0, 9.0))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_wall_with_a_door_has_one_gap_of_a_door_width(seed):
    canvas = worlds._Canvas(6.0, 2.0)
    worlds._wall_with_door(canvas, np.random.default_rng(seed), True, 1.0, 0.5, 5.5)
    row = canvas.walls[20]                                   # y = 1.0 m
    lo, hi = round(0.45 / 0.05), round(5.55 / 0.05)
    gaps = np.flatnonzero(~row[lo:hi])
    assert gaps.size and np.all(np.diff(gaps) == 1)          # one gap
    assert 0.6 - 0.05 <= gaps.size * 0.05 <= 0.9 + 0.05
    assert row[lo:hi].sum() == hi - lo - gaps.size


@pytest.mark.parametrize("name", sorted(LARGE_GENERATORS))
def test_doors_let_the_robot_into_every_room(name):
    """Rooms sealed off would be walled in (`fill_unreachable`): nearly all the area stays floor instead."""
    world, start = LARGE_GENERATORS[name](1)
    floor = (world.walls == 0).mean()
    assert floor > {"office": 0.9, "warehouse": 0.75, "building": 0.3, "home": 0.75}[name]
    assert world.reachable(start, RADIUS).any()


def test_the_office_s_rooms_lie_behind_doors_narrower_than_a_metre():
    office, start = worlds.office(2)
    floor = office.swept(office.reachable(start, RADIUS), RADIUS) & (office.walls == 0)
    wide = office.swept(office.reachable(start, 0.5), 0.5)     # where a 1 m wide robot gets: the corridors
    assert (floor & ~wide).sum() > 0.6 * floor.sum()


@pytest.mark.parametrize("name", sorted(SMALL))
def test_a_small_version_is_explored_to_completion(name):
    world, start = LARGE_GENERATORS[name](0, *SMALL[name])
    result = run_mission(world, start, MissionParams(seed=0, particles=100, max_sim_s=900.0))
    assert result.result == "completed", result.reason
    assert result.collisions == 0 and result.home_error_m <= 0.1
    assert result.map.explored_fraction >= 0.98
    assert result.given_up == [] and result.driven_m > 10.0
