"""`mbot firmware`: the Beaglebone-side loop, on a serial board (`--port`), the BeagleBone Blue's own hardware
(`--board beaglebone`) or an in-process simulated robot."""

from __future__ import annotations

import argparse

from mbot.cli import add_lcm_arguments, positive_float
from mbot.errors import UserError
from mbot.robot.firmware.calibration import RobotCalibration
from mbot.robot.firmware.controllers import CONTROLLER_NAMES, DEFAULT_CONTROLLER, make_controller
from mbot.robot.firmware.node import FirmwareNode, FirmwareParams
from mbot.robot.firmware.odometry import OdometryParams
from mbot.robot.firmware.serial_link import add_baud_argument
from mbot.runtime import LiveRunner


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--port", help="serial port of the board (e.g. /dev/ttyS1, or the pty `mbot sim` prints); "
                                       "default: a simulated robot inside this process")
    parser.add_argument("--board", choices=("sim", "serial", "beaglebone"),
                        help="sim: a simulated robot in this process; serial: a board on --port; beaglebone: "
                             "this BeagleBone Blue's motors, encoders and IMU through rcpy (default: serial "
                             "with --port, else sim)")
    add_baud_argument(parser)
    parser.add_argument("--controller", choices=CONTROLLER_NAMES, default=DEFAULT_CONTROLLER,
                        help=f"wheel controller (default {DEFAULT_CONTROLLER}: feed-forward plus PID with low-pass filters)")
    parser.add_argument("--calibration", help="calibration file from `mbot calibrate` (default: the nominal "
                                              "duty = 0.95 v + 0.05 and nominal odometry geometry)")
    parser.add_argument("--rate-hz", type=positive_float, default=FirmwareParams.rate_hz,
                        help=f"loop rate, 50 to 100 Hz (default {FirmwareParams.rate_hz:g})")
    parser.add_argument("--gyro-threshold", type=positive_float, default=OdometryParams.gyro_threshold_rad,
                        help=f"gyrodometry threshold in rad per step (eq 10; default {OdometryParams.gyro_threshold_rad:g})")
    parser.add_argument("--no-gyro", action="store_true", help="plain wheel odometry, no gyrodometry")
    parser.add_argument("--seed", type=int, default=0, help="simulated robot's seed when there is no --port")
    add_lcm_arguments(parser)


def run(args: argparse.Namespace) -> int:
    if not 50.0 <= args.rate_hz <= 100.0:
        raise UserError(f"--rate-hz {args.rate_hz} is outside 50..100 Hz")
    calibration = RobotCalibration.load(args.calibration) if args.calibration else RobotCalibration()
    odometry = OdometryParams(gyro_threshold_rad=None if args.no_gyro else args.gyro_threshold)
    if calibration.odometry is not None:
        odometry = calibration.odometry.applied_to(odometry)
    params = FirmwareParams(rate_hz=args.rate_hz, odometry=odometry)
    controller = make_controller(args.controller, calibration.motors, params.odometry.robot)
    nodes = []
    board_kind = args.board or ("serial" if args.port else "sim")
    if args.port and board_kind != "serial":
        raise UserError(f"--port is for a serial board, not --board {board_kind}")
    if board_kind == "serial" and not args.port:
        raise UserError("--board serial needs --port DEVICE")
    if board_kind == "beaglebone":
        from mbot.robot.firmware.beaglebone_board import BeagleboneBoard, BeagleboneParams
        board = BeagleboneBoard(BeagleboneParams(wiring=calibration.wiring) if calibration.wiring else BeagleboneParams())
    elif board_kind == "serial":
        from mbot.robot.firmware.serial_board import SerialBoard
        board = SerialBoard(args.port, args.baud)
    else:
        from mbot.robot.sim.board import SimBoard
        from mbot.robot.sim.nodes import SimRobotNode
        from mbot.robot.sim.robot import SimRobot
        from mbot.robot.sim.worlds import make_world
        world, start = make_world("convex", args.seed)
        robot = SimRobot(world, start_pose=start, seed=args.seed)
        board = SimBoard(robot)
        nodes.append(SimRobotNode(robot))
    firmware = FirmwareNode(board, controller, params)
    nodes.append(firmware)
    try:
        LiveRunner(nodes, args.lcm_url, args.channel_prefix).run()
    finally:
        board.set_duty(0.0, 0.0)
        if hasattr(board, "close"):
            board.close()
    stats = firmware.stats
    firmware.log.info("stopped after %d steps, %d commands, %d watchdog stops, %d board losses", stats.steps,
                      stats.commands, stats.watchdog_stops, stats.board_losses)
    return 0
