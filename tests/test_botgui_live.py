"""`mbot botgui` as an OS process on real LCM: a headless snapshot of what a publisher sends, and its errors."""

from __future__ import annotations

import os
import subprocess
import sys

import matplotlib.image
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from conftest import subprocess_env
from botgui.node import ViewerNode
from botgui.render import RenderParams
from botgui.state import ViewerState
from botgui.viewer import Viewer
from mbot import channels
from mbot.geometry import Pose
from mbot.messages import grid_to_msg, path_to_msg, pose_to_msg
from mbot.testkit.livebus import Listener
from test_botgui import world_grid

ROBOT = Pose(0.0, 0.5, 0.0)


def _botgui(*args, env=None):
    return subprocess.Popen([sys.executable, "-m", "mbot.cli", "botgui", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env or subprocess_env())


def _expected_transform():
    """Where the viewer draws world points, from an in-process viewer laid out with the same map."""
    state = ViewerState()
    state.set_map(world_grid())
    params = RenderParams()
    figure = Figure(figsize=params.figure_size_in, dpi=params.dpi)
    FigureCanvasAgg(figure)
    viewer = Viewer(figure, ViewerNode(state), ".", params)
    viewer.renderer.update(0)
    figure.canvas.draw()
    return viewer.renderer.ax.transData


def test_snapshot_renders_what_arrives_on_lcm(lcm_url, tmp_path):
    out = tmp_path / "shot.png"
    proc = _botgui("--snapshot", str(out), "--lcm-url", lcm_url, "--timeout", "60")
    listener = Listener(lcm_url)
    grid_msg = grid_to_msg(world_grid(), 0)

    cycles = []

    def publish():
        # the snapshot is taken at the first map: send the map only every fifth round, so whenever the
        # viewer starts listening, a pose and a path reach it before its first map does
        listener.publish(channels.SLAM_POSE, pose_to_msg(ROBOT))
        listener.publish(channels.CONTROLLER_PATH, path_to_msg([Pose(0.0, -0.5, 0), Pose(1.0, -0.5, 0)], 0))
        if len(cycles) % 5 == 4:
            listener.publish(channels.SLAM_MAP, grid_msg)
        cycles.append(1)

    try:
        listener.spin_until(lambda: proc.poll() is not None, 60, action=lambda: (publish(), listener.spin(0.1)))
        _, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    image = matplotlib.image.imread(out)
    transform = _expected_transform()

    def rgb(x_m, y_m):
        px, py = transform.transform((x_m, y_m))
        return np.round(image[image.shape[0] - 1 - int(py), int(px), :3] * 255)

    assert np.allclose(rgb(-1.5, -1.0), 128, atol=2) and np.allclose(rgb(-0.5, 1.0), 255, atol=2)
    assert np.allclose(rgb(1.25, 0.0), 0, atol=2)
    r, g, b = rgb(ROBOT.x + 0.08, ROBOT.y)  # SLAM heading line
    assert r > 180 and g < 90 and b < 90
    r, g, b = rgb(0.5, -0.5)  # the path
    assert r > 200 and g < 80 and b > 200


def test_snapshot_without_messages_still_writes_a_frame_and_says_so(lcm_url, tmp_path):
    out = tmp_path / "empty.png"
    proc = _botgui("--snapshot", str(out), "--lcm-url", lcm_url, "--duration", "0.3")
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "no map arrived" in err
    assert matplotlib.image.imread(out).shape[:2] == (850, 800)


@pytest.mark.parametrize("display", [{}, {"DISPLAY": ":4242", "MPLBACKEND": "TkAgg"}],
                         ids=["no DISPLAY", "a DISPLAY nobody serves"])
def test_window_without_a_display_is_one_line_and_status_2(lcm_url, display):
    env = subprocess_env()
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "MPLBACKEND"):
        env.pop(name, None)
    proc = _botgui("--lcm-url", lcm_url, env={**env, **display})
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert err.strip().count("\n") == 0 and "--snapshot" in err


