"""The parts of the exploration state machine, each on its own: the path courier, the staleness watchdog and
the controller hold, the progress monitor and recovery ladder, the trip home, frontier failure memory with
its second chances, target selection and its strategies."""

from __future__ import annotations

import math

import numpy as np
import pytest

from explore.blacklist import FailureMemory, RetryParams
from explore.courier import CourierParams, PathCourier
from explore.frontiers import find_frontiers
from explore.homing import HomeParams, HomeStep, TripHome
from explore.recovery import ProgressMonitor, RecoveryLadder, RecoveryParams, Rung
from explore.selection import SelectionParams, TargetSelector
from explore.targets import Scoring, Strategy, score, unknown_area_m2
from explore.watchdog import ControllerHold, StalenessWatchdog, Verdict, WatchdogParams
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from planner.astar import AStarParams, path_costs
from planner.distance import DistanceGrid

FREE, WALL = -100, 100
S = 1_000_000   # microseconds per second
ASTAR = AStarParams(robot_radius_m=0.14)


def room(known_columns: int = 30, width: int = 60) -> OccupancyGrid:
    """A room of 0.05 m cells, 2 m high, walls all round; only its first `known_columns` columns are known."""
    cells = np.full((40, width), FREE, np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = WALL
    cells[:, known_columns:] = 0
    return OccupancyGrid(cells, 0.0, 0.0, 0.05)


# --- the path courier

def test_courier_sends_fresh_utimes_and_resends_the_latest_until_confirmed():
    courier = PathCourier(CourierParams(confirm_timeout_s=0.5, max_sends=3))
    a = courier.send([Pose(0, 0, 0), Pose(1, 0, 0)], 10)
    b = courier.send([Pose(0, 0, 0)], 10)                    # same time: still a utime of its own
    assert (a.utime, b.utime) == (10, 11)
    assert courier.resend(10 + S // 4) is None               # not due yet
    assert courier.resend(10 + S // 2) == b                  # the latest, with its utime
    assert not courier.confirm(a.utime) and not courier.confirmed   # an older path's acknowledgement
    assert courier.confirm(b.utime) and courier.confirmed
    assert not courier.confirm(b.utime)                      # only the first time counts
    assert courier.resend(10 + 5 * S) is None and courier.failure == ""


def test_courier_gives_up_after_max_sends():
    courier = PathCourier(CourierParams(confirm_timeout_s=0.5, max_sends=3))
    courier.send([Pose(0, 0, 0)], 0)
    sent = [courier.resend(k * S // 2) for k in range(1, 5)]
    assert [s is not None for s in sent] == [True, True, False, False]
    assert courier.failure == "the motion controller acknowledged none of 3 sends of a path on CONTROLLER_PATH"


def test_courier_params_are_checked():
    with pytest.raises(ValueError, match="confirm_timeout_s"):
        CourierParams(confirm_timeout_s=0.0)
    with pytest.raises(ValueError, match="max_sends"):
        CourierParams(max_sends=0)


# --- the staleness watchdog and the controller hold

def test_watchdog_stops_holds_resumes_and_expires():
    dog = StalenessWatchdog(WatchdogParams(pose_timeout_s=1.0, map_timeout_s=3.0, max_stale_s=5.0))
    dog.pose_in(0)
    dog.map_in(0)
    assert dog.check(S, lost=False) == Verdict.FRESH
    assert dog.check(S + 1, lost=False) == Verdict.STOPPED and dog.stale   # the pose 1 s old
    assert dog.check(2 * S, lost=False) == Verdict.HELD
    dog.pose_in(2 * S)
    assert dog.check(2 * S, lost=False) == Verdict.RESUMED and not dog.stale
    assert dog.check(3 * S + 1, lost=False) == Verdict.STOPPED              # now the map, 3 s old
    assert dog.check(8 * S + 2, lost=False) == Verdict.EXPIRED
    assert dog.reason == "SLAM pose or map stale for more than 5 s"


def test_watchdog_waits_longer_for_a_lost_slam():
    dog = StalenessWatchdog(WatchdogParams(max_stale_s=5.0, max_unlocalized_s=20.0))
    dog.pose_in(0)
    dog.map_in(0)
    assert dog.check(0, lost=True) == Verdict.STOPPED
    for t in range(0, 20, 1):
        dog.pose_in(t * S)
        dog.map_in(t * S)
        assert dog.check(t * S, lost=True) == Verdict.HELD if t else True
    dog.pose_in(21 * S)
    dog.map_in(21 * S)
    assert dog.check(21 * S, lost=True) == Verdict.EXPIRED and dog.reason == "SLAM not localized for more than 20 s"


def test_controller_hold_lasts_at_most_its_limit():
    hold = ControllerHold(max_s=5.0)
    assert not hold.held and not hold.release() and hold.expired(100 * S) == ""
    hold.hold("odometry stale", S)
    hold.hold("odometry frozen", 2 * S)                      # the hold runs from the first
    assert hold.held and hold.expired(6 * S) == ""
    assert hold.expired(6 * S + 1) == "the motion controller held the robot for more than 5 s (odometry frozen)"
    assert hold.release() and not hold.held


# --- progress and the recovery ladder

def test_progress_counts_from_the_last_move_or_turn():
    monitor = ProgressMonitor(RecoveryParams(progress_timeout_s=2.0, progress_min_m=0.05, progress_min_rad=0.3))
    monitor.on_pose(Pose(0, 0, 0), 0)
    monitor.on_pose(Pose(0.04, 0, 0.2), S)                   # too little of either
    assert not monitor.stuck(2 * S) and monitor.stuck(2 * S + 1)
    monitor.on_pose(Pose(0.0, 0, 0.31), 3 * S)               # turned enough
    assert not monitor.stuck(5 * S) and monitor.stuck(5 * S + 1)
    monitor.no_earlier_than(4 * S)
    assert not monitor.stuck(6 * S)


def test_ladder_climbs_replan_back_off_rotate_give_up_and_steps_over_what_it_cannot():
    grid = room(known_columns=60)
    distances = DistanceGrid.from_grid(grid)
    ladder = RecoveryLadder(RecoveryParams(back_off_m=0.15, back_off_speed_mps=0.1, rotate_rate_radps=1.0))
    facing_wall = Pose(0.2, 1.0, math.pi)
    assert ladder.climb(True, facing_wall, lambda: distances) == (Rung.REPLAN, None)
    rung, manoeuvre = ladder.climb(True, facing_wall, lambda: distances)
    assert rung == Rung.BACK_OFF and (manoeuvre.v_mps, manoeuvre.duration_s) == (-0.1, pytest.approx(1.5))
    rung, manoeuvre = ladder.climb(True, facing_wall, lambda: distances)
    assert rung == Rung.ROTATE and manoeuvre.duration_s == pytest.approx(2 * math.pi)
    assert ladder.climb(True, facing_wall, lambda: distances) == (Rung.GIVE_UP, None)
    assert ladder.level == 0
    rung, _ = ladder.climb(False, None, None)               # no goal, no pose: straight to rotating
    assert rung == Rung.ROTATE


def test_ladder_runs_a_manoeuvre_after_the_controller_falls_quiet():
    ladder = RecoveryLadder(RecoveryParams(controller_quiet_s=0.6, manoeuvre_settle_s=0.3, rotate_rate_radps=2.0))
    _, turn = ladder.climb(False, None, None)
    ladder.start(turn, 0)
    assert ladder.manoeuvring and ladder.drive(S // 2) == (None, False)
    assert ladder.drive(S) == ((0.0, 2.0), False)
    end = round((0.6 + math.pi + 0.3) * S)
    assert ladder.drive(end - 1) == ((0.0, 0.0), False)     # settling
    assert ladder.drive(end) == (None, True) and not ladder.manoeuvring
    ladder.start(turn, 0)
    assert ladder.cancel() and not ladder.cancel()


# --- the trip home

def test_trip_home_plans_waits_and_fails_after_max_failures():
    trip = TripHome(HomeParams(home_tolerance_m=0.05, max_home_failures=2))
    trip.set_home(Pose(0.5, 1.0, 0.0))
    trip.set_home(Pose(2.0, 1.0, 0.0))                       # the first pose is home
    grid = room(known_columns=60)
    step, result = trip.plan(grid, Pose(2.0, 1.0, 0.0), ASTAR, DistanceGrid.from_grid(grid))
    assert step == HomeStep.FOLLOW and result.path[-1].x == pytest.approx(0.5)
    grid.cells[:, 30] = WALL                                 # cut off
    distances = DistanceGrid.from_grid(grid)
    assert trip.plan(grid, Pose(2.0, 1.0, 0.0), ASTAR, distances)[0] == HomeStep.WAIT
    assert trip.plan(grid, Pose(2.0, 1.0, 0.0), ASTAR, distances)[0] == HomeStep.FAIL
    assert trip.reason.startswith("no safe path home: ")
    grid.cells[10:30, 20:40] = WALL                          # the robot inside a block, far from free space
    assert trip.plan(grid, Pose(1.5, 1.0, 0.0), ASTAR, DistanceGrid.from_grid(grid))[0] == HomeStep.RECOVER
    assert trip.at_home(Pose(0.54, 1.0, 1.0)) and not trip.at_home(Pose(0.56, 1.0, 0.0))


def test_home_inside_the_clearance_of_a_shifted_map_is_reached_at_the_safe_cell_nearest_it():
    """After a SLAM restart the map may have moved so that home lies within the robot's clearance of a wall:
    the path ends at the safe cell the planner moved the goal to, and arriving there is home (in maze seed 2
    with SLAM killed at 60 s, the explorer had planned a 0.01 m path home again and again, 0.09 m off, for
    800 simulated s)."""
    trip = TripHome(HomeParams(home_tolerance_m=0.05))
    trip.set_home(Pose(0.5, 1.0, 0.0))
    grid = room(known_columns=60)
    grid.cells[10:30, 11] = WALL                             # a wall face 0.05 m from home (x 0.55-0.60)
    step, result = trip.plan(grid, Pose(2.0, 1.0, 0.0), ASTAR, DistanceGrid.from_grid(grid))
    assert step == HomeStep.FOLLOW
    end = result.path[-1]
    assert 0.05 < trip.error_m(end) <= ASTAR.snap_radius_m   # moved off home, to a safe cell
    assert trip.at_home(end) and not trip.at_home(Pose(2.0, 1.0, 0.0))


# --- failure memory and second chances

def frontier_of(grid: OccupancyGrid, pose: Pose = Pose(0.5, 1.0, 0.0)):
    costs = path_costs(grid, pose, ASTAR, DistanceGrid.from_grid(grid))
    [frontier] = find_frontiers(grid, np.isfinite(costs))
    return frontier


def test_a_given_up_frontier_is_tried_again_when_the_map_around_it_changes():
    grid = room()
    frontier = frontier_of(grid)
    memory = FailureMemory(3, retry=RetryParams(max_retries=1, changed_cells=40))
    memory.blacklist(frontier, grid, "no path", (0.5, 1.0))
    assert memory.is_blacklisted(frontier, 0.05) and memory.parole(grid, (0.5, 1.0)) == []
    newer = grid.copy()
    newer.cells[10:14, 30:39] = FREE                         # 36 cells seen: not yet enough
    assert memory.changed_cells(memory.remembered[0], newer) == 36 and memory.parole(newer, (0.5, 1.0)) == []
    newer.cells[14, 30:34] = FREE
    [(entry, why)] = memory.parole(newer, (0.5, 1.0))
    assert why == "40 cells around it changed" and not memory.is_blacklisted(frontier, 0.05)
    assert memory.fail(frontier, newer, "no path again")     # one more failure gives it up again ...
    newer.cells[20:30, 30:40] = FREE
    assert memory.parole(newer, (0.5, 1.0)) == []            # ... for good: max_retries used
    assert entry.reason == "no path again" and entry.retries == 1


def test_a_given_up_frontier_is_tried_again_from_another_side():
    grid = room()
    frontier = frontier_of(grid)                             # the line x = 1.5 m
    memory = FailureMemory(1, retry=RetryParams(side_m=1.0, side_rad=math.pi / 2))
    assert memory.fail(frontier, grid, "still there", (1.3, 1.0))
    assert not memory.from_another_side(memory.remembered[0], (0.5, 1.0))    # same side, farther
    assert not memory.from_another_side(memory.remembered[0], (1.6, 1.0))    # other side, too near
    assert memory.from_another_side(memory.remembered[0], (2.6, 1.2))
    [(_, why)] = memory.parole(grid, (2.6, 1.2))
    assert why == "the robot can try it from another side"


def test_retry_params_are_checked():
    with pytest.raises(ValueError, match="changed_cells"):
        RetryParams(changed_cells=0)
    with pytest.raises(ValueError, match="side_m"):
        RetryParams(side_m=math.nan)


# --- selection and strategies

def two_frontier_room() -> OccupancyGrid:
    """A 5 m x 2 m room, known but for a small pocket at its west wall (a frontier 1 m long at x = 0.25 m)
    and everything east of x = 3.5 m (a frontier 1.9 m long, much unknown behind it)."""
    cells = np.full((40, 100), FREE, np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = WALL
    cells[10:30, 1:5] = 0
    cells[:, 70:] = 0
    return OccupancyGrid(cells, 0.0, 0.0, 0.05)


@pytest.mark.parametrize("strategy", list(Strategy))
def test_strategies_score_frontiers_as_documented(strategy):
    grid = two_frontier_room()
    start = Pose(1.25, 1.0, 0.0)
    costs = path_costs(grid, start, ASTAR, DistanceGrid.from_grid(grid))
    frontiers = [f for f in find_frontiers(grid, np.isfinite(costs)) if f.goal_m is not None]
    assert len(frontiers) == 2
    scoring = Scoring(strategy=strategy, size_weight=0.5, gain_radius_m=1.0, gain_weight_m_per_m2=2.0)
    ranked = score(frontiers, costs, grid, start, scoring)
    cost = [float(costs[grid.cell_of(*f.goal_m)[::-1]]) for f in frontiers]
    if strategy == Strategy.NEAREST:
        expected = [float(np.hypot(*(f.points_m - (1.25, 1.0)).T).min()) for f in frontiers]
    elif strategy == Strategy.COST:
        expected = [c - 0.5 * f.span_m for c, f in zip(cost, frontiers)]
    else:
        gains = unknown_area_m2(grid, [f.goal_m for f in frontiers], 1.0)
        expected = [c - 2.0 * g for c, g in zip(cost, gains)]
    assert ranked == [(pytest.approx(v), k) for v, k in sorted(zip(expected, range(2)))]
    first = frontiers[ranked[0][1]]
    # the pocket beside the robot is nearest and cheapest even less the size bonus; the unknown area behind
    # the long frontier (worth 2 m of path per m^2 here) wins it the choice by gain
    assert (first.centroid_m[0] > 3.0) == (strategy == Strategy.GAIN)


def test_unknown_area_is_summed_in_a_square_around_each_point():
    grid = room()                                            # unknown from column 30 (x = 1.5 m) on
    area = unknown_area_m2(grid, [(1.5, 1.0), (0.5, 1.0), (2.9, 0.1)], 0.25)
    assert area == pytest.approx([6 * 11 * 0.0025, 0.0, 8 * 8 * 0.0025])   # clipped at the grid's edge


def test_selector_names_the_frontiers_given_up():
    grid = room()
    selector = TargetSelector(SelectionParams(max_failures=2))
    pose = Pose(0.5, 1.0, 0.0)
    [frontier] = selector.survey(grid, pose, 1, ASTAR, DistanceGrid.from_grid(grid))
    assert selector.candidates(grid, (0.5, 1.0)) == [frontier]
    selector.fail(frontier, "first", grid, pose)
    selector.fail(frontier, "its goal was reached but it is still there", grid, pose)
    assert selector.candidates(grid, (0.5, 1.0)) == []
    [given_up] = selector.given_up(0.05)
    assert (given_up.x_m, given_up.reason) == (pytest.approx(1.475), "its goal was reached but it is still there")
    assert str(given_up) == f"(1.48, 1.00) {given_up.span_m:.2f} m wide: its goal was reached but it is still there"


def test_a_bent_frontier_with_its_centroid_out_of_reach_gets_a_goal_by_its_cells():
    cells = np.zeros((120, 120), np.int8)                    # 6 m x 6 m, unknown but for an L of free strips
    cells[:12, :] = FREE
    cells[:, :12] = FREE
    cells[0, :] = cells[:, 0] = cells[-1, :] = cells[:, -1] = WALL
    grid = OccupancyGrid(cells, 0.0, 0.0, 0.05)
    pose = Pose(0.3, 0.3, 0.0)
    distances = DistanceGrid.from_grid(grid)
    reachable = np.isfinite(path_costs(grid, pose, ASTAR, distances))
    [frontier] = TargetSelector().survey(grid, pose, 1, ASTAR, distances)
    cx, cy = grid.cell_of(*frontier.centroid_m)
    assert not reachable[max(cy - 20, 0):cy + 21, max(cx - 20, 0):cx + 21].any()   # none within 1 m of its centroid
    assert frontier.goal_m is not None
    gap = np.hypot(*(frontier.points_m - frontier.goal_m).T).min()
    assert gap <= 20 * 0.05                                  # within goal_search_cells of one of its cells
    assert np.isfinite(path_costs(grid, pose, ASTAR, distances)[grid.cell_of(*frontier.goal_m)[::-1]])


def test_free_cells_beyond_a_thick_wall_leave_nothing_to_explore():
    """A room known all round, its walls two cells thick, and free cells a noisy map left outside its north
    wall beside the never-seen outside: they are frontier cells but no frontier the robot can see into, so
    there is no candidate, nothing given up, and nothing stranded; a gap in the wall makes them one."""
    cells = np.zeros((50, 70), np.int8)
    cells[5:45, 5:65] = WALL
    cells[7:43, 7:63] = FREE
    cells[45, 10:40] = FREE                                # beyond the north wall
    grid = OccupancyGrid(cells, 0.0, 0.0, 0.05)
    selector = TargetSelector()
    pose = Pose(1.0, 1.0, 0.0)
    assert selector.survey(grid, pose, 1, ASTAR, DistanceGrid.from_grid(grid)) == []
    assert selector.candidates(grid, (1.0, 1.0)) == [] and selector.given_up(0.05) == [] and not selector.stranded
    cells[43:45, 20:30] = FREE                             # a doorway through the wall
    door = OccupancyGrid(cells, 0.0, 0.0, 0.05)
    [frontier] = selector.survey(door, pose, 2, ASTAR, DistanceGrid.from_grid(door))
    assert frontier.goal_m is not None and selector.candidates(door, (1.0, 1.0)) == [frontier]
