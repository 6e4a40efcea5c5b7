"""`mbot calibrate`: the motor calibration sweep and the gyro-referenced odometry calibration, on the
simulated robot (default) or a serial board, written to the calibration file `mbot firmware --calibration`
loads, with a plot like seed Fig. 5."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

from mbot.cli import output_file
from mbot.errors import UserError
from mbot.robot.firmware.calibration import BoardWiring, MotorCalibration, OdometryCalibration, RobotCalibration
from mbot.robot.firmware.serial_link import add_baud_argument
from mbot.robot.board import Board
from mbot.runtime import Node
from mbot.geometry import Pose
from mbot.tools.odometry_calibration import OdometryCalibrationNode
from mbot.tools.sweep import SweepNode, SweepParams, SweepResult, fit_sweep


@dataclass
class Calibration:
    """A sweep, its fit, the odometry calibration when made, and (on the simulator) the robot's truth."""

    result: SweepResult
    fit: MotorCalibration
    odometry: OdometryCalibration | None = None
    truth: MotorCalibration | None = None
    odometry_truth: OdometryCalibration | None = None

    @property
    def file(self) -> RobotCalibration:
        return RobotCalibration(self.fit, self.odometry)


def _procedure(board: Board, odometry: bool, run_nodes) -> Calibration:
    """The sweep, then (with `odometry`) the odometry calibration driven by the sweep's own lines;
    `run_nodes(node)` runs one node until it is done."""
    params = SweepParams()
    sweep = SweepNode(board, params)
    run_nodes(sweep)
    if not sweep.done:
        raise UserError("calibration interrupted before the sweep finished; nothing written")
    fit = fit_sweep(sweep.result, params.min_speed_mps)
    result = Calibration(sweep.result, fit)
    if odometry:
        node = OdometryCalibrationNode(board, fit)
        run_nodes(node)
        if not node.done:
            raise UserError("calibration interrupted during the odometry runs; nothing written")
        if node.error:
            raise UserError(f"{node.error}; nothing written (give the robot 1.2 m of clear floor, or --no-odometry)")
        result.odometry = node.result
    return result


def calibrate_simulated(seed: int = 0, odometry: bool = True) -> Calibration:
    """Calibrate a simulated robot (drawn from `seed`) in an open hall, on the simulated clock."""
    from mbot.stack.headless import true_calibration, true_odometry
    from mbot.runtime import SimRunner
    from mbot.robot.sim.board import SimBoard
    from mbot.robot.sim.nodes import SimRobotNode
    from mbot.robot.sim.robot import SimRobot
    from mbot.tools.scenario import open_hall

    world, _ = open_hall()
    # mid-hall: after the sweep's pivots the robot faces anywhere, and the straight run needs 1 m of floor
    robot = SimRobot(world, start_pose=Pose(5.0, 0.0, 0.0), seed=seed)
    sim = SimRunner([SimRobotNode(robot)])

    def run_nodes(node: Node) -> None:
        sim.add(node)
        sim.run_while(lambda: not node.done, max_seconds=10_000, step_s=1.0)

    with sim:
        result = _procedure(SimBoard(robot), odometry, run_nodes)
    result.truth = true_calibration(robot)
    result.odometry_truth = true_odometry(robot)
    return result


def calibrate_live(port: str | None, baudrate: int, odometry: bool = True,
                   wiring: BoardWiring | None = None) -> Calibration:
    """Calibrate in real time the board behind a serial port (e.g. `mbot sim`'s board pty) or, with no port,
    this BeagleBone Blue's own motors and encoders (wired as `wiring` says)."""
    from mbot.runtime import LiveRunner

    if port is None:
        from mbot.robot.firmware.beaglebone_board import BeagleboneBoard, BeagleboneParams
        board = BeagleboneBoard(BeagleboneParams(wiring=wiring) if wiring else BeagleboneParams())
    else:
        from mbot.robot.firmware.serial_board import SerialBoard
        board = SerialBoard(port, baudrate)

    def run_nodes(node: Node) -> None:
        runner = LiveRunner([node])
        node.on_done = runner.request_stop
        runner.run()

    try:
        return _procedure(board, odometry, run_nodes)
    finally:
        board.set_duty(0.0, 0.0)
        board.close()


