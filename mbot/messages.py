"""Conversion between LCM messages and the stack's plain data types: the one place that knows both."""

from __future__ import annotations

import struct
from collections.abc import Sequence

import numpy as np

from lcmtypes import (exploration_status_t, lidar_t, mbot_encoder_t, mbot_imu_t, mbot_motor_command_t,
                      occupancy_grid_t, odometry_t, particle_t, particles_t, planner_goal_t, pose_xyt_t,
                      robot_path_t, slam_status_t, timestamp_t)
from mbot.geometry import MAX_ANGLE_RAD, MAX_POSITION_M, Pose
from mbot.robot.board import BoardReading
from mbot.grid import MAX_METERS_PER_CELL, MIN_METERS_PER_CELL, OccupancyGrid
from mbot.scan import MAX_UTIME_US, LidarScan
from mbot.slam_status import GLOBAL, MAPPING, TRACKING, SlamStatus


class MessageError(ValueError):
    """A decoded message whose content cannot be used (inconsistent sizes, impossible values)."""


def checked_utime(utime: int, what: str) -> int:
    """`utime` when it can be a clock reading (0 < utime < MAX_UTIME_US), else MessageError naming `what`."""
    utime = int(utime)
    if not 0 < utime < MAX_UTIME_US:
        raise MessageError(f"{what} utime {utime} is not a clock reading")
    return utime


def pose_from_msg(msg: pose_xyt_t | odometry_t) -> Pose:
    """The pose a message carries; MessageError when it lies beyond MAX_POSITION_M or MAX_ANGLE_RAD (a NaN
    passes: callers that take non-finite poses check them themselves)."""
    x, y, theta = float(msg.x), float(msg.y), float(msg.theta)
    if abs(x) > MAX_POSITION_M or abs(y) > MAX_POSITION_M or abs(theta) > MAX_ANGLE_RAD:
        raise MessageError(f"{type(msg).__name__} pose ({x:.3g}, {y:.3g}, {theta:.3g}) lies beyond "
                           f"{MAX_POSITION_M:g} m or {MAX_ANGLE_RAD:g} rad")
    return Pose(x, y, theta, int(msg.utime))


def pose_to_msg(pose: Pose, msg_type: type = pose_xyt_t, utime: int | None = None):
    """A `pose_xyt_t` (or `odometry_t`, same layout) from a pose; `utime` overrides the pose's own."""
    msg = msg_type()
    msg.utime = int(pose.utime if utime is None else utime)
    msg.x, msg.y, msg.theta = float(pose.x), float(pose.y), float(pose.theta)
    return msg


def scan_from_msg(msg: lidar_t) -> LidarScan:
    """Arrays of one scan; raises MessageError when `num_ranges` disagrees with the arrays."""
    n = int(msg.num_ranges)
    if n < 0 or any(len(a) != n for a in (msg.ranges, msg.thetas, msg.times, msg.intensities)):
        raise MessageError(f"lidar_t num_ranges={n} disagrees with its arrays "
                           f"({len(msg.ranges)}, {len(msg.thetas)}, {len(msg.times)}, {len(msg.intensities)})")
    return LidarScan(int(msg.utime), np.asarray(msg.ranges, np.float32), np.asarray(msg.thetas, np.float32),
                     np.asarray(msg.times, np.int64), np.asarray(msg.intensities, np.float32))


def scan_to_msg(scan: LidarScan) -> lidar_t:
    msg = lidar_t()
    msg.utime = int(scan.utime)
    msg.num_ranges = len(scan)
    msg.ranges = scan.ranges_m.tolist()
    msg.thetas = scan.thetas_rad.tolist()
    msg.times = scan.times_us.tolist()
    msg.intensities = scan.intensities.tolist()
    return msg


def _from_float32(value: float) -> float:
    """The shortest decimal that a float32 field stands for (0.05, not 0.05000000074505806), so that a grid
    received over LCM writes the same .map header as the grid that was sent."""
    return float(str(np.float32(value)))


