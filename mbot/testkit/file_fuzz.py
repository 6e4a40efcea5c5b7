"""Every file reader of the stack fed damaged copies of a sound file (`fuzzing.file_variants`): each variant is
read back as something sound or refused with a one-line UserError naming the file; nothing else escapes."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import lcm
import numpy as np

from mbot.errors import UserError
from mbot.robot.firmware.calibration import OdometryCalibration, RobotCalibration
from mbot.geometry import Pose
from mbot.grid import MAX_METERS_PER_CELL, MIN_METERS_PER_CELL, OccupancyGrid
from mbot.maps.mapfile import read_map, write_map
from mbot.maps.load import load_map
from mbot.maps.rosmap import write_ros_map
from mbot.testkit.fuzzing import file_variants
from planner.astar_test import read_poses
from slam import autosave

Counts = dict[str, int]


def small_grid() -> OccupancyGrid:
    cells = np.array([[-100, -100, 0, 5], [100, 0, -7, 127], [-128, 3, 3, 0]], np.int8)
    return OccupancyGrid(cells, -0.25, 1.5, 0.05)


def check_reader(path: Path, good: bytes, read: Callable[[Path], object], sound: Callable[[object], bool],
                 seed: int, variants: int) -> Counts:
    """Write each of `variants` variants of `good` to `path` and read it: `sound(result)` must hold, or a
    one-line UserError naming the file must be raised. Returns how many variants were read and refused."""
    counts = {"variants": 0, "refused": 0}
    for data in file_variants(good, seed, variants):
        path.write_bytes(data)
        counts["variants"] += 1
        try:
            result = read(path)
        except UserError as err:
            counts["refused"] += 1
            message = str(err)
            assert "\n" not in message and str(path.with_suffix("")) in message, message
            continue
        assert sound(result), (data, result)
    return counts


def map_files(folder: Path, variants: int) -> list[Counts]:
    """Our .map files."""
    good = folder / "good.map"
    write_map(small_grid(), good)

    def sound(grid):
        return (grid.cells.dtype == np.int8 and grid.cells.ndim == 2 and math.isfinite(grid.origin_x_m)
                and math.isfinite(grid.origin_y_m)
                and MIN_METERS_PER_CELL <= grid.meters_per_cell <= MAX_METERS_PER_CELL)

    return [check_reader(folder / "bad.map", good.read_bytes(), read_map, sound, 1, variants)]


def ros_map_files(folder: Path, variants: int) -> list[Counts]:
    """ROS maps: the YAML damaged beside a sound image, then the image (P5, 16-bit P5 and P2) beside a sound
    YAML, in that order."""
    good = folder / "good.yaml"
    write_ros_map(small_grid(), good)
    text = good.read_text().replace("good.pgm", "bad.pgm")
    (folder / "bad.pgm").write_bytes((folder / "good.pgm").read_bytes())

    def sound(grid):
        return grid.cells.dtype == np.int8 and grid.cells.shape[0] >= 1 and grid.meters_per_cell == 0.05

    def sound_yaml(grid):
        return grid.cells.dtype == np.int8 and MIN_METERS_PER_CELL <= grid.meters_per_cell <= MAX_METERS_PER_CELL

    out = [check_reader(folder / "bad.yaml", text.encode(), load_map, sound_yaml, 2, variants)]
    (folder / "bad.yaml").write_text(text)
    wide = b"P5\n4 3\n65535\n" + (np.arange(12) * 5000).astype(">u2").tobytes()
    plain = b"P2\n# plain\n4 3\n255\n" + b" ".join(b"%d" % v for v in range(0, 240, 20)) + b"\n"
    for seed, image in enumerate([(folder / "good.pgm").read_bytes(), wide, plain], start=3):
        out.append(check_reader(folder / "bad.pgm", image, lambda p: load_map(p.with_suffix(".yaml")), sound, seed,
                                variants))
    return out


def calibration_files(folder: Path, variants: int) -> list[Counts]:
    """The robot's calibration JSON."""
    good = RobotCalibration(odometry=OdometryCalibration(1.01, 0.99, 0.16)).to_json({"duty": [0.1, 0.2]}).encode()

    def sound(cal):
        wheels = (cal.motors.left, cal.motors.right)
        return all(w.slope_duty_per_mps > 0 and 0 <= w.intercept_duty < 1 for w in wheels)

    return [check_reader(folder / "bad.json", good, RobotCalibration.load, sound, 2, variants)]


def slam_autosave_files(folder: Path, variants: int) -> list[Counts]:
    """SLAM's autosave: the .pose damaged beside a sound .map, then the .map beside a sound .pose."""
    prefix = folder / "state"
    autosave.save(prefix, small_grid(), Pose(1.0, 2.0, 0.5, 10), Pose(0.1, 0.2, 0.3, 10))
    map_path, pose_path = autosave.paths(prefix)
    good_map, good_pose = map_path.read_bytes(), pose_path.read_bytes()

    def sound(state):
        return state.pose.is_finite() and state.odometry.is_finite() and state.grid.cells.dtype == np.int8

    poses = check_reader(pose_path, good_pose, lambda _: autosave.load(prefix), sound, 3, variants)
    pose_path.write_bytes(good_pose)
    return [poses, check_reader(map_path, good_map, lambda _: autosave.load(prefix), sound, 4, variants)]


def astar_test_poses_files(folder: Path, variants: int) -> list[Counts]:
    """The course's astar-test poses files."""
    good = b"3\n0.5 0.5 2.0 1.0 1\n-1 -1 3 3 0\n0 0 0.1 0.1 1\n"

    def sound(pairs):
        return all(p.start.is_finite() and p.goal.is_finite() for p in pairs)

    return [check_reader(folder / "bad_poses.txt", good, read_poses, sound, 5, variants)]


def write_small_log(path: Path, count: int = 40) -> list[tuple[int, str, bytes]]:
    """An LCM log of `count` short events on three channels; returns them (utime, channel, data)."""
    events = [(1_700_000_000_000_000 + k * 10_000, ("TICK", "ODOMETRY", "LIDAR")[k % 3], bytes([k]) * (k % 17 + 1))
              for k in range(count)]
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for utime, channel, data in events:
        log.write_event(utime, channel, data)
    log.close()
    return events