def plot(calibrations: Mapping[str, Calibration], path: str | Path) -> None:
    """Wheel speed against duty with the fitted lines (seed Fig. 5) for one robot or several (keyed by a
    label), the simulated truth dashed when known."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(8, 5.5))
    colors = iter(plt.rcParams["axes.prop_cycle"].by_key()["color"] * 4)
    for label, cal in calibrations.items():
        duty = np.asarray(cal.result.duty)
        for side, marker in (("left", "o"), ("right", "s")):
            line, color = getattr(cal.fit, side), next(colors)
            name = f"{label} {side}".strip()
            ax.plot(duty, getattr(cal.result, f"{side}_mps"), marker, ms=4, color=color)
            d = np.linspace(line.intercept_duty, 1.0, 20)
            ax.plot(d, (d - line.intercept_duty) / line.slope_duty_per_mps, "-", color=color, lw=1,
                    label=f"{name}: duty = {line.slope_duty_per_mps:.4f} v + {line.intercept_duty:.4f}")
            if cal.truth is not None:
                true = getattr(cal.truth, side)
                ax.plot(d, (d - true.intercept_duty) / true.slope_duty_per_mps, "--", color="k", lw=0.6,
                        label=f"{name} truth: {true.slope_duty_per_mps:.4f} v + {true.intercept_duty:.4f}")
    ax.set_xlabel("duty cycle")
    ax.set_ylabel("steady wheel speed (m/s)")
    ax.set_title("Motor calibration: loaded wheel speed vs duty (cf. seed Fig. 5)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def report(cal: Calibration) -> str:
    lines = ["wheel  slope (duty per m/s)  intercept (duty)" + ("   true slope  true intercept" if cal.truth else "")]
    for side in ("left", "right"):
        fit = getattr(cal.fit, side)
        row = f"{side:<6} {fit.slope_duty_per_mps:>21.4f} {fit.intercept_duty:>17.4f}"
        if cal.truth is not None:
            true = getattr(cal.truth, side)
            row += f" {true.slope_duty_per_mps:>12.4f} {true.intercept_duty:>15.4f}"
        lines.append(row)
    if cal.odometry is not None:
        o = cal.odometry
        lines.append(f"odometry: left scale {o.left_scale:.4f}, right scale {o.right_scale:.4f}, "
                     f"wheel base {o.wheel_base_m:.4f} m")
    if cal.odometry_truth is not None:
        t = cal.odometry_truth
        lines.append(f"   truth: left scale {t.left_scale:.4f}, right scale {t.right_scale:.4f}, "
                     f"wheel base {t.wheel_base_m:.4f} m (scales normalised to mean 1)")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--port", help="serial port of a board (e.g. the pty `mbot sim` prints); "
                                       "default: sweep a simulated robot in-process")
    add_baud_argument(parser)
    parser.add_argument("--board", choices=("beaglebone",),
                        help="beaglebone: this BeagleBone Blue's own motors and encoders (rcpy), no --port")
    parser.add_argument("--wiring-from", metavar="FILE", help="calibration file whose wiring section (channels, "
                                                              "polarities) is used and kept in --out")
    parser.add_argument("--seed", type=int, default=0, help="simulated robot to calibrate (default 0)")
    parser.add_argument("--no-odometry", action="store_true",
                        help="only the motor sweep; skip the odometry calibration (1 m straight, 2 turns each way)")
    parser.add_argument("--out", type=output_file(), default="mbot_calibration.json", help="calibration file to write "
                                                                       "(default mbot_calibration.json)")
    parser.add_argument("--png", type=output_file(".png"), help="also save the plot (seed Fig. 5) to this PNG")


def run(args: argparse.Namespace) -> int:
    wiring = RobotCalibration.load(args.wiring_from).wiring if args.wiring_from else None
    if args.board and args.port:
        raise UserError("--board beaglebone drives this board's own channels; leave --port out")
    if args.port or args.board:
        cal = calibrate_live(args.port, args.baud, odometry=not args.no_odometry, wiring=wiring)
    else:
        cal = calibrate_simulated(args.seed, odometry=not args.no_odometry)
    replace(cal.file, wiring=wiring).save(args.out, sweep=cal.result.as_dict())
    print(report(cal))
    print(f"wrote {args.out}")
    if args.png:
        plot({"": cal}, args.png)
        print(f"wrote {args.png}")
    sys.stdout.flush()
    return 0
