"""`mbot step-test`: the step response of a wheel controller (seed Figs 6-9), on the simulated robot or a
serial board, with its plot as a PNG."""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mbot import channels
from mbot.cli import output_file
from mbot.robot.firmware.calibration import MotorCalibration, RobotCalibration
from mbot.robot.firmware.controllers import CONTROLLER_NAMES, DEFAULT_CONTROLLER, make_controller
from mbot.robot.firmware.controllers.base import wheel_speeds
from mbot.robot.firmware.node import FirmwareNode, FirmwareParams
from mbot.robot.firmware.serial_link import add_baud_argument
from mbot.robot.board import Board
from mbot.messages import motor_command_to_msg
from mbot.robot.params import RobotParams
from mbot.runtime import Node, Timer

# (seconds, forward m/s, turn rad/s) segments after a 0.5 s rest
SEQUENCES: dict[str, tuple[tuple[float, float, float], ...]] = {
    "wheel": ((2.0, 0.5, 0.0), (1.5, 0.0, 0.0)),                                     # Figs 6-7
    "forward": ((2.0, 0.25, 0.0), (2.0, 0.5, 0.0), (1.0, 1.0, 0.0), (1.5, 0.0, 0.0)),  # Fig 8
    "turn": ((2.0, math.pi / 8, 0.0), (2.0, math.pi / 2, 0.0), (2.0, math.pi, 0.0), (1.5, 0.0, 0.0)),  # Fig 9
}
REST_S = 0.5


def schedule(name: str) -> list[tuple[float, float, float]]:
    """(start s, v, w) of each segment, the turn sequence's values moved to w."""
    rows, t = [(0.0, 0.0, 0.0)], REST_S
    for seconds, a, b in SEQUENCES[name]:
        rows.append((t, 0.0, a) if name == "turn" else (t, a, b))
        t += seconds
    rows.append((t, 0.0, 0.0))
    return rows


class CommandScript(Node):
    """Publishes MBOT_MOTOR_COMMAND at 25 Hz following a schedule of (start s, v, w)."""

    name = "command_script"

    def __init__(self, rows: Sequence[tuple[float, float, float]]) -> None:
        super().__init__()
        self.rows = list(rows)
        self._t0: int | None = None

    def timers(self) -> Iterable[Timer]:
        return (Timer(0.04, self.tick),)

    def start(self) -> None:
        self._t0 = self.now_us()

    def elapsed_s(self) -> float:
        """Seconds since the script started (0 before)."""
        return 0.0 if self._t0 is None else (self.now_us() - self._t0) / 1e6

    def command_at(self, t: float) -> tuple[float, float]:
        current = (0.0, 0.0)
        for start, v, w in self.rows:
            if t >= start:
                current = (v, w)
        return current

    @property
    def finished(self) -> bool:
        return self.elapsed_s() >= self.rows[-1][0] + 0.5

    def tick(self) -> None:
        v, w = self.command_at(self.elapsed_s())
        self.publish(channels.MBOT_MOTOR_COMMAND, motor_command_to_msg(v, w, self.now_us()))


@dataclass
class StepTrace:
    """Samples of the firmware loop, one per loop step."""

    t_s: list[float] = field(default_factory=list)
    command: list[tuple[float, float]] = field(default_factory=list)
    setpoint_mps: list[tuple[float, float]] = field(default_factory=list)
    measured_mps: list[tuple[float, float]] = field(default_factory=list)
    duty: list[tuple[float, float]] = field(default_factory=list)
    odometry: list[tuple[float, float, float]] = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v, float) for k, v in self.__dict__.items()}


class FirmwareProbe(Node):
    """Samples the firmware node's internals at its own rate (in-process only: PWM is not on the bus)."""

    name = "firmware_probe"

    def __init__(self, firmware: FirmwareNode, script: CommandScript, robot: RobotParams = RobotParams()) -> None:
        super().__init__()
        self.firmware, self.script, self.robot = firmware, script, robot
        self.trace = StepTrace()
        self._unwrapped = 0.0
        self._last_theta = 0.0

    def timers(self) -> Iterable[Timer]:
        return (Timer(1.0 / self.firmware.params.rate_hz, self.sample),)

    def sample(self) -> None:
        tr, fw = self.trace, self.firmware
        t = self.script.elapsed_s()
        v, w = self.script.command_at(t)
        pose = fw.odometry.pose
        self._unwrapped += math.remainder(pose.theta - self._last_theta, 2 * math.pi)
        self._last_theta = pose.theta
        tr.t_s.append(t)
        tr.command.append((v, w))
        tr.setpoint_mps.append(wheel_speeds(v, w, self.robot.wheel_base_m))
        tr.measured_mps.append(fw.wheel_speeds_mps)
        tr.duty.append(fw.duty)
        tr.odometry.append((pose.x, pose.y, self._unwrapped))


def run_step_test(board: Board, controller_name: str, calibration: MotorCalibration, sequence: str,
                  runner_factory) -> StepTrace:
    """Drive `board` through a sequence with the firmware loop; `runner_factory(nodes)` runs the nodes until
    the script has finished (simulated or live) and returns."""
    firmware = FirmwareNode(board, make_controller(controller_name, calibration), FirmwareParams())
    script = CommandScript(schedule(sequence))
    probe = FirmwareProbe(firmware, script)
    runner_factory([firmware, script, probe], lambda: script.finished)
    return probe.trace


