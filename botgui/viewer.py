"""The viewer's controls: keys and clicks on a figure turned into layer toggles, teleop, goals and map saves."""

from __future__ import annotations

import datetime
import logging
from pathlib import Path

from matplotlib.figure import Figure

from botgui.node import ViewerNode
from botgui.render import RenderParams, Renderer
from mbot.errors import UserError
from mbot.maps.load import save_map_and_ros
from mbot.maps.image import save_png

log = logging.getLogger("mbot.botgui")

# (keys, action, what it does); an action is a teleop action, "layer:<name>", "save" or "help"
BINDINGS: tuple[tuple[tuple[str, ...], str, str], ...] = (
    (("w", "up"), "faster", "drive: one speed step forward"),
    (("s", "down"), "slower", "drive: one speed step back"),
    (("a", "left"), "left", "drive: one turn-rate step left"),
    (("d", "right"), "right", "drive: one turn-rate step right"),
    ((" ",), "stop", "drive: stop (space)"),
    (("m",), "layer:map", "show/hide the map"),
    (("f",), "layer:frontiers", "show/hide the frontiers"),
    (("l",), "layer:lidar", "show/hide the lidar rays"),
    (("p",), "layer:particles", "show/hide the particles"),
    (("c",), "layer:path", "show/hide the path and goal"),
    (("t",), "layer:trails", "show/hide the pose trails"),
    (("1",), "layer:slam", "show/hide the SLAM pose"),
    (("2",), "layer:odometry", "show/hide the odometry pose"),
    (("3",), "layer:true", "show/hide the true pose"),
    (("ctrl+s",), "save", "save the map (.map and .png)"),
    (("?",), "help", "show/hide this help"),
)
KEY_ACTIONS = {key: action for keys, action, _what in BINDINGS for key in keys}


def help_text() -> str:
    rows = [f"{' / '.join('space' if k == ' ' else k for k in keys):<10} {what}" for keys, _action, what in BINDINGS]
    return "\n".join([*rows, f"{'click':<10} plan a path to that point"])


class Viewer:
    """Couples a renderer on `figure` with the viewer node: user input in, requests and frames out."""

    def __init__(self, figure: Figure, node: ViewerNode, save_dir: str | Path = ".",
                 render_params: RenderParams = RenderParams()) -> None:
        self.figure, self.node = figure, node
        self.save_dir = Path(save_dir)
        self.renderer = Renderer(figure, node.state, render_params, help_text())

    def connect(self) -> None:
        """Listen to the figure's key presses and mouse clicks."""
        self.figure.canvas.mpl_connect("key_press_event", lambda event: self.handle_key(event.key))
        self.figure.canvas.mpl_connect("button_press_event", self._on_click)

    def handle_key(self, key: str | None) -> str | None:
        """Perform the action bound to `key` (matplotlib's key name); returns the action, None if unbound."""
        action = KEY_ACTIONS.get(key or "")
        if action is None:
            return None
        if action.startswith("layer:"):
            self.renderer.toggle(action.split(":", 1)[1])
        elif action == "help":
            self.renderer.toggle("help")
        elif action == "save":
            self.save_map()
        else:
            self.node.drive(action)
        return action

    def handle_click(self, x_m: float, y_m: float) -> None:
        """A click on the map at (x, y) metres: ask the planner for a path there."""
        goal = self.node.request_goal(x_m, y_m)
        log.info("goal requested at (%.2f, %.2f)", goal.x, goal.y)

    def save_map(self) -> list[Path] | None:
        """Write the current map as `botgui_map_<time>.map`, `.png` and the ROS `.yaml` + `.pgm` in the save
        folder; returns the files written."""
        grid = self.node.state.grid
        if grid is None:
            log.warning("no map received yet: nothing to save")
            return None
        stamp = datetime.datetime.fromtimestamp(self.node.now_us() / 1e6).strftime("%Y%m%d-%H%M%S")
        map_path = self.save_dir / f"botgui_map_{stamp}.map"
        png_path = map_path.with_suffix(".png")
        try:
            written = save_map_and_ros(grid, map_path)
            save_png(grid, png_path, pixels_per_cell=2)
        except (OSError, UserError) as err:  # UserError: an empty map has no PGM image
            log.error("cannot save the map in %s: %s", self.save_dir, err)
            return None
        written.append(png_path)
        log.info("saved the map as %s", ", ".join(str(p) for p in written))
        return written

    def update(self, now_us: int) -> None:
        """Update every artist for a new frame."""
        speed, turn = self.node.teleop.command()
        note = f"teleop {speed:+.2f} m/s {turn:+.2f} rad/s" if self.node.teleop.active else "? for keys"
        self.renderer.update(now_us, note)

    def draw(self) -> None:
        """Show the updated frame on the canvas."""
        self.renderer.draw()

    def _on_click(self, event) -> None:
        toolbar = getattr(self.figure.canvas, "toolbar", None)
        if toolbar is not None and toolbar.mode:  # zooming or panning, not asking for a goal
            return
        if event.inaxes is self.renderer.ax and event.button == 1 and event.xdata is not None:
            self.handle_click(float(event.xdata), float(event.ydata))
