"""`mbot planner` as a real OS process on real LCM: a goal in, a safe path out, a clean stop."""

from __future__ import annotations

import signal
import subprocess
import sys

import numpy as np

from conftest import subprocess_env
from lcmtypes import robot_path_t
from mbot import channels
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.messages import goal_to_msg, grid_to_msg, path_from_msg, pose_to_msg
from mbot.testkit.livebus import Listener
from planner.astar import is_path_safe
from planner.distance import DistanceGrid


def test_planner_process_answers_a_goal_over_lcm(lcm_url):
    cells = np.full((40, 60), -100, np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = 100
    cells[:30, 30] = 100                       # a wall with a way round at the top
    grid = OccupancyGrid(cells, -1.0, -1.0, 0.05)
    proc = subprocess.Popen([sys.executable, "-m", "mbot.cli", "planner", "--lcm-url", lcm_url],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=subprocess_env())
    try:
        listener = Listener(lcm_url, channels.CONTROLLER_PATH)

        def send_inputs():   # repeated until the process, which may still be starting, answers
            listener.publish(channels.SLAM_MAP, grid_to_msg(grid, 1))
            listener.publish(channels.SLAM_POSE, pose_to_msg(Pose(-0.5, -0.5, 0.0), utime=1))
            listener.publish(channels.PLANNER_GOAL, goal_to_msg(Pose(1.5, -0.5, 0.0), 1))
            listener.spin(0.2)

        assert listener.spin_until(lambda: listener.on(channels.CONTROLLER_PATH), 30, action=send_inputs), \
            "the planner never answered"
        path = path_from_msg(robot_path_t.decode(listener.on(channels.CONTROLLER_PATH)[0]))
        assert len(path) >= 3 and any(p.y > 0.45 for p in path)   # round the top of the wall
        assert abs(path[0].x + 0.5) < 1e-6 and abs(path[-1].x - 1.5) < 1e-6
        assert is_path_safe(path, DistanceGrid.from_grid(grid), 0.1)
        assert proc.poll() is None
    finally:
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
    assert "Traceback" not in out and "path of" in out and "stopped after" in out
