"""The viewer, driven by messages on the simulated bus and by real matplotlib key and mouse events (Agg)."""

from __future__ import annotations

import io
import math

import matplotlib.image
import numpy as np
import pytest
from matplotlib.backend_bases import KeyEvent, MouseEvent
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from explore.frontiers import frontier_points
from botgui.node import ViewerNode
from botgui.render import RenderParams, ray_polyline
from botgui.state import ChannelActivity, ViewerState
from botgui.viewer import Viewer
from lcmtypes import exploration_status_t, mbot_motor_command_t, odometry_t, planner_goal_t
from mbot import channels
from mbot.geometry import Pose
from mbot.grid import OccupancyGrid
from mbot.maps.mapfile import read_map
from mbot.maps.load import load_map
from mbot.messages import (grid_to_msg, particles_to_msg, path_to_msg, goal_from_msg, pose_to_msg,
                           scan_to_msg)
from mbot.runtime import SimRunner
from mbot.scan import LidarScan


def world_grid() -> OccupancyGrid:
    """4 m x 3 m at 5 cm: unknown left third, free middle, an occupied block on the right."""
    grid = OccupancyGrid.unknown(80, 60, 0.05, origin_x_m=-2.0, origin_y_m=-1.5)
    grid.cells[:, 27:] = -128
    grid.cells[20:40, 60:70] = 127
    return grid


def full_scan(n: int = 360, range_m: float = 1.0) -> LidarScan:
    thetas = np.linspace(0, 2 * np.pi, n, endpoint=False).astype(np.float32)
    return LidarScan(0, np.full(n, range_m, np.float32), thetas, np.zeros(n, np.int64), np.zeros(n, np.float32))


class Rig:
    """A viewer on an Agg figure hosted by the simulated runner, with probes on what it publishes."""

    def __init__(self, tmp_path=None):
        self.state = ViewerState()
        self.node = ViewerNode(self.state)
        params = RenderParams()
        self.figure = Figure(figsize=params.figure_size_in, dpi=params.dpi)
        self.canvas = FigureCanvasAgg(self.figure)
        self.viewer = Viewer(self.figure, self.node, tmp_path or ".", params)
        self.viewer.connect()
        self.sim = SimRunner([self.node])
        self.commands = self.sim.collect(channels.MBOT_MOTOR_COMMAND, mbot_motor_command_t)
        self.goals = self.sim.collect(channels.PLANNER_GOAL, planner_goal_t)

    def frame(self):
        self.viewer.update(self.sim.now_us())
        self.canvas.draw()

    def key(self, key: str):
        self.canvas.callbacks.process("key_press_event", KeyEvent("key_press_event", self.canvas, key))
        self.sim.run_for(0.001)  # deliver what the key published

    def pixel_of(self, x_m: float, y_m: float) -> tuple[float, float]:
        return tuple(self.viewer.renderer.ax.transData.transform((x_m, y_m)))

    def rgb_at(self, image: np.ndarray, x_m: float, y_m: float) -> np.ndarray:
        """RGB 0..255 of an image (rows top-down, as saved) at a world point."""
        px, py = self.pixel_of(x_m, y_m)
        return np.round(image[image.shape[0] - 1 - int(py), int(px), :3] * 255)

    def snapshot(self) -> np.ndarray:
        buffer = io.BytesIO()
        self.figure.savefig(buffer, format="png")
        buffer.seek(0)
        return matplotlib.image.imread(buffer)


@pytest.fixture
def rig(tmp_path):
    r = Rig(tmp_path)
    yield r
    r.sim.close()


# --- frontiers ---

def test_frontier_points_are_centres_of_free_cells_beside_unknown():
    grid = world_grid()
    points = frontier_points(grid)
    assert len(points) == 60  # the free column next to the unknown third, one per row
    assert np.allclose(points[:, 0], -2.0 + 27.5 * 0.05)
    assert np.allclose(np.sort(points[:, 1]), -1.5 + (np.arange(60) + 0.5) * 0.05)


# --- state: rates and staleness ---

def test_channel_rate_and_age_follow_arrivals():
    activity = ChannelActivity(window_s=2.0)
    for k in range(30):
        activity.record("LIDAR", 1_000_000 + k * 100_000)  # 10 Hz for 3 s
    now = 1_000_000 + 29 * 100_000
    assert activity.rate_hz("LIDAR", now) == pytest.approx(10.0)
    assert activity.age_s("LIDAR", now + 500_000) == pytest.approx(0.5)
    assert activity.rate_hz("LIDAR", now + 2_500_000) == 0.0
    assert activity.age_s("ODOMETRY", now) is None and activity.rate_hz("ODOMETRY", now) == 0.0