def test_unwritable_snapshot_is_one_line_and_status_2(lcm_url, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    proc = _botgui("--snapshot", str(blocker / "x.png"), "--lcm-url", lcm_url, "--duration", "0.1")
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    lines = [line for line in err.splitlines() if "WARNING" not in line]
    assert len(lines) == 1 and "cannot write" in lines[0]


def test_bad_arguments_are_refused(lcm_url):
    proc = _botgui("--snapshot", "x.png", "--duration", "-1")
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and "--duration" in err and os.linesep not in err.strip()


def test_gui_ticks_pump_real_lcm_and_repeat_teleop_until_stopped(lcm_url):
    """What the window's timer does, on an Agg figure: messages in, frames drawn, teleop out on LCM."""
    from lcmtypes import mbot_motor_command_t
    from mbot.runtime import LiveRunner
    from botgui.cli import frame_ticker

    node = ViewerNode(ViewerState())
    params = RenderParams()
    figure = Figure(figsize=params.figure_size_in, dpi=params.dpi)
    FigureCanvasAgg(figure)
    viewer = Viewer(figure, node, ".", params)
    runner = LiveRunner([node], lcm_url)
    tick = frame_ticker(runner, viewer, fps=50)
    listener = Listener(lcm_url, "MBOT_MOTOR_COMMAND")
    runner.open()
    try:
        listener.publish(channels.SLAM_POSE, pose_to_msg(ROBOT))
        assert listener.spin_until(lambda: channels.SLAM_POSE in node.state.poses, 10, action=tick)
        assert viewer.renderer.bodies[channels.SLAM_POSE].get_center() == (ROBOT.x, ROBOT.y)
        viewer.handle_key("w")
        commands = lambda: [mbot_motor_command_t.decode(d) for d in listener.on("MBOT_MOTOR_COMMAND")]  # noqa: E731
        assert listener.spin_until(lambda: len(commands()) >= 5, 10, action=tick)  # sent, then repeated
        assert all(abs(c.trans_v - 0.1) < 1e-6 and c.angular_v == 0 for c in commands())
        viewer.handle_key(" ")
        assert listener.spin_until(lambda: commands()[-1].trans_v == 0.0, 10, action=tick)
        count = len(commands())
        for _ in range(20):
            tick()
            listener.spin(0.01)
        assert len(commands()) == count  # stopped: nothing more
    finally:
        runner.close()


def test_a_real_window_on_a_virtual_display_teleoperates_from_the_keyboard(lcm_url):
    """The window itself (TkAgg on Xvfb), keys typed by xdotool: skipped where either tool is absent."""
    import shutil

    from lcmtypes import mbot_motor_command_t

    xvfb, xdotool = shutil.which("Xvfb"), shutil.which("xdotool")
    if xvfb is None or xdotool is None:
        pytest.skip("needs Xvfb and xdotool (Debian packages xvfb, xdotool)")
    # -displayfd: Xvfb picks a free display and writes its number once it accepts connections
    ready_r, ready_w = os.pipe()
    server = subprocess.Popen([xvfb, "-displayfd", str(ready_w), "-screen", "0", "1280x1024x24"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, pass_fds=(ready_w,))
    os.close(ready_w)
    with os.fdopen(ready_r) as ready:
        number = ready.readline().strip()
    assert number.isdecimal(), f"Xvfb did not start (exit status {server.wait()})"
    display = f":{number}"
    env = subprocess_env(DISPLAY=display, MPLBACKEND="TkAgg")
    proc = _botgui("--lcm-url", lcm_url, env=env)
    listener = Listener(lcm_url, channels.MBOT_MOTOR_COMMAND)
    try:
        def window() -> str | None:
            found = subprocess.run([xdotool, "search", "--name", "BotGUI"], capture_output=True, text=True,
                                   env=env).stdout.split()
            return found[0] if found else None

        assert listener.spin_until(lambda: window() is not None or proc.poll() is not None, 120)
        assert proc.poll() is None, proc.communicate()[1]
        win = window()

        def commands():
            return [mbot_motor_command_t.decode(d) for d in listener.on(channels.MBOT_MOTOR_COMMAND)]

        def key(name):
            subprocess.run([xdotool, "key", "--window", win, name], env=env, check=True)

        assert listener.spin_until(lambda: any(c.trans_v > 0 for c in commands()), 20, action=lambda: key("w"))
        assert listener.spin_until(lambda: commands()[-1].trans_v == 0 and commands()[-1].angular_v == 0, 20,
                                   action=lambda: key("space"))
        proc.terminate()
        _, err = proc.communicate(timeout=20)
        assert proc.returncode == 0 and "Traceback" not in err, err
    finally:
        if proc.poll() is None:
            proc.kill()
        server.terminate()
        server.wait()
