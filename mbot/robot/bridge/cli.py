"""`mbot bridge`: the MBot control board (RP2040, USB serial) on this stack's LCM channels."""

from __future__ import annotations

import argparse

from mbot.cli import add_lcm_arguments, positive_float
from mbot.errors import UserError
from mbot.robot.firmware.calibration import PICO_WIRING, RobotCalibration
from mbot.robot.firmware.serial_link import add_baud_argument
from mbot.runtime import LiveRunner

PICO_SLOTS = range(0, 3)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from mbot.robot.bridge.node import DRIVE_MODES, BridgeParams
    defaults = BridgeParams()
    parser.add_argument("--port", default="/dev/ttyACM0",
                        help="the board's serial port (default /dev/ttyACM0; see docs/HARDWARE.md for a udev "
                             "rule giving it a fixed name, or the pty `mbot sim --board pico` prints)")
    add_baud_argument(parser)
    parser.add_argument("--drive", choices=DRIVE_MODES, default=defaults.drive,
                        help="how motor commands reach the board: body (robot velocity; the board's wheel "
                             "control), wheels (each wheel's rad/s) or pwm (duty from the calibration's motor "
                             f"lines, open loop) (default {defaults.drive})")
    parser.add_argument("--calibration", help="calibration file: motor lines (for --drive pwm) and the wiring "
                                              "section (the board's motor and encoder slots 0..2 and signs)")
    parser.add_argument("--command-timeout", type=positive_float, default=defaults.command_timeout_s,
                        help=f"watchdog: no motor command for this many seconds stops the robot "
                             f"(default {defaults.command_timeout_s})")
    add_lcm_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from mbot.robot.bridge.node import BridgeNode, BridgeParams
    from mbot.robot.firmware.serial_link import SerialLink
    calibration = RobotCalibration.load(args.calibration) if args.calibration else RobotCalibration()
    wiring = calibration.wiring or PICO_WIRING
    for name in ("left_motor_channel", "right_motor_channel", "left_encoder_channel", "right_encoder_channel"):
        if getattr(wiring, name) not in PICO_SLOTS:
            raise UserError(f"{args.calibration}: wiring.{name} = {getattr(wiring, name)}: the MBot control "
                            "board has slots 0..2")
    params = BridgeParams(drive=args.drive, command_timeout_s=args.command_timeout, wiring=wiring)
    link = SerialLink(args.port, args.baud)
    bridge = BridgeNode(link, params, calibration.motors)
    try:
        LiveRunner([bridge], args.lcm_url, args.channel_prefix).run()
    finally:
        link.close()
    stats, decoder = bridge.stats, bridge.decoder.stats
    bridge.log.info("stopped after %d frames (%d dropped, %d unknown topics, %d bad payloads), %d commands, "
                    "%d watchdog stops, %d board losses", decoder.frames, decoder.drops, stats.unknown_topics,
                    stats.bad_payloads, stats.commands, stats.watchdog_stops, stats.board_losses)
    return 0