def test_silent_streams_turn_stale_but_on_demand_paths_do_not(rig):
    for _ in range(10):
        rig.sim.publish(channels.LIDAR, scan_to_msg(full_scan()))
        rig.sim.publish(channels.CONTROLLER_PATH, path_to_msg([Pose(0, 0, 0), Pose(1, 0, 0)], 0))
        rig.sim.run_for(0.1)
    assert not rig.state.is_stale(channels.LIDAR, rig.sim.now_us())
    rig.frame()
    assert "LIDAR 5.0Hz" in rig.viewer.renderer.status_text.get_text()
    rig.sim.run_for(4.0)
    assert rig.state.is_stale(channels.LIDAR, rig.sim.now_us())
    assert not rig.state.is_stale(channels.CONTROLLER_PATH, rig.sim.now_us())
    assert not rig.state.is_stale(channels.ODOMETRY, rig.sim.now_us())  # never heard: unknown, not stale
    rig.frame()
    text = rig.viewer.renderer.status_text.get_text()
    assert "LIDAR STALE 4.1s" in text and "ODOMETRY -" in text and "CONTROLLER_PATH 0.0Hz 4.1s" in text


def test_trails_keep_thinned_history_per_source(rig):
    for k in range(50):
        rig.sim.publish(channels.ODOMETRY, pose_to_msg(Pose(0.001 * k, 0, 0), odometry_t))  # 1 mm steps
        rig.sim.publish(channels.SLAM_POSE, pose_to_msg(Pose(0.05 * k, 1.0, 0)))
    rig.sim.run_for(0.01)
    assert len(rig.state.trails[channels.SLAM_POSE]) == 50
    assert len(rig.state.trails[channels.ODOMETRY]) == 5  # one point per centimetre
    assert np.allclose(rig.state.trails[channels.SLAM_POSE].xy()[-1], (2.45, 1.0))


def test_exploration_status_shows_by_name(rig):
    msg = exploration_status_t()
    msg.state, msg.status = exploration_status_t.STATE_RETURNING_HOME, exploration_status_t.STATUS_IN_PROGRESS
    rig.sim.publish(channels.EXPLORATION_STATUS, msg)
    rig.sim.run_for(0.01)
    rig.frame()
    assert rig.viewer.renderer.status_text.get_text().startswith("RETURNING_HOME (IN_PROGRESS)")


def test_slam_localization_shows_in_the_status_line(rig):
    from mbot.messages import slam_status_to_msg
    from mbot.slam_status import GLOBAL, TRACKING, SlamStatus

    rig.sim.publish(channels.SLAM_STATUS, slam_status_to_msg(SlamStatus(1, GLOBAL, False, position_spread_m=1.234,
                                                                        scans_processed=3,
                                                                        num_particles=5000)))
    rig.sim.run_for(0.01)
    rig.frame()
    assert "SLAM global (5000 particles) NOT LOCALIZED (spread 1.23 m), 3 scans used, 0 dropped |" in \
        rig.viewer.renderer.status_text.get_text()
    rig.sim.publish(channels.SLAM_STATUS, slam_status_to_msg(SlamStatus(2, TRACKING, True, num_particles=180, scans_processed=9,
                                                                        scans_dropped=2,
                                                                        main_drop_reason="out_of_order")))
    rig.sim.run_for(0.6)  # the status line is rewritten at most every 0.5 s
    rig.frame()
    text = rig.viewer.renderer.status_text.get_text()
    assert "SLAM tracking (180 particles), 9 scans used, 2 dropped (out of order) |" in text and "NOT LOCALIZED" not in text


def test_a_slam_that_uses_no_scan_says_so_and_why(rig):
    from mbot.messages import slam_status_to_msg
    from mbot.slam_status import MAPPING, SlamStatus

    rig.sim.publish(channels.SLAM_STATUS, slam_status_to_msg(SlamStatus(1, MAPPING, False, scans_dropped=45,
                                                                        main_drop_reason="without_pose")))
    rig.sim.run_for(0.01)
    rig.frame()
    assert "SLAM USES NO SCAN: 0 scans used, 45 dropped (without pose)" in rig.viewer.renderer.status_text.get_text()


