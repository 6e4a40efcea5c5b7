"""The planner node on the simulated bus: answers goals, re-plans when the map blocks its path, and gives a
clear answer (a path of length 1 and a logged reason) for every bad input."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from lcmtypes import occupancy_grid_t, robot_path_t
from mbot import channels
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.messages import goal_to_msg, grid_to_msg, path_from_msg, pose_to_msg
from mbot.runtime import SimRunner
from planner.astar import AStarParams, is_path_safe
from planner.distance import DistanceGrid
from planner.node import PlannerNode, PlannerParams
from planner.paths import nearest_point_on_path

FREE, WALL = -100, 100


def two_door_room(low_door: bool = True, high_door: bool = True) -> OccupancyGrid:
    """3 m x 2 m, walled, split at x = 1.5 m by a wall with doors (0.5 m) near y = 0.5 m and y = 1.5 m."""
    cells = np.full((40, 60), FREE, np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = WALL
    cells[:, 30] = WALL
    if low_door:
        cells[5:15, 30] = FREE
    if high_door:
        cells[25:35, 30] = FREE
    return OccupancyGrid(cells, 0.0, 0.0, 0.05)


class Bench:
    """A planner node on a SimRunner, with helpers to send its inputs and read its answers."""

    def __init__(self, params: PlannerParams = PlannerParams()) -> None:
        self.node = PlannerNode(params)
        self.sim = SimRunner([self.node])
        self.paths_raw = self.sim.collect(channels.CONTROLLER_PATH, robot_path_t)

    @property
    def paths(self) -> list[list[Pose]]:
        return [path_from_msg(m) for m in self.paths_raw]

    def map(self, grid: OccupancyGrid) -> None:
        self.sim.publish(channels.SLAM_MAP, grid_to_msg(grid, self.sim.now_us()))
        self.sim.run_for(0.01)

    def pose(self, x: float, y: float, theta: float = 0.0) -> None:
        self.sim.publish(channels.SLAM_POSE, pose_to_msg(Pose(x, y, theta), utime=self.sim.now_us()))
        self.sim.run_for(0.01)

    def goal(self, x: float, y: float, theta: float = 0.0) -> None:
        self.sim.publish(channels.PLANNER_GOAL, goal_to_msg(Pose(x, y, theta), self.sim.now_us()))
        self.sim.run_for(0.01)


@pytest.fixture
def bench():
    b = Bench()
    yield b
    b.sim.close()


def test_a_goal_gets_a_safe_path_from_the_robot(bench):
    grid = two_door_room()
    bench.map(grid)
    bench.pose(0.5, 0.5, 0.3)
    bench.goal(2.5, 0.5, 1.0)
    [path] = bench.paths
    assert len(path) >= 2
    assert (path[0].x, path[0].y) == pytest.approx((0.5, 0.5)) and (path[-1].x, path[-1].y) == pytest.approx((2.5, 0.5))
    assert path[-1].theta == pytest.approx(1.0)
    assert is_path_safe(path, DistanceGrid.from_grid(grid), 0.1)
    assert all(0.25 < p.y < 0.75 for p in path)   # through the low door, the short way


def test_a_goal_waits_for_the_first_map_and_pose(bench, caplog):
    with caplog.at_level(logging.INFO, logger="mbot.planner"):
        bench.goal(2.5, 0.5)
        bench.map(two_door_room())
        assert bench.paths == []
        bench.pose(0.5, 0.5)
    assert "waiting for the first SLAM map and pose" in caplog.text
    [path] = bench.paths
    assert len(path) >= 2


def test_a_map_that_blocks_the_path_makes_it_re_plan_and_an_unchanged_one_does_not(bench):
    bench.map(two_door_room())
    bench.pose(0.5, 0.5)
    bench.goal(2.5, 0.5)
    bench.map(two_door_room())          # same map: the path is still safe
    assert len(bench.paths) == 1
    blocked = two_door_room(low_door=False)
    bench.map(blocked)
    first, second = bench.paths
    assert any(p.y > 1.25 for p in second)          # now through the high door
    assert is_path_safe(second, DistanceGrid.from_grid(blocked), 0.1)
    assert (second[0].x, second[0].y) == pytest.approx((0.5, 0.5))
    bench.map(blocked)
    assert len(bench.paths) == 2


def test_re_plans_from_where_the_robot_is(bench):
    bench.map(two_door_room())
    bench.pose(0.5, 0.5)
    bench.goal(2.5, 0.5)
    bench.pose(1.0, 0.5)                # on its way
    bench.map(two_door_room(low_door=False))
    assert (bench.paths[-1][0].x, bench.paths[-1][0].y) == pytest.approx((1.0, 0.5))


def test_blocked_with_no_way_round_answers_no_path_then_recovers(bench, caplog):
    bench.map(two_door_room())
    bench.pose(0.5, 0.5)
    bench.goal(2.5, 0.5)
    with caplog.at_level(logging.WARNING, logger="mbot.planner"):
        bench.map(two_door_room(low_door=False, high_door=False))
    assert len(bench.paths[-1]) == 1 and "cannot be reached" in caplog.text
    bench.map(two_door_room(low_door=False, high_door=False))   # still nothing: no repeated answer
    assert len(bench.paths) == 2
    bench.map(two_door_room(high_door=False))                   # a door opens: the goal is pursued again
    assert len(bench.paths) == 3 and len(bench.paths[-1]) >= 2


def test_no_re_planning_once_the_goal_is_reached(bench, caplog):
    bench.map(two_door_room())
    bench.pose(0.5, 0.5)
    bench.goal(2.5, 0.5)
    with caplog.at_level(logging.INFO, logger="mbot.planner"):
        bench.pose(2.45, 0.52)
    assert "reached" in caplog.text and bench.node.goal is None
    bench.map(two_door_room(low_door=False))
    assert len(bench.paths) == 1


def test_a_new_goal_replaces_the_old_one(bench):
    bench.map(two_door_room())
    bench.pose(0.5, 0.5)
    bench.goal(2.5, 0.5)
    bench.goal(0.5, 1.5)
    assert len(bench.paths) == 2 and (bench.paths[-1][-1].x, bench.paths[-1][-1].y) == pytest.approx((0.5, 1.5))


@pytest.mark.parametrize("goal, words", [
    ((5.0, 1.0), "goal (5.00, 1.00) is outside the map"),
    ((-0.5, 1.0), "outside the map"),
    ((2.5, 0.5), "cannot be reached"),
])
def test_impossible_goals_answer_a_path_of_length_one_with_the_reason_logged(bench, caplog, goal, words):
    bench.map(two_door_room(low_door=False, high_door=False))
    bench.pose(0.5, 0.5, 0.7)
    with caplog.at_level(logging.WARNING, logger="mbot.planner"):
        bench.goal(*goal)
    [path] = bench.paths
    assert len(path) == 1 and (path[0].x, path[0].y, path[0].theta) == pytest.approx((0.5, 0.5, 0.7))
    assert words in caplog.text


def test_a_goal_in_a_wall_moves_to_the_robots_side_or_is_refused(caplog):
    moving, strict = Bench(), Bench(PlannerParams(astar=AStarParams(snap_radius_m=0.0)))
    for bench in (moving, strict):
        bench.map(two_door_room(low_door=False, high_door=False))
        bench.pose(0.5, 0.5)
        with caplog.at_level(logging.WARNING, logger="mbot.planner"):
            bench.goal(1.52, 1.0)
        bench.sim.close()
    [moved] = moving.paths
    assert len(moved) == 2 and moved[-1].x == pytest.approx(1.375) and moved[-1].distance_to(Pose(1.52, 1.0, 0)) < 0.16
    [refused] = strict.paths
    assert len(refused) == 1 and "goal (1.52, 1.00) is within 0.10 m of an obstacle" in caplog.text


def test_a_nan_goal_is_answered_and_counted(bench, caplog):
    bench.map(two_door_room())
    bench.pose(0.5, 0.5)
    with caplog.at_level(logging.WARNING):
        bench.goal(math.nan, 1.0)
    [path] = bench.paths
    assert len(path) == 1
    assert bench.sim.dispatcher.stats[channels.PLANNER_GOAL].malformed == 1
    assert "not a finite position" in caplog.text
    bench.goal(2.5, 0.5, math.nan)      # a NaN heading only means "any final heading"
    assert len(bench.paths[-1]) >= 2 and math.isfinite(bench.paths[-1][-1].theta)


def test_a_robot_outside_the_map_gets_no_path(bench, caplog):
    bench.map(two_door_room())
    bench.pose(-3.0, 0.5)
    with caplog.at_level(logging.WARNING, logger="mbot.planner"):
        bench.goal(2.5, 0.5)
    assert len(bench.paths[-1]) == 1 and "start (-3.00, 0.50) is outside the map" in caplog.text


def test_empty_and_all_unknown_maps_get_no_path(bench, caplog):
    bench.map(OccupancyGrid(np.zeros((0, 0), np.int8), 0.0, 0.0, 0.05))
    bench.pose(0.5, 0.5)
    with caplog.at_level(logging.WARNING, logger="mbot.planner"):
        bench.goal(1.0, 1.0)
        bench.map(OccupancyGrid.unknown(40, 40, 0.05, 0.0, 0.0))
    assert [len(p) for p in bench.paths] == [1]       # answered once; the unknown map is tried quietly
    assert "the map has no cells (0 x 0)" in caplog.text


def test_a_map_too_large_for_the_planner_gets_no_path(caplog):
    bench = Bench(PlannerParams(astar=AStarParams(max_map_cells=1000)))
    bench.map(two_door_room())
    bench.pose(0.5, 0.5)
    with caplog.at_level(logging.WARNING, logger="mbot.planner"):
        bench.goal(2.5, 0.5)
    assert len(bench.paths[-1]) == 1 and "60 x 40 cells exceed the planner's limit of 1000" in caplog.text
    assert bench.node.distances() is None
    bench.sim.close()


def test_a_malformed_map_is_counted_and_the_previous_map_kept(bench):
    bench.map(two_door_room())
    bad = grid_to_msg(two_door_room(low_door=False, high_door=False), 0)
    bad.num_cells = 7                  # disagrees with width x height
    bench.sim.publish(channels.SLAM_MAP, bad)
    bench.sim.run_for(0.01)
    assert bench.sim.dispatcher.stats[channels.SLAM_MAP].malformed == 1
    bench.pose(0.5, 0.5)
    bench.goal(2.5, 0.5)
    assert len(bench.paths[-1]) >= 2   # planned on the good map that came before


def test_nearest_point_on_path_never_goes_back():
    path = [Pose(0, 0, 0), Pose(2, 0, 0), Pose(2, 2, 0), Pose(0, 2, 0)]
    assert nearest_point_on_path(path, 1.0, 0.3) == (0, 1.0, 0.0)
    assert nearest_point_on_path(path, 1.9, 1.0) == (1, 2.0, 1.0)
    assert nearest_point_on_path(path, 1.0, 0.3, first_segment=2)[0] == 2


def test_params_are_checked():
    with pytest.raises(ValueError):
        PlannerParams(goal_reached_m=-1.0)


def test_messages_of_the_goal_type_round_trip():
    msg = goal_to_msg(Pose(1.5, -2.0, 0.25), 123)
    back = type(msg).decode(msg.encode())
    assert (back.utime, back.goal.x, back.goal.y, back.goal.theta) == (123, 1.5, -2.0, 0.25)
    assert isinstance(grid_to_msg(two_door_room(), 0), occupancy_grid_t)
