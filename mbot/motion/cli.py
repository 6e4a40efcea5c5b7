"""`mbot motion`: the Pi-side motion controller process (plus the Pi's MBOT_TIMESYNC clock)."""

from __future__ import annotations

import argparse
from dataclasses import replace

from mbot.cli import add_lcm_arguments, positive_float
from mbot.errors import UserError
from mbot.motion.follower import MODES, MotionParams
from mbot.motion.node import MotionNode, MotionNodeParams
from mbot.motion.smooth import PoseFeedbackGains
from mbot.runtime import LiveRunner
from mbot.staleness import adaptive_limit_help
from mbot.robot.timesync import TimesyncNode


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--mode", choices=MODES, default="smooth",
                        help="smooth: carrot-following pose feedback (default); rtr: rotate-translate-rotate")
    parser.add_argument("--preset", choices=("slow", "fast"), default="slow",
                        help="seed Table X column: slow = 0.25 m/s (default), fast = 0.8 m/s")
    parser.add_argument("--max-speed", type=positive_float, help="cruise speed in m/s (default: the preset's)")
    parser.add_argument("--k-rho", type=float, help="distance gain (Table X k_d)")
    parser.add_argument("--k-alpha", type=float, help="bearing gain")
    parser.add_argument("--k-beta", type=float, help="goal-heading gain (negative)")
    parser.add_argument("--rate-hz", type=positive_float, default=25.0, help="command rate (>= 20, default 25)")
    parser.add_argument("--pose-timeout", type=positive_float, default=MotionNodeParams.pose_timeout_s, metavar="S",
                        help=f"stop when odometry is older (default {MotionNodeParams.pose_timeout_s:g} s)")
    parser.add_argument("--slam-timeout", type=positive_float, metavar="S",
                        help=adaptive_limit_help("stop when SLAM_POSE, once heard, is older",
                                                 MotionNodeParams.slam_timeout))
    parser.add_argument("--no-slam", action="store_true", help="ignore SLAM_POSE; steer by odometry only")
    parser.add_argument("--no-timesync", action="store_true", help="do not publish MBOT_TIMESYNC")
    add_lcm_arguments(parser)


def params_from_args(args: argparse.Namespace) -> MotionNodeParams:
    follower = MotionParams.fast(mode=args.mode) if args.preset == "fast" else MotionParams(mode=args.mode)
    gains = follower.gains
    gains = PoseFeedbackGains(k_rho=gains.k_rho if args.k_rho is None else args.k_rho,
                              k_alpha=gains.k_alpha if args.k_alpha is None else args.k_alpha,
                              k_beta=gains.k_beta if args.k_beta is None else args.k_beta)
    follower = replace(follower, gains=gains)
    if args.max_speed is not None:
        follower = replace(follower, max_speed_mps=args.max_speed)
    return MotionNodeParams(rate_hz=args.rate_hz, use_slam=not args.no_slam, follower=follower,
                            pose_timeout_s=args.pose_timeout,
                            slam_timeout=replace(MotionNodeParams.slam_timeout, limit_s=args.slam_timeout))


def run(args: argparse.Namespace) -> int:
    params = params_from_args(args)
    params.follower.gains.check()
    if args.rate_hz < 20:
        raise UserError(f"--rate-hz {args.rate_hz} is below 20 Hz")
    nodes = [MotionNode(params)]
    if not args.no_timesync:
        nodes.append(TimesyncNode())
    LiveRunner(nodes, args.lcm_url, args.channel_prefix).run()
    return 0