class GridMessage(occupancy_grid_t):
    """occupancy_grid_t whose cells are an int8 numpy array: encoded and decoded as one block of bytes instead
    of one Python int per cell (a 1500 m2 map has 600 000 cells). The bytes on the wire are the same, so
    either class decodes what the other encodes. Subscribe to maps with this class."""

    _HEADER = struct.Struct(">qfffiii")   # utime, origin_x, origin_y, meters_per_cell, width, height, num_cells

    def _encode_one(self, buf) -> None:
        buf.write(self._HEADER.pack(self.utime, self.origin_x, self.origin_y, self.meters_per_cell, self.width,
                                    self.height, self.num_cells))
        cells = np.asarray(self.cells[:self.num_cells], np.int8)
        if cells.size != self.num_cells:
            raise struct.error(f"num_cells={self.num_cells} but {cells.size} cells")
        buf.write(cells.tobytes())

    @staticmethod
    def decode(data: bytes) -> GridMessage:
        view = memoryview(data)
        if bytes(view[:8]) != occupancy_grid_t._get_packed_fingerprint():
            raise ValueError("Decode error")
        msg = GridMessage()
        head = GridMessage._HEADER
        if len(view) < 8 + head.size:
            raise struct.error(f"{len(view)} bytes are too few for an occupancy_grid_t")
        (msg.utime, msg.origin_x, msg.origin_y, msg.meters_per_cell, msg.width, msg.height,
         msg.num_cells) = head.unpack_from(view, 8)
        start = 8 + head.size
        if not 0 <= msg.num_cells <= len(view) - start:
            raise struct.error(f"num_cells={msg.num_cells} but {len(view) - start} bytes of cells")
        msg.cells = np.frombuffer(view, np.int8, msg.num_cells, start)
        return msg


def grid_from_msg(msg: occupancy_grid_t) -> OccupancyGrid:
    """The grid a message carries; raises MessageError on inconsistent sizes."""
    w, h, n = int(msg.width), int(msg.height), int(msg.num_cells)
    if w < 0 or h < 0 or n != w * h or len(msg.cells) != n:
        raise MessageError(f"occupancy_grid_t {w} x {h} disagrees with num_cells={n} ({len(msg.cells)} cells)")
    if not (abs(msg.origin_x) <= MAX_POSITION_M and abs(msg.origin_y) <= MAX_POSITION_M):
        raise MessageError(f"occupancy_grid_t origin ({msg.origin_x:.3g}, {msg.origin_y:.3g}) lies beyond "
                           f"{MAX_POSITION_M:g} m")
    if not MIN_METERS_PER_CELL <= msg.meters_per_cell <= MAX_METERS_PER_CELL:
        raise MessageError(f"occupancy_grid_t meters_per_cell={msg.meters_per_cell:.3g} is not a positive cell size "
                           f"of {MIN_METERS_PER_CELL:g} to {MAX_METERS_PER_CELL:g} m")
    cells = np.array(msg.cells, dtype=np.int8).reshape(h, w)  # a copy: the grid owns its cells
    try:
        return OccupancyGrid(cells, _from_float32(msg.origin_x), _from_float32(msg.origin_y),
                             _from_float32(msg.meters_per_cell))
    except ValueError as err:
        raise MessageError(f"occupancy_grid_t: {err}") from None


def grid_to_msg(grid: OccupancyGrid, utime: int) -> GridMessage:
    msg = GridMessage()
    msg.utime = int(utime)
    msg.origin_x, msg.origin_y = float(grid.origin_x_m), float(grid.origin_y_m)
    msg.meters_per_cell = float(grid.meters_per_cell)
    msg.width, msg.height = grid.width, grid.height
    msg.num_cells = grid.width * grid.height
    msg.cells = grid.cells.ravel().copy()
    return msg


class Encoded:
    """A message already encoded to bytes, publishable like any LCM message (`publish` calls `encode()`)."""

    def __init__(self, data: bytes) -> None:
        self.data = data

    def encode(self) -> bytes:
        return self.data


def path_from_msg(msg: robot_path_t) -> list[Pose]:
    if int(msg.path_length) != len(msg.path):
        raise MessageError(f"robot_path_t path_length={msg.path_length} disagrees with {len(msg.path)} poses")
    return [pose_from_msg(p) for p in msg.path]


def path_to_msg(poses: Sequence[Pose], utime: int) -> robot_path_t:
    msg = robot_path_t()
    msg.utime = int(utime)
    msg.path = [pose_to_msg(p) for p in poses]
    msg.path_length = len(msg.path)
    return msg