def test_no_returns_at_the_lidars_maximum_range_are_drawn_as_no_ray():
    scan = LidarScan(0, np.array([2.0, 8.0, 7.995, 12.0], np.float32), np.array([0.0, 1.0, 2.0, 3.0], np.float32),
                     np.zeros(4, np.int64), np.zeros(4, np.float32))
    assert len(ray_polyline(Pose(0, 0, 0), scan)[0]) == 3 * 3                    # 12 m is the A1's no-return
    assert len(ray_polyline(Pose(0, 0, 0), scan, max_range_m=8.0)[0]) == 3 * 1   # the course simulator's


# --- drawing ---

def test_lidar_rays_leave_the_pose_clockwise_and_skip_short_ranges():
    scan = LidarScan(0, np.array([2.0, 0.15, 1.0, 0.1], np.float32),
                     np.array([0.0, 1.0, np.pi / 2, 2.0], np.float32), np.zeros(4, np.int64), np.zeros(4, np.float32))
    xs, ys = ray_polyline(Pose(1.0, 2.0, np.pi / 2), scan)
    assert len(xs) == 6  # two valid beams, three points each
    assert np.allclose([xs[0], ys[0], xs[1], ys[1]], [1.0, 2.0, 1.0, 4.0])  # beam 0 along the heading (+y)
    assert np.allclose([xs[4], ys[4]], [2.0, 2.0], atol=1e-6)  # thetas grow clockwise: +90 deg is the robot's right
    assert np.isnan(xs[2]) and np.isnan(ys[5])


def test_snapshot_shows_map_greys_robot_at_its_pose_and_path(rig):
    rig.sim.publish(channels.SLAM_MAP, grid_to_msg(world_grid(), rig.sim.now_us()))
    rig.sim.publish(channels.SLAM_POSE, pose_to_msg(Pose(0.0, 0.5, 0.0)))
    rig.sim.publish(channels.CONTROLLER_PATH, path_to_msg([Pose(0.0, -0.5, 0), Pose(1.0, -0.5, 0)], 0))
    rig.sim.run_for(0.01)
    rig.frame()
    image = rig.snapshot()
    assert np.allclose(rig.rgb_at(image, -1.5, -1.0), 128, atol=2)         # unknown: mid-grey
    assert np.allclose(rig.rgb_at(image, -0.5, 1.0), 255, atol=2)          # free: white
    assert np.allclose(rig.rgb_at(image, 1.25, 0.0), 0, atol=2)            # occupied: black
    r, g, b = rig.rgb_at(image, 0.08, 0.5)                                 # the heading line, along +x
    assert r > 180 and g < 90 and b < 90
    r, g, b = rig.rgb_at(image, 0.0, 0.57)                                 # inside the robot's circle
    assert r > g + 40 and g == pytest.approx(b, abs=6)
    assert np.allclose(rig.rgb_at(image, -0.5, 0.2), 255, atol=2)          # beyond the radius: still white
    r, g, b = rig.rgb_at(image, 0.5, -0.5)                                 # the path between its poses
    assert r > 200 and g < 80 and b > 200


def test_artists_are_updated_in_place_across_frames(rig):
    renderer = rig.viewer.renderer
    rig.frame()
    before = [id(a) for a in renderer.artists()]
    counts = (len(renderer.ax.lines), len(renderer.ax.images), len(renderer.ax.patches), len(renderer.ax.texts))
    rng = np.random.default_rng(1)
    for k in range(3):
        grid = world_grid()
        grid.cells[0, k] = 100
        rig.sim.publish(channels.SLAM_MAP, grid_to_msg(grid, 0))
        rig.sim.publish(channels.SLAM_POSE, pose_to_msg(Pose(0.1 * k, 0, 0.2 * k)))
        rig.sim.publish(channels.TRUE_POSE, pose_to_msg(Pose(0.1 * k, 0.1, 0)))
        rig.sim.publish(channels.LIDAR, scan_to_msg(full_scan(range_m=1.0 + k)))
        rig.sim.publish(channels.SLAM_PARTICLES, particles_to_msg(rng.normal(size=(50, 3)), np.ones(50), 0))
        rig.sim.publish(channels.CONTROLLER_PATH, path_to_msg([Pose(0, 0, 0), Pose(k + 1, 0, 0)], 0))
        rig.sim.run_for(0.1)
        rig.frame()
        assert [id(a) for a in renderer.artists()] == before
        assert (len(renderer.ax.lines), len(renderer.ax.images), len(renderer.ax.patches),
                len(renderer.ax.texts)) == counts
    assert renderer.map_image.get_array()[0, 2] == pytest.approx((127.5 - 100) / 255)
    assert renderer.bodies[channels.SLAM_POSE].get_center() == pytest.approx((0.2, 0.0))
    assert len(renderer.particle_line.get_xdata()) == 50
    assert renderer.path_line.get_xdata()[-1] == 3.0
    assert np.nanmax(renderer.ray_line.get_xdata()) == pytest.approx(0.2 + 3.0, abs=1e-5)


