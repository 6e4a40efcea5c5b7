"""`mbot lidar`: the RPLidar A1 driver process, from a serial port to LIDAR messages."""

from __future__ import annotations

import argparse

import serial

from mbot.cli import add_lcm_arguments, positive_int
from mbot.errors import UserError
from mbot.robot.lidar.driver import MOTOR_CONTROLS, RplidarDriver, RplidarDriverParams
from mbot.robot.lidar.node import LidarNode
from mbot.runtime import LiveRunner


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--port", default="/dev/ttyUSB0", help="the lidar's serial port (default /dev/ttyUSB0)")
    parser.add_argument("--baud", type=positive_int, default=115200, help="baud rate (default 115200)")
    parser.add_argument("--motor", choices=MOTOR_CONTROLS, default="auto",
                        help="how to switch the motor: DTR (an A1 on its USB adapter), the SET_MOTOR_PWM request, "
                             "or not at all; auto uses DTR and falls back to the request when the port has no DTR "
                             "line, as on a pseudo-terminal (default auto)")
    add_lcm_arguments(parser)


def run(args: argparse.Namespace) -> int:
    def open_port() -> serial.Serial:
        return serial.Serial(args.port, args.baud, timeout=0, write_timeout=0.1)

    try:
        open_port().close()
    except (serial.SerialException, OSError) as err:
        raise UserError(f"cannot open the lidar's port {args.port}: {err}") from None
    driver = RplidarDriver(open_port, RplidarDriverParams(baud=args.baud, motor_control=args.motor))
    LiveRunner([LidarNode(driver)], args.lcm_url, args.channel_prefix).run()
    return 0
