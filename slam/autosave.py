"""SLAM state on disk (the map and the latest pose with its odometry), so a restarted SLAM resumes from it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mbot.errors import UserError
from mbot.geometry import Pose, compose, relative_pose
from mbot.grid import OccupancyGrid
from mbot.maps.mapfile import read_map, write_map

_HEADER = "# mbot slam state: utime x y theta (map frame), then the odometry pose then: utime x y theta\n"


@dataclass(frozen=True)
class SavedState:
    grid: OccupancyGrid
    pose: Pose          # map frame
    odometry: Pose      # the odometry pose at the same time

    def resume_candidates(self, odometry: Pose) -> list[Pose]:
        """Where the robot may be now, given the odometry now: the saved pose moved by the odometry since
        (unless the odometry is older than the save: another run), and the saved pose itself (the firmware
        restarted or reset its odometry since). The first scan judges between them."""
        saved = Pose(self.pose.x, self.pose.y, self.pose.theta, odometry.utime)
        if odometry.utime < self.odometry.utime:
            return [saved]
        return [compose(self.pose, relative_pose(self.odometry, odometry), odometry.utime), saved]


def paths(prefix: str | Path) -> tuple[Path, Path]:
    """The map file and pose file of a state saved under `prefix`."""
    prefix = Path(prefix)
    return prefix.with_name(prefix.name + ".map"), prefix.with_name(prefix.name + ".pose")


def save(prefix: str | Path, grid: OccupancyGrid, pose: Pose, odometry: Pose) -> None:
    """Write the state atomically (each file replaced whole, so a kill mid-write leaves the previous one)."""
    map_path, pose_path = paths(prefix)
    write_map(grid, map_path)
    tmp = pose_path.with_name(pose_path.name + ".tmp")
    tmp.write_text(_HEADER + " ".join(f"{p.utime} {p.x!r} {p.y!r} {p.theta!r}" for p in (pose, odometry)) + "\n")
    tmp.replace(pose_path)


def load(prefix: str | Path) -> SavedState:
    """Read a state written by `save`; a missing or damaged file is a UserError naming it."""
    map_path, pose_path = paths(prefix)
    grid = read_map(map_path)
    try:
        lines = [ln for ln in pose_path.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    except (OSError, UnicodeDecodeError) as err:
        raise UserError(f"{pose_path}: cannot read SLAM pose file: {err}") from None
    fields = lines[0].split() if lines else []
    try:
        if len(fields) != 8:
            raise ValueError
        pose, odometry = (Pose(float(x), float(y), float(theta), int(utime))
                          for utime, x, y, theta in (fields[:4], fields[4:]))
    except ValueError:
        raise UserError(f"{pose_path}: expected one line 'utime x y theta utime x y theta'") from None
    if not (pose.is_finite() and odometry.is_finite()):
        raise UserError(f"{pose_path}: pose is not finite")
    return SavedState(grid, pose, odometry)