def test_fast_frames_blit_the_same_picture_as_a_full_draw(rig):
    rig.sim.publish(channels.SLAM_MAP, grid_to_msg(world_grid(), 0))
    rig.sim.publish(channels.SLAM_POSE, pose_to_msg(Pose(-0.5, 0.0, 0.0)))
    rig.sim.run_for(0.01)
    rig.frame()  # full draw: captures the background
    rig.sim.publish(channels.SLAM_POSE, pose_to_msg(Pose(0.5, 0.5, 1.0)))
    rig.sim.publish(channels.LIDAR, scan_to_msg(full_scan(range_m=0.6)))
    rig.sim.publish(channels.CONTROLLER_PATH, path_to_msg([Pose(0.5, 0.5, 0), Pose(0.5, -1.0, 0)], 0))
    rig.sim.run_for(1.0)
    rig.viewer.update(rig.sim.now_us())
    rig.viewer.draw()  # fast path: background restored, moving artists and status repainted
    fast = np.asarray(rig.canvas.buffer_rgba()).copy()
    rig.canvas.draw()
    full = np.asarray(rig.canvas.buffer_rgba())
    assert np.array_equal(fast, full)
    px, py = rig.pixel_of(-0.5, 0.07)  # inside the circle where the robot was (off its trail): background again
    assert np.allclose(fast[fast.shape[0] - 1 - int(py), int(px), :3], 255, atol=2)


def test_particles_with_nan_are_dropped_and_counted(rig):
    poses = np.array([[0.0, 0.0, 0.0], [np.nan, 1.0, 0.0], [1.0, 1.0, np.inf]])
    rig.sim.publish(channels.SLAM_PARTICLES, particles_to_msg(poses, np.ones(3), 0))
    rig.sim.run_for(0.01)
    assert rig.state.particles.tolist() == [[0.0, 0.0, 0.0]] and rig.node.nonfinite_particles == 2


# --- keys and clicks ---

def test_layer_keys_toggle_visibility(rig):
    rig.sim.publish(channels.SLAM_MAP, grid_to_msg(world_grid(), 0))
    rig.sim.publish(channels.SLAM_POSE, pose_to_msg(Pose(0, 0, 0)))
    rig.sim.publish(channels.LIDAR, scan_to_msg(full_scan()))
    rig.sim.run_for(0.01)
    renderer = rig.viewer.renderer
    rig.frame()
    assert renderer.ray_line.get_visible() and renderer.map_image.get_visible()
    assert not renderer.help_text.get_visible()
    for key in ("l", "m", "1", "?"):
        rig.key(key)
    rig.frame()
    assert not renderer.ray_line.get_visible() and not renderer.hit_line.get_visible()
    assert not renderer.map_image.get_visible()
    assert not renderer.bodies[channels.SLAM_POSE].get_visible()
    assert renderer.help_text.get_visible() and "plan a path" in renderer.help_text.get_text()
    rig.key("l")
    rig.frame()
    assert renderer.ray_line.get_visible()
    assert rig.viewer.handle_key("F13") is None


def test_teleop_keys_send_stepped_commands_repeated_until_space_stops(rig):
    for key in ("w", "w", "up", "a"):
        rig.key(key)
    sent = [(round(c.trans_v, 4), round(c.angular_v, 4)) for c in rig.commands]
    assert sent == [(0.1, 0.0), (0.2, 0.0), (0.3, 0.0), (0.3, 0.5)]  # each key sends at once
    rig.commands.clear()
    rig.sim.run_for(1.0)
    assert 19 <= len(rig.commands) <= 21  # held at 20 Hz for the firmware's watchdog
    assert all((round(c.trans_v, 4), round(c.angular_v, 4)) == (0.3, 0.5) for c in rig.commands)
    rig.key(" ")
    assert (rig.commands[-1].trans_v, rig.commands[-1].angular_v) == (0.0, 0.0)
    rig.commands.clear()
    rig.sim.run_for(1.0)
    assert rig.commands == []  # stopped: the motion controller has the motors again


