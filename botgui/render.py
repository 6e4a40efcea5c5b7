"""Draw the viewer state into a matplotlib Figure: every artist is made once and then updated in place."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from botgui.blit import Blitter
from botgui.state import ViewerState
from mbot import channels
from mbot.geometry import Pose, wrap_angle
from mbot.maps.image import grey_levels
from mbot.robot.params import RobotParams
from mbot.scan import RPLIDAR_MAX_RANGE_M, LidarScan
from mbot.slam_status import SlamStatus

# Pose channel -> (layer name, legend label, colour)
POSE_SOURCES = {
    channels.SLAM_POSE: ("slam", "SLAM pose", "tab:red"),
    channels.ODOMETRY: ("odometry", "odometry", "tab:blue"),
    channels.TRUE_POSE: ("true", "true pose", "tab:green"),
}
LAYERS = ("map", "frontiers", "lidar", "particles", "path", "trails",
          *(layer for layer, _label, _colour in POSE_SOURCES.values()), "help")
STATUS_CHANNELS = (channels.SLAM_MAP, channels.SLAM_POSE, channels.ODOMETRY, channels.TRUE_POSE, channels.LIDAR,
                   channels.SLAM_PARTICLES, channels.CONTROLLER_PATH, channels.EXPLORATION_STATUS)


@dataclass(frozen=True)
class RenderParams:
    """Figure layout and drawing sizes."""

    figure_size_in: tuple[float, float] = (8.0, 8.5)
    dpi: float = 100.0
    robot_radius_m: float = RobotParams().robot_radius_m
    heading_length_radii: float = 1.6   # the heading line reaches this many radii from the centre
    empty_view_m: float = 4.0           # side of the view around the first pose while no map has come
    status_font_pt: float = 8.0
    outside_map_colour: str = "#9aa5b1"  # blue-grey, so that nothing off the map looks like free space
    status_period_s: float = 0.5        # the status line is rewritten at most this often (text is slow to draw)
    status_band: float = 0.055          # height of the status line's band at the bottom, figure fraction
    max_range_m: float = RPLIDAR_MAX_RANGE_M   # a beam reading this (a no-return) is drawn as no ray


def ray_polyline(pose: Pose, scan: LidarScan,
                 max_range_m: float = RPLIDAR_MAX_RANGE_M) -> tuple[np.ndarray, np.ndarray]:
    """x and y (m) of one polyline drawing every beam that hit something from `pose` to its end, NaN between
    beams (no-returns, read as 0 or as `max_range_m`, are not drawn).

    The world direction of beam i is pose.theta - thetas[i] (the RPLidar's angles grow clockwise).
    """
    valid = scan.returns_mask(max_range_m=max_range_m)
    ranges = scan.ranges_m[valid].astype(np.float64)
    angles = pose.theta - scan.thetas_rad[valid].astype(np.float64)
    xs = np.full(3 * ranges.size, np.nan)
    ys = np.full(3 * ranges.size, np.nan)
    xs[0::3], ys[0::3] = pose.x, pose.y
    xs[1::3] = pose.x + ranges * np.cos(angles)
    ys[1::3] = pose.y + ranges * np.sin(angles)
    return xs, ys


def status_lines(state: ViewerState, now_us: int, note: str = "") -> str:
    """The status text: exploration state, best pose, `note`; then rate and age of every channel."""
    state_text = "exploration: -" if state.exploration is None else f"{state.exploration[0]} ({state.exploration[1]})"
    pose = state.ray_pose()
    pose_text = "pose: -" if pose is None else (f"pose x={pose.x:+.2f} y={pose.y:+.2f} "
                                                 f"θ={math.degrees(wrap_angle(pose.theta)):+.0f}°")
    slam_text = _slam_text(state.slam_status)
    head = " | ".join(part for part in (state_text, slam_text, pose_text, note) if part)
    cells = []
    for channel in STATUS_CHANNELS:
        age = state.activity.age_s(channel, now_us)
        if age is None:
            cells.append(f"{channel} -")
        elif state.is_stale(channel, now_us):
            cells.append(f"{channel} STALE {age:.1f}s")
        else:
            cells.append(f"{channel} {state.activity.rate_hz(channel, now_us):.1f}Hz {age:.1f}s")
    half = (len(cells) + 1) // 2
    return "\n".join((head, "  ".join(cells[:half]), "  ".join(cells[half:])))


def _slam_text(slam: SlamStatus | None) -> str:
    """SLAM's state and what became of the scans: a stack that maps nothing shows at a glance."""
    if slam is None:
        return ""
    reason = slam.main_drop_reason.replace("_", " ")
    counts = f"{slam.scans_processed} scans used, {slam.scans_dropped} dropped" + (f" ({reason})" if reason else "")
    if slam.scans_processed == 0:
        return f"SLAM USES NO SCAN: {counts}"
    lost = "" if slam.localized else f" NOT LOCALIZED (spread {slam.position_spread_m:.2f} m)"
    return f"SLAM {slam.mode} ({slam.num_particles} particles){lost}, {counts}"


class Renderer:
    """Owns the artists of one figure and updates them from a `ViewerState`."""

    def __init__(self, figure: Figure, state: ViewerState, params: RenderParams = RenderParams(),
                 help_text: str = "") -> None:
        self.figure, self.state, self.params = figure, state, params
        self.visible = {layer: layer != "help" for layer in LAYERS}
        ax = self.ax = figure.add_axes((0.09, 0.11, 0.89, 0.84))
        ax.set_aspect("equal", adjustable="box")
        ax.set_anchor("N")  # close under the legend; spare room goes below
        ax.set_facecolor(params.outside_map_colour)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_xlim(-params.empty_view_m / 2, params.empty_view_m / 2)
        ax.set_ylim(-params.empty_view_m / 2, params.empty_view_m / 2)
        self.map_image = ax.imshow(np.full((1, 1), 0.5, np.float32), cmap="gray", vmin=0.0, vmax=1.0,
                                   origin="lower", interpolation="nearest", extent=(0, 1, 0, 1), zorder=0)
        self.map_image.set_visible(False)
        self.frontier_line, = ax.plot([], [], "s", color="tab:cyan", ms=2, mew=0, zorder=1, label="frontiers")
        self.ray_line, = ax.plot([], [], "-", color="gold", lw=0.5, alpha=0.3, zorder=2)
        self.hit_line, = ax.plot([], [], ".", color="darkorange", ms=2.5, mew=0, zorder=2.1, label="lidar")
        self.path_line, = ax.plot([], [], "-o", color="magenta", lw=1.5, ms=3, zorder=3, label="path")
        self.particle_line, = ax.plot([], [], ".", color="tab:purple", ms=2, mew=0, zorder=4, label="particles")
        self.goal_marker, = ax.plot([], [], "X", color="darkorange", ms=10, zorder=6, label="goal")
        self.trail_lines, self.bodies, self.heading_lines = {}, {}, {}
        for channel, (_layer, label, colour) in POSE_SOURCES.items():
            self.trail_lines[channel], = ax.plot([], [], "-", color=colour, lw=1, zorder=3.5)
            body = Circle((0, 0), params.robot_radius_m, facecolor=colour, edgecolor=colour, lw=1.5,
                          alpha=0.35, zorder=5)
            body.set_visible(False)
            self.bodies[channel] = ax.add_patch(body)
            self.heading_lines[channel], = ax.plot([], [], "-", color=colour, lw=2, zorder=5.5, label=label)
        # above the axes, where the map (painted over the axes) never covers it
        figure.legend(*ax.get_legend_handles_labels(), loc="upper center", ncols=8, fontsize=7, markerscale=1.5,
                      frameon=False)
        self.status_text = figure.text(0.01, 0.005, "", family="monospace", fontsize=params.status_font_pt,
                                       va="bottom")
        self.help_text = ax.text(0.02, 0.98, help_text, transform=ax.transAxes, va="top", family="monospace",
                                 fontsize=8, zorder=10, bbox={"facecolor": "white", "alpha": 0.9})
        self._drawn: dict[str, object] = {}
        self._view: tuple[float, ...] | None = None
        self._status_us: int | None = None
        self._status_note = ""
        self.blitter = Blitter(figure, ax, [self.map_image, self.frontier_line, self.help_text], self._moving(),
                               self.status_text, (0.0, 0.0, 1.0, params.status_band))

    def _moving(self) -> list:
        """The artists that change between map updates, repainted every frame."""
        return [self.ray_line, self.hit_line, self.path_line, self.particle_line, self.goal_marker,
                *self.trail_lines.values(), *self.bodies.values(), *self.heading_lines.values()]

    def artists(self) -> list:
        """Every artist the renderer updates (for tests that check they are never replaced)."""
        return [self.map_image, self.frontier_line, *self._moving(), self.status_text, self.help_text]

    def toggle(self, layer: str) -> bool:
        """Show or hide a layer; returns whether it is now visible."""
        self.visible[layer] = not self.visible[layer]
        if layer in ("map", "frontiers", "help"):  # the slow layer
            self.blitter.slow_changed()
        return self.visible[layer]

    def draw(self) -> None:
        """Put the updated artists on the canvas (only the moving parts, unless the background changed)."""
        self.blitter.draw()

    def update(self, now_us: int, note: str = "") -> None:
        """Bring every artist up to date with the state; costly layers only when their data changed."""
        s = self.state
        if self._changed("map", s.map_version) and s.grid is not None:
            grid = s.grid
            extent = (grid.origin_x_m, grid.origin_x_m + grid.width_m, grid.origin_y_m, grid.origin_y_m + grid.height_m)
            self.map_image.set_data(grey_levels(grid.cells))
            self.map_image.set_extent(extent)
            frontiers = s.frontiers()
            self.frontier_line.set_data(frontiers[:, 0], frontiers[:, 1])
            self._frame(extent)
            self.blitter.slow_changed()
        elif self._view is None and s.ray_pose() is not None:
            pose, half = s.ray_pose(), self.params.empty_view_m / 2
            self._frame((pose.x - half, pose.x + half, pose.y - half, pose.y + half))
        for channel in POSE_SOURCES:
            self._update_pose_source(channel, now_us)
        if self._changed("scan", s.scan) and s.scan is not None and s.scan_pose is not None:
            xs, ys = ray_polyline(s.scan_pose, s.scan, self.params.max_range_m)
            self.ray_line.set_data(xs, ys)
            self.hit_line.set_data(xs[1::3], ys[1::3])
        if self._changed("particles", s.particles):
            self.particle_line.set_data(s.particles[:, 0], s.particles[:, 1])
        if self._changed("path", s.path):
            self.path_line.set_data([p.x for p in s.path], [p.y for p in s.path])
        if self._changed("goal", s.goal) and s.goal is not None:
            self.goal_marker.set_data([s.goal.x], [s.goal.y])
        if self._status_due(now_us, note):
            text = status_lines(s, now_us, note)
            if text != self.status_text.get_text():
                self.status_text.set_text(text)
                self.blitter.overlay_changed()
        self._apply_visibility()

    def _status_due(self, now_us: int, note: str) -> bool:
        """Rewrite the status at most every `status_period_s`, but at once when the note (teleop) changes."""
        last = self._status_us
        if last is not None and note == self._status_note and 0 <= now_us - last < self.params.status_period_s * 1e6:
            return False
        self._status_us, self._status_note = now_us, note
        return True

    def _update_pose_source(self, channel: str, now_us: int) -> None:
        pose = self.state.poses.get(channel)
        if pose is None:
            return
        reach = self.params.robot_radius_m * self.params.heading_length_radii
        self.bodies[channel].set_center((pose.x, pose.y))
        self.heading_lines[channel].set_data([pose.x, pose.x + reach * math.cos(pose.theta)],
                                             [pose.y, pose.y + reach * math.sin(pose.theta)])
        fade = 0.3 if self.state.is_stale(channel, now_us) else 1.0
        self.heading_lines[channel].set_alpha(fade)
        self.bodies[channel].set_alpha(0.35 * fade)
        trail = self.state.trails[channel]
        if self._changed(f"trail {channel}", trail.version):
            xy = trail.xy()
            self.trail_lines[channel].set_data(xy[:, 0], xy[:, 1])

    def _apply_visibility(self) -> None:
        s, shown = self.state, self.visible
        self.map_image.set_visible(shown["map"] and s.grid is not None)
        self.frontier_line.set_visible(shown["frontiers"])
        self.ray_line.set_visible(shown["lidar"])
        self.hit_line.set_visible(shown["lidar"])
        self.particle_line.set_visible(shown["particles"])
        self.path_line.set_visible(shown["path"])
        self.goal_marker.set_visible(shown["path"] and s.goal is not None)
        for channel, (layer, _label, _colour) in POSE_SOURCES.items():
            self.trail_lines[channel].set_visible(shown[layer] and shown["trails"])
            self.bodies[channel].set_visible(shown[layer] and channel in s.poses)
            self.heading_lines[channel].set_visible(shown[layer])
        self.help_text.set_visible(shown["help"])

    def _frame(self, extent: tuple[float, ...]) -> None:
        """Fit the view to `extent` (x0, x1, y0, y1) when it differs from the last one framed."""
        if extent != self._view:
            self._view = extent
            self.ax.set_xlim(extent[0], extent[1])
            self.ax.set_ylim(extent[2], extent[3])
            self.blitter.invalidate()

    def _changed(self, key: str, value: object) -> bool:
        """Whether `value` (a version number or the data object itself) differs from what was last drawn."""
        last = self._drawn.get(key, self._drawn)  # the dict itself stands for "never drawn"
        if last is value or (isinstance(value, int) and last == value):
            return False
        self._drawn[key] = value
        return True