def goal_from_msg(msg: planner_goal_t) -> Pose:
    """The goal pose a planner_goal_t asks for, stamped with the message's utime."""
    return Pose(float(msg.goal.x), float(msg.goal.y), float(msg.goal.theta), int(msg.utime))


def goal_to_msg(goal: Pose, utime: int) -> planner_goal_t:
    msg = planner_goal_t()
    msg.utime = int(utime)
    msg.goal = pose_to_msg(goal, utime=utime)
    return msg


def particles_to_msg(poses: np.ndarray, weights: np.ndarray, utime: int,
                     parent_poses: np.ndarray | None = None) -> particles_t:
    """`poses` and `parent_poses` are (n, 3) arrays of x, y, theta; `weights` is (n,)."""
    parents = poses if parent_poses is None else parent_poses
    msg = particles_t()
    msg.utime = int(utime)
    msg.particles = []
    for (x, y, t), (px, py, pt), w in zip(poses.tolist(), parents.tolist(), weights.tolist()):
        p = particle_t()
        p.pose.utime = p.parent_pose.utime = int(utime)
        p.pose.x, p.pose.y, p.pose.theta = x, y, t
        p.parent_pose.x, p.parent_pose.y, p.parent_pose.theta = px, py, pt
        p.weight = w
        msg.particles.append(p)
    msg.num_particles = len(msg.particles)
    return msg


# particle_t on the wire: pose_xyt_t pose, pose_xyt_t parent_pose, double weight (nested: no fingerprints)
_PARTICLE_WIRE = np.dtype([("utime", ">i8"), ("x", ">f4"), ("y", ">f4"), ("theta", ">f4"),
                           ("parent_utime", ">i8"), ("parent_x", ">f4"), ("parent_y", ">f4"),
                           ("parent_theta", ">f4"), ("weight", ">f8")])


def particles_encoded(poses: np.ndarray, weights: np.ndarray, utime: int,
                      parent_poses: np.ndarray | None = None) -> Encoded:
    """The bytes of `particles_to_msg(...).encode()`, built with numpy: thousands of particles in microseconds."""
    parents = poses if parent_poses is None else parent_poses
    n = int(poses.shape[0])
    records = np.empty(n, _PARTICLE_WIRE)
    records["utime"] = records["parent_utime"] = int(utime)
    records["x"], records["y"], records["theta"] = poses[:, 0], poses[:, 1], poses[:, 2]
    records["parent_x"], records["parent_y"], records["parent_theta"] = parents[:, 0], parents[:, 1], parents[:, 2]
    records["weight"] = weights
    return Encoded(particles_t._get_packed_fingerprint() + struct.pack(">qi", int(utime), n) + records.tobytes())


def particles_from_msg(msg: particles_t) -> tuple[np.ndarray, np.ndarray]:
    """(poses (n, 3), weights (n,)) of a particles message."""
    if int(msg.num_particles) != len(msg.particles):
        raise MessageError(f"particles_t num_particles={msg.num_particles} disagrees with {len(msg.particles)}")
    poses = np.array([(p.pose.x, p.pose.y, p.pose.theta) for p in msg.particles], np.float64).reshape(-1, 3)
    weights = np.array([p.weight for p in msg.particles], np.float64)
    return poses, weights


_SLAM_MODES = {MAPPING: slam_status_t.MODE_MAPPING, TRACKING: slam_status_t.MODE_TRACKING,
               GLOBAL: slam_status_t.MODE_GLOBAL}
_SLAM_MODE_NAMES = {code: name for name, code in _SLAM_MODES.items()}


def slam_status_to_msg(status: SlamStatus) -> slam_status_t:
    msg = slam_status_t()
    msg.utime = int(status.utime)
    msg.mode = _SLAM_MODES[status.mode]
    msg.localized = bool(status.localized)
    msg.position_spread_m, msg.heading_spread_rad = float(status.position_spread_m), float(status.heading_spread_rad)
    msg.num_particles = int(status.num_particles)
    msg.fit_short, msg.fit_long = float(status.fit_short), float(status.fit_long)
    msg.recoveries = int(status.recoveries)
    msg.scans_processed, msg.scans_dropped = int(status.scans_processed), int(status.scans_dropped)
    msg.main_drop_reason, msg.loop_closures = str(status.main_drop_reason), int(status.loop_closures)
    return msg