def test_teleop_is_limited_and_steps_back_to_exactly_zero(rig):
    for _ in range(20):
        rig.key("s")
    for _ in range(20):
        rig.key("right")
    last = rig.commands[-1]
    assert last.trans_v == pytest.approx(-0.8) and last.angular_v == pytest.approx(-math.pi, rel=1e-6)
    rig.key(" ")
    rig.key("d")
    rig.key("a")
    assert (rig.commands[-1].trans_v, rig.commands[-1].angular_v) == (0.0, 0.0)
    rig.commands.clear()
    rig.sim.run_for(0.5)
    assert rig.commands == []


def test_closing_the_viewer_while_driving_stops_the_robot(rig):
    rig.key("w")
    rig.node.stop()  # what the runner does when the window closes
    rig.sim.run_for(0.001)
    assert (rig.commands[-1].trans_v, rig.commands[-1].angular_v) == (0.0, 0.0)


def test_click_on_the_map_requests_a_path_there(rig):
    rig.sim.publish(channels.SLAM_MAP, grid_to_msg(world_grid(), 0))
    rig.sim.publish(channels.SLAM_POSE, pose_to_msg(Pose(0.0, 0.0, 0.0)))
    rig.sim.run_for(0.01)
    rig.frame()
    px, py = rig.pixel_of(1.0, 1.0)
    rig.canvas.callbacks.process("button_press_event",
                                 MouseEvent("button_press_event", rig.canvas, px, py, button=1))
    rig.sim.run_for(0.01)
    assert len(rig.goals) == 1
    goal = goal_from_msg(rig.goals[0])
    pixel_m = 4.0 / rig.viewer.renderer.ax.bbox.width
    assert goal.x == pytest.approx(1.0, abs=2 * pixel_m) and goal.y == pytest.approx(1.0, abs=2 * pixel_m)
    assert goal.theta == pytest.approx(math.pi / 4, abs=0.02)  # facing away from the robot
    rig.frame()
    assert rig.viewer.renderer.goal_marker.get_visible()
    outside = rig.figure.bbox.height - 2  # the status area, not the map
    rig.canvas.callbacks.process("button_press_event",
                                 MouseEvent("button_press_event", rig.canvas, 5, outside, button=1))
    rig.canvas.callbacks.process("button_press_event",
                                 MouseEvent("button_press_event", rig.canvas, px, py, button=3))
    rig.sim.run_for(0.01)
    assert len(rig.goals) == 1


def test_save_key_writes_the_map_png_and_ros_pair(rig, tmp_path):
    rig.key("ctrl+s")
    assert list(tmp_path.iterdir()) == []  # no map yet: nothing to save
    rig.sim.publish(channels.SLAM_MAP, grid_to_msg(world_grid(), 0))
    rig.sim.run_for(0.01)
    rig.key("ctrl+s")
    saved = sorted(tmp_path.iterdir())
    assert [p.suffix for p in saved] == [".map", ".pgm", ".png", ".yaml"]
    assert read_map(saved[0]) == world_grid()
    assert load_map(saved[3]) == world_grid()  # every cell fully occupied, free or unknown
    image = matplotlib.image.imread(saved[2])
    assert image.shape[:2] == (120, 160)


def test_save_key_on_an_empty_map_says_why_and_goes_on(rig, tmp_path, caplog):
    rig.sim.publish(channels.SLAM_MAP, grid_to_msg(OccupancyGrid(np.zeros((0, 0), np.int8), 0.0, 0.0, 0.05), 0))
    rig.sim.run_for(0.01)
    assert rig.viewer.save_map() is None
    assert "cannot save the map" in caplog.text and "an empty map" in caplog.text
    assert list(tmp_path.iterdir()) == []


def test_every_key_is_documented():
    from conftest import REPO
    from botgui.viewer import KEY_ACTIONS

    doc = (REPO / "docs" / "BOTGUI.md").read_text()
    for key in KEY_ACTIONS:
        spelled = {" ": "| space |", "up": "up arrow", "down": "down arrow", "left": "left arrow",
                   "right": "right arrow"}.get(key, f"`{key}`")
        assert spelled in doc, key