def simulated(seed: int):
    """A runner factory on the simulated clock, with its robot in an open hall; returns (board, factory, robot)."""
    from mbot.stack.headless import true_calibration
    from mbot.runtime import SimRunner
    from mbot.robot.sim.board import SimBoard
    from mbot.robot.sim.nodes import SimRobotNode
    from mbot.robot.sim.robot import SimRobot
    from mbot.tools.scenario import open_hall

    world, start = open_hall()
    robot = SimRobot(world, start_pose=start, seed=seed)

    def factory(nodes, finished):
        with SimRunner([SimRobotNode(robot), *nodes]) as sim:
            sim.run_while(lambda: not finished(), max_seconds=60.0, step_s=0.1)

    return SimBoard(robot), factory, true_calibration(robot)


def live(port: str, baudrate: int):
    from mbot.robot.firmware.serial_board import SerialBoard
    from mbot.runtime import LiveRunner

    board = SerialBoard(port, baudrate)

    def factory(nodes, finished):
        class Stopper(Node):
            name = "stopper"

            def timers(self):
                return (Timer(0.1, self.check),)

            def check(self):
                if finished():
                    runner.request_stop()

        runner = LiveRunner([*nodes, Stopper()])
        runner.run()

    return board, factory


def summary(trace: StepTrace, sequence: str) -> str:
    """Per segment: commanded and mean measured robot velocity over the segment's second half."""
    a = trace.arrays()
    t = a["t_s"]
    left, right = a["measured_mps"].T
    base = RobotParams().wheel_base_m
    v_meas, w_meas = (left + right) / 2, (right - left) / base
    lines = ["segment  command      measured (2nd half)  error"]
    for (t0, v, w), (t1, _, _) in zip(schedule(sequence)[1:-1], schedule(sequence)[2:]):
        mask = (t >= (t0 + t1) / 2) & (t < t1)
        cmd, meas, unit = (w, w_meas[mask].mean(), "rad/s") if sequence == "turn" else (v, v_meas[mask].mean(), "m/s")
        lines.append(f"{t0:>5.1f} s  {cmd:>6.3f} {unit:<5} {meas:>8.3f} {unit:<5}  {meas - cmd:+.3f}")
    return "\n".join(lines)


def plot(trace: StepTrace, sequence: str, controller: str, path: str | Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = trace.arrays()
    t = a["t_s"]
    fig, axes = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    if sequence == "wheel":
        for k, (side, color) in enumerate((("left", "tab:blue"), ("right", "tab:orange"))):
            axes[0].plot(t, a["setpoint_mps"][:, k], "--", color=color, label=f"{side} setpoint")
            axes[0].plot(t, a["measured_mps"][:, k], "-", color=color, label=f"{side} measured")
            axes[1].plot(t, a["duty"][:, k], "-", color=color, label=f"{side} PWM duty")
        axes[0].set_ylabel("wheel speed (m/s)")
        axes[1].set_ylabel("duty cycle")
        title = f"Wheel speed step, {controller} controller (cf. seed Figs 6-7)"
    else:
        turn = sequence == "turn"
        k = 1 if turn else 0
        left, right = a["measured_mps"].T
        measured = (right - left) / RobotParams().wheel_base_m if turn else (left + right) / 2
        axes[0].plot(t, a["command"][:, k], "k--", label="command")
        axes[0].plot(t, measured, "-", label="measured (wheels)")
        axes[0].set_ylabel("turn rate (rad/s)" if turn else "forward speed (m/s)")
        axes[1].plot(t, a["odometry"][:, 2 if turn else 0], "-", label="odometry")
        axes[1].plot(t, np.cumsum(a["command"][:, k]) * np.gradient(t), "k--", label="integrated command")
        axes[1].set_ylabel("heading (rad)" if turn else "x position (m)")
        title = (f"{'Turn' if turn else 'Forward'} velocity steps, {controller} controller "
                 f"(cf. seed Fig. {9 if turn else 8})")
    axes[1].set_xlabel("time (s)")
    axes[0].set_title(title)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--controller", choices=CONTROLLER_NAMES, default=DEFAULT_CONTROLLER, help="controller to test")
    parser.add_argument("--sequence", choices=sorted(SEQUENCES), default="wheel",
                        help="wheel: 0.5 m/s step (Figs 6-7); forward: 0.25/0.5/1 m/s (Fig 8); "
                             "turn: pi/8, pi/2, pi rad/s (Fig 9)")
    parser.add_argument("--calibration", help="calibration file (default: the simulated robot's true lines, "
                                              "or the nominal ones with --port)")
    parser.add_argument("--port", help="serial port of a board; default: the simulated robot in-process")
    add_baud_argument(parser)
    parser.add_argument("--seed", type=int, default=0, help="simulated robot (default 0)")
    parser.add_argument("--png", type=output_file(".png"), help="save the plot to this PNG")


def run(args: argparse.Namespace) -> int:
    if args.port:
        board, factory = live(args.port, args.baud)
        calibration = MotorCalibration()
    else:
        board, factory, calibration = simulated(args.seed)
    if args.calibration:
        calibration = RobotCalibration.load(args.calibration).motors
    trace = run_step_test(board, args.controller, calibration, args.sequence, factory)
    print(summary(trace, args.sequence))
    if args.png:
        plot(trace, args.sequence, args.controller, args.png)
        print(f"wrote {args.png}")
    return 0