def slam_status_from_msg(msg: slam_status_t) -> SlamStatus:
    """The status a message carries; raises MessageError on an unknown mode."""
    mode = _SLAM_MODE_NAMES.get(int(msg.mode))
    if mode is None:
        raise MessageError(f"slam_status_t mode {msg.mode} is none of {sorted(_SLAM_MODE_NAMES)}")
    return SlamStatus(int(msg.utime), mode, bool(msg.localized), float(msg.position_spread_m),
                      float(msg.heading_spread_rad), int(msg.num_particles), float(msg.fit_short),
                      float(msg.fit_long), int(msg.recoveries), int(msg.scans_processed), int(msg.scans_dropped),
                      str(msg.main_drop_reason), int(msg.loop_closures))


def motor_command_to_msg(v_mps: float, w_radps: float, utime: int) -> mbot_motor_command_t:
    msg = mbot_motor_command_t()
    msg.utime = int(utime)
    msg.trans_v, msg.angular_v = float(v_mps), float(w_radps)
    return msg


def motor_command_from_msg(msg: mbot_motor_command_t) -> tuple[float, float]:
    """(forward m/s, turn rad/s) of a motor command."""
    return float(msg.trans_v), float(msg.angular_v)


_INT16_MAX = 32767


def encoders_to_msg(utime: int, left_ticks: int, right_ticks: int, left_delta: int,
                    right_delta: int) -> mbot_encoder_t:
    """Cumulative ticks and this step's deltas (clamped to int16, the type's range)."""
    msg = mbot_encoder_t()
    msg.utime = int(utime)
    msg.leftticks, msg.rightticks = int(left_ticks), int(right_ticks)
    msg.left_delta = max(-_INT16_MAX, min(_INT16_MAX, int(left_delta)))
    msg.right_delta = max(-_INT16_MAX, min(_INT16_MAX, int(right_delta)))
    return msg


def imu_to_msg(reading: BoardReading, utime: int) -> mbot_imu_t:
    """The IMU part of a board reading, stamped `utime` (the reading's time on the Pi's clock)."""
    return imu_values_to_msg(utime, reading.gyro_radps, reading.accel_mps2, reading.mag, reading.tb_angles_rad,
                             reading.temp_c)


def timestamp_to_msg(utime: int) -> timestamp_t:
    msg = timestamp_t()
    msg.utime = int(utime)
    return msg


def exploration_status_to_msg(state: int, status: int, utime: int, team_number: int = 0) -> exploration_status_t:
    """An exploration status: `state` and `status` are exploration_status_t's STATE_ and STATUS_ values."""
    msg = exploration_status_t()
    msg.utime = int(utime)
    msg.team_number = int(team_number)
    msg.state, msg.status = int(state), int(status)
    return msg


def _constant_names(prefix: str) -> dict[int, str]:
    return {value: name[len(prefix):] for name, value in vars(exploration_status_t).items()
            if name.startswith(prefix) and isinstance(value, int)}


_EXPLORATION_STATES = _constant_names("STATE_")
_EXPLORATION_STATUSES = _constant_names("STATUS_")


def exploration_status_names(msg: exploration_status_t) -> tuple[str, str]:
    """(state, status) names of an exploration status, e.g. ('EXPLORING_MAP', 'IN_PROGRESS')."""
    return (_EXPLORATION_STATES.get(int(msg.state), f"STATE_{msg.state}"),
            _EXPLORATION_STATUSES.get(int(msg.status), f"STATUS_{msg.status}"))


def imu_values_to_msg(utime: int, gyro_radps: Sequence[float], accel_mps2: Sequence[float], mag: Sequence[float],
                      tb_angles_rad: Sequence[float], temp_c: float) -> mbot_imu_t:
    """An IMU message from its values (three each of gyro rad/s, accel m/s^2, magnetometer and Tait-Bryan
    angles in rad, index 2 the heading; temperature in deg C)."""
    msg = mbot_imu_t()
    msg.utime = int(utime)
    msg.gyro = [float(v) for v in gyro_radps]
    msg.accel = [float(v) for v in accel_mps2]
    msg.mag = [float(v) for v in mag]
    msg.tb_angles = [float(v) for v in tb_angles_rad]
    msg.temp = float(temp_c)
    return msg
