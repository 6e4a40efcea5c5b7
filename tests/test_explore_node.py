"""The exploration state machine driven step by step on the simulated bus, with a scripted SLAM and motion
controller: status sequence, re-sending, re-planning, blacklisting, recovery, return home, failures, staleness."""

from __future__ import annotations

import math

import numpy as np
import pytest

from explore.courier import CourierParams
from explore.explorer import ExplorationParams, State, Status
from explore.homing import HomeParams
from explore.recovery import RecoveryParams
from explore.watchdog import WatchdogParams
from explore.node import ExplorationNode
from lcmtypes import (controller_status_t, exploration_status_t, mbot_motor_command_t, message_received_t,
                      robot_path_t)
from mbot import channels
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.messages import grid_to_msg, path_from_msg, pose_to_msg
from mbot.runtime import Node, Subscription, SimRunner, Timer
from planner.astar import is_path_safe
from planner.distance import DistanceGrid

FREE, WALL = -100, 100
HOME = Pose(0.5, 1.0, 0.0)


def room(known_columns: int = 30) -> OccupancyGrid:
    """A 3 m x 2 m room (0.05 m cells, walls all round); only its first `known_columns` columns are known."""
    cells = np.full((40, 60), FREE, np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = WALL
    cells[:, known_columns:] = 0
    return OccupancyGrid(cells, 0.0, 0.0, 0.05)


class ScriptedSlam(Node):
    """SLAM_POSE at 10 Hz and SLAM_MAP at 1 Hz from what the test sets; either can fall silent."""

    name = "scripted_slam"

    def __init__(self) -> None:
        super().__init__()
        self.pose = HOME
        self.grid = room()
        self.poses_on = True
        self.maps_on = True

    def timers(self):
        return (Timer(0.1, self.send_pose), Timer(1.0, self.send_map))

    def start(self) -> None:
        self.send_pose()
        self.send_map()

    def send_pose(self) -> None:
        if self.poses_on:
            self.publish(channels.SLAM_POSE, pose_to_msg(self.pose, utime=self.now_us()))

    def send_map(self) -> None:
        if self.maps_on:
            self.publish(channels.SLAM_MAP, grid_to_msg(self.grid, self.now_us()))


class ScriptedController(Node):
    """Acknowledges paths (unless told not to) and reports "reached" when the test says so."""

    name = "scripted_controller"

    def __init__(self) -> None:
        super().__init__()
        self.acknowledge = True
        self.paths: list[robot_path_t] = []

    def subscriptions(self):
        return (Subscription(channels.CONTROLLER_PATH, robot_path_t, self.on_path),)

    def on_path(self, msg: robot_path_t) -> None:
        self.paths.append(msg)
        if self.acknowledge:
            ack = message_received_t()
            ack.utime, ack.creation_time, ack.channel = self.now_us(), msg.utime, channels.CONTROLLER_PATH
            self.publish(channels.MSG_CONFIRM, ack)

    def report_reached(self) -> None:
        status = controller_status_t()
        status.utime, status.path_utime = self.now_us(), self.paths[-1].utime
        status.state, status.detail = controller_status_t.STATE_REACHED, "goal reached"
        self.publish(channels.CONTROLLER_STATUS, status)


class Rig:
    def __init__(self, params: ExplorationParams = ExplorationParams(), **runner) -> None:
        self.slam, self.controller, self.node = ScriptedSlam(), ScriptedController(), ExplorationNode(params)
        self.sim = SimRunner([self.slam, self.controller, self.node], **runner)
        self.status = self.sim.collect(channels.EXPLORATION_STATUS, exploration_status_t)
        self.motor = self.sim.collect(channels.MBOT_MOTOR_COMMAND, mbot_motor_command_t)

    @property
    def explorer(self):
        return self.node.explorer

    @property
    def paths(self) -> list[robot_path_t]:
        return self.controller.paths

    def last_path(self) -> list[Pose]:
        return path_from_msg(self.paths[-1])

    def run(self, seconds: float) -> None:
        self.sim.run_for(seconds)

    def drive_to_end(self) -> None:
        """The robot is where the last path ends, and the controller says so."""
        end = self.last_path()[-1]
        self.slam.pose = Pose(end.x, end.y, 0.0)
        self.run(0.15)
        self.controller.report_reached()

    def transitions(self) -> list[tuple[State, Status]]:
        """The distinct (state, status) reports in order, repeats dropped."""
        out = []
        for msg in self.status:
            item = (State(msg.state), Status(msg.status))
            if not out or out[-1] != item:
                out.append(item)
        return out


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.sim.close()


def test_whole_sequence_from_initializing_to_completed(rig):
    rig.run(0.5)
    path = rig.last_path()
    assert (path[0].x, path[0].y) == pytest.approx((HOME.x, HOME.y))
    assert path[-1].x == pytest.approx(1.375)          # the safe cell nearest the frontier at x = 1.5 m
    assert is_path_safe(path, DistanceGrid.from_grid(rig.slam.grid), 0.1)
    rig.drive_to_end()
    rig.slam.grid = room(known_columns=60)            # the robot saw the rest of the room from there
    rig.run(1.5)
    assert rig.explorer.state == State.RETURNING_HOME
    home_path = rig.last_path()
    assert (home_path[-1].x, home_path[-1].y, home_path[-1].theta) == pytest.approx((HOME.x, HOME.y, HOME.theta))
    rig.drive_to_end()
    rig.run(0.1)
    assert rig.explorer.state == State.COMPLETED_EXPLORATION and rig.explorer.reason == ""
    assert len(rig.paths[-1].path) == 1                   # and the robot is told to stop
    I, E, R, C = (State.INITIALIZING, State.EXPLORING_MAP, State.RETURNING_HOME, State.COMPLETED_EXPLORATION)
    IN, OK = Status.IN_PROGRESS, Status.COMPLETE
    assert rig.transitions() == [(I, IN), (I, OK), (E, IN), (E, OK), (R, IN), (R, OK), (C, OK)]
    before = len(rig.status)
    rig.run(5.0)
    assert len(rig.status) - before == 5                  # about 1 Hz, even when nothing changes
    assert all(m.state == C and m.status == OK for m in rig.status[before:])


def test_a_path_is_sent_again_until_acknowledged():
    rig = Rig()
    rig.controller.acknowledge = False
    rig.run(2.05)
    utimes = [p.utime for p in rig.paths]
    assert len(utimes) == 5 and len(set(utimes)) == 1      # at 0, 0.5, 1.0, 1.5, 2.0 s: the same path
    rig.controller.acknowledge = True
    rig.run(0.5)
    assert len(rig.paths) == 6 and rig.explorer.stats.resends == 5
    rig.run(2.0)
    assert len(rig.paths) == 6                             # acknowledged: no more sends
    rig.sim.close()


def test_a_path_never_acknowledged_fails_exploration():
    rig = Rig(ExplorationParams(courier=CourierParams(max_sends=3)))
    rig.controller.acknowledge = False
    rig.run(2.0)
    assert rig.explorer.state == State.FAILED_EXPLORATION
    assert "acknowledged none of 3 sends" in rig.explorer.reason
    assert rig.transitions()[-2:] == [(State.EXPLORING_MAP, Status.FAILED), (State.FAILED_EXPLORATION, Status.FAILED)]
    rig.sim.close()


@pytest.mark.parametrize("wall_x, stops", [(0.7, True), (1.1, False)])
def test_a_new_map_that_blocks_the_path_makes_a_new_safe_path(rig, wall_x, stops):
    rig.run(0.5)
    first = rig.last_path()
    assert len(first) == 2                                 # straight along y = 1 m
    grid = rig.slam.grid.copy()
    i = round(wall_x / 0.05)
    grid.cells[15:26, i:i + 2] = WALL                      # a box across the path, 0.2 m or 0.6 m ahead
    rig.slam.grid = grid
    sent = len(rig.paths)
    rig.run(1.0)
    new = [path_from_msg(p) for p in rig.paths[sent:]]
    assert [len(p) == 1 for p in new[:-1]] == ([True] if stops else [])
    assert len(new[-1]) > 2 and is_path_safe(new[-1], DistanceGrid.from_grid(grid), 0.1)
    assert rig.explorer.stats.unsafe_paths == 1 and rig.explorer.state == State.EXPLORING_MAP


def test_a_frontier_that_stays_after_its_goal_is_reached_is_blacklisted(rig):
    rig.run(0.5)
    goals = []
    for _ in range(3):                                     # max_failures = 3: reached thrice, still there
        goals.append(rig.last_path()[-1])
        rig.drive_to_end()
        rig.run(1.0)
    assert all(g.distance_to(goals[0]) < 0.05 for g in goals)
    assert rig.explorer.memory.blacklisted_count == 1
    assert rig.explorer.state == State.RETURNING_HOME      # nothing else to explore
    assert rig.last_path()[-1].distance_to(HOME) < 1e-9
    rig.drive_to_end()
    rig.run(0.5)
    # no reachable place shows it (a slit, a gap too narrow to pass): named, and no bar to completion
    [given_up] = rig.explorer.given_up
    assert given_up.out_of_reach and rig.explorer.state == State.COMPLETED_EXPLORATION


def test_a_frontier_given_up_is_tried_again_once_the_map_around_it_changes(rig):
    rig.run(0.5)
    for _ in range(3):                                     # given up, as above: on the way home
        rig.drive_to_end()
        rig.run(1.0)
    assert rig.explorer.state == State.RETURNING_HOME and len(rig.explorer.given_up) == 1
    grid = rig.slam.grid.copy()
    grid.cells[1:6, 30:40] = FREE                          # 50 cells beside it seen: the same frontier, changed
    rig.slam.grid = grid
    rig.run(1.0)
    assert rig.explorer.state == State.EXPLORING_MAP and rig.explorer.stats.retries == 1
    assert rig.last_path()[-1].x == pytest.approx(1.375)   # back to it
    rig.drive_to_end()
    rig.slam.grid = room(known_columns=60)                 # explored at last
    rig.run(1.5)
    rig.drive_to_end()
    rig.run(0.1)
    assert rig.explorer.state == State.COMPLETED_EXPLORATION and rig.explorer.given_up == []


def test_a_frontier_without_a_reachable_goal_is_skipped(rig):
    grid = room(known_columns=60)
    grid.cells[:, 30] = WALL                               # the far half is walled off ...
    grid.cells[20, 30] = FREE                              # ... but for a slit that rays, not the robot, pass
    grid.cells[10:30, 52:57] = 0                           # ... and holds the only unknown patch, too far
                                                           # (> 20 cells) from any cell the robot can reach
    rig.slam.grid = grid
    rig.run(0.5)
    assert len(rig.explorer.frontiers) == 1 and rig.explorer.frontiers[0].blacklisted
    assert State.RETURNING_HOME in [s for s, _ in rig.transitions()]
    assert rig.explorer.state == State.COMPLETED_EXPLORATION   # home already: nothing to drive


def test_no_progress_escalates_re_plan_back_off_rotate_then_blacklist():
    params = ExplorationParams(recovery=RecoveryParams(progress_timeout_s=2.0))
    rig = Rig(params)
    rig.slam.pose = Pose(0.2, 1.0, math.pi)                # facing the wall 0.15 m away, never moving
    rig.run(0.5)
    assert len(rig.paths) == 1
    rig.run(2.0)
    assert len(rig.paths) == 2 and rig.explorer.stats.no_progress == 1   # 1: re-planned
    assert rig.paths[1].utime != rig.paths[0].utime and len(rig.paths[1].path) > 1
    rig.run(2.0)                                           # 2: stopped, then backs off (away from the wall: +x)
    assert rig.explorer.stats.back_offs == 1 and len(rig.paths[2].path) == 1
    rig.run(2.5)
    back = [(round(c.trans_v, 6), c.angular_v) for c in rig.motor]
    assert back[0] == (-0.1, 0.0) and 25 <= back.count((-0.1, 0.0)) <= 31   # 1.5 s at 20 Hz
    assert back[-1] == (0.0, 0.0)
    rig.run(2.0)                                           # re-planned after the manoeuvre, then stuck: 3: rotate
    assert rig.explorer.stats.rotations == 1
    rig.run(7.5)
    turning = [c for c in rig.motor if c.angular_v == 1.0 and c.trans_v == 0.0]
    assert 120 <= len(turning) <= 130                      # a full turn at 1 rad/s: 6.3 s at 20 Hz
    rig.run(2.5)                                           # stuck once more: 4: the frontier is given up
    assert rig.explorer.memory.blacklisted_count == 1
    assert rig.transitions()[-3:] == [(State.RETURNING_HOME, Status.IN_PROGRESS),   # and home is where it is:
                                      (State.RETURNING_HOME, Status.COMPLETE),      # incomplete, one given up
                                      (State.INCOMPLETE_EXPLORATION, Status.FAILED)]
    [given_up] = rig.explorer.given_up
    assert given_up.x_m == pytest.approx(1.5, abs=0.1) and given_up.span_m > 1.5
    assert given_up.reason == "no progress for 2 s after every recovery"
    rig.sim.close()


def test_no_progress_home_after_every_recovery_fails():
    rig = Rig(ExplorationParams(recovery=RecoveryParams(progress_timeout_s=1.0, rotate_rate_radps=3.0)))
    rig.run(0.5)
    rig.drive_to_end()
    rig.slam.grid = room(known_columns=60)
    rig.run(1.0)                                           # no frontier left: home, and the robot never moves
    assert rig.explorer.state == State.RETURNING_HOME
    rig.run(12.0)
    assert rig.explorer.state == State.FAILED_EXPLORATION
    assert rig.explorer.reason == "no progress for 1 s on the way home, and every recovery failed"
    rig.sim.close()


def test_no_safe_path_home_fails_with_the_reason():
    rig = Rig(ExplorationParams(home=HomeParams(max_home_failures=2)))
    rig.run(0.5)
    rig.slam.pose = Pose(2.0, 1.0, 0.0)
    grid = room(known_columns=60)
    grid.cells[:, 30] = WALL                               # the robot is now cut off from home
    rig.slam.grid = grid
    rig.run(2.5)
    assert rig.explorer.state == State.FAILED_EXPLORATION
    assert rig.explorer.reason.startswith("no safe path home: ")


def test_stale_slam_stops_the_robot_and_fresh_input_resumes(rig):
    rig.run(0.5)
    assert len(rig.paths) == 1
    rig.slam.poses_on = False
    rig.run(1.5)
    assert len(rig.paths) == 2 and len(rig.paths[1].path) == 1     # stopped
    assert rig.explorer.state == State.EXPLORING_MAP
    rig.slam.poses_on = True
    rig.run(0.5)
    assert len(rig.paths) == 3 and len(rig.paths[2].path) > 1       # on its way again
    rig.slam.maps_on = False
    rig.run(3.5)
    assert len(rig.last_path()) == 1 and rig.explorer.stats.stale_stops == 2


def test_slam_stale_for_too_long_fails():
    rig = Rig(ExplorationParams(watchdog=WatchdogParams(max_stale_s=5.0)))
    rig.run(0.5)
    rig.slam.poses_on = rig.slam.maps_on = False
    rig.run(7.0)
    assert rig.explorer.state == State.FAILED_EXPLORATION and "stale for more than 5 s" in rig.explorer.reason
    rig.sim.close()


def test_wire_values_match_exploration_status_t():
    for state in State:
        assert getattr(exploration_status_t, f"STATE_{state.name}") == state.value
    for status in Status:
        assert getattr(exploration_status_t, f"STATUS_{status.name}") == status.value


def test_waiting_for_slam_is_reported_and_nothing_is_sent(caplog):
    rig = Rig(ExplorationParams(watchdog=WatchdogParams(waiting_report_s=2.0)))
    rig.slam.maps_on = False
    with caplog.at_level("WARNING", logger="mbot.explore"):
        rig.run(4.5)
    assert rig.explorer.state == State.INITIALIZING and rig.paths == []
    assert [r.getMessage() for r in caplog.records] == ["no SLAM_MAP after 2 s: waiting", "no SLAM_MAP after 4 s: waiting"]
    assert {(m.state, m.status) for m in rig.status} == {(State.INITIALIZING, Status.IN_PROGRESS)}
    rig.sim.close()


def _slam_status(localized: bool, utime: int):
    from mbot.messages import slam_status_to_msg
    from mbot.slam_status import GLOBAL, TRACKING, SlamStatus
    return slam_status_to_msg(SlamStatus(utime, TRACKING if localized else GLOBAL, localized))


def test_exploration_waits_for_slam_to_localize_then_starts():
    rig = Rig()
    rig.sim.publish(channels.SLAM_STATUS, _slam_status(False, 0))
    rig.run(2.0)
    assert rig.explorer.state == State.INITIALIZING and rig.paths == []
    rig.sim.publish(channels.SLAM_STATUS, _slam_status(True, rig.sim.now_us()))
    rig.run(0.5)
    assert rig.explorer.state == State.EXPLORING_MAP and len(rig.paths) == 1 and len(rig.paths[0].path) > 1
    rig.sim.close()


def test_losing_localization_stops_the_robot_and_regaining_it_resumes(rig):
    rig.sim.publish(channels.SLAM_STATUS, _slam_status(True, 0))
    rig.run(0.5)
    assert len(rig.paths) == 1
    rig.sim.publish(channels.SLAM_STATUS, _slam_status(False, rig.sim.now_us()))  # a kidnapping
    rig.run(1.0)
    assert len(rig.paths) == 2 and len(rig.paths[1].path) == 1 and rig.motor == []
    rig.run(5.0)
    assert len(rig.paths) == 2 and rig.explorer.state == State.EXPLORING_MAP  # holds still, sends nothing
    rig.sim.publish(channels.SLAM_STATUS, _slam_status(True, rig.sim.now_us()))
    rig.run(0.5)
    assert len(rig.paths) == 3 and len(rig.paths[2].path) > 1


def test_unlocalized_for_too_long_fails_with_the_reason():
    rig = Rig(ExplorationParams(watchdog=WatchdogParams(max_unlocalized_s=4.0)))
    rig.run(0.5)
    rig.sim.publish(channels.SLAM_STATUS, _slam_status(False, rig.sim.now_us()))
    rig.run(6.0)
    assert rig.explorer.state == State.FAILED_EXPLORATION
    assert rig.explorer.reason == "SLAM not localized for more than 4 s"
    rig.sim.close()
