"""`mbot slam`: full SLAM, mapping-only, localization-only or action-only; live on LCM or on a log file."""

from __future__ import annotations

import argparse
import dataclasses
import sys

from mbot import channels
from mbot.cli import (add_lcm_arguments, finite_float, make_output_folder, output_file, positive_float,
                      positive_int)
from mbot.errors import UserError
from mbot.geometry import Pose
from mbot.maps.load import load_map
from mbot.progress import ProgressBar
from mbot.runtime import LiveRunner
from slam import autosave
from slam.node import POSE_SOURCES, SlamNode, SlamNodeParams
from slam.free_space import FreeSpace
from slam.global_localization import RECOVERIES, GlobalLocalizationParams
from slam.kld import KldParams
from slam.mapping import MAP_RULES, MappingParams
from slam.particle_filter import ParticleFilterParams
from mbot.staleness import adaptive_limit_help
from slam.replay import replay, write_outputs
from slam.scan_sync import ScanSyncParams
from slam.sensor_model import MODELS, SensorModelParams
from slam.slam import ACTION_ONLY, FULL, LOCALIZATION_ONLY, MAPPING_ONLY, METHODS, SlamParams


def add_method_argument(parser: argparse.ArgumentParser) -> None:
    """--method: how full SLAM is done (`SlamParams.method`); `mbot slam` and the runners of the stack share it."""
    parser.add_argument("--method", choices=METHODS, default=SlamParams.method,
                        help="full SLAM with the particle filter (pf) or on submaps and a GTSAM pose graph (graph) "
                             f"(default {SlamParams.method})")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--mapping-only", action="store_true",
                      help="only map, from the poses of --pose-source (no particle filter)")
    mode.add_argument("--map", metavar="FILE", help="localization only, on this fixed map (.map or ROS .yaml)")
    mode.add_argument("--action-only", action="store_true",
                      help="dead reckoning through the action model (no sensor model); the map follows it")
    parser.add_argument("--global", dest="global_start", action="store_true",
                        help="with --map: start anywhere on the map (particles spread over its free space)")
    parser.add_argument("--global-particles", type=positive_int, default=GlobalLocalizationParams.global_particles,
                        metavar="N", help="with --map: particles while not localized "
                                          f"(default {GlobalLocalizationParams.global_particles})")
    parser.add_argument("--no-recovery", action="store_true",
                        help="with --map: never re-spread the particles when the scans stop fitting (kidnapping)")
    parser.add_argument("--pose-source", choices=POSE_SOURCES, default=channels.TRUE_POSE,
                        help="with --mapping-only: the channel whose poses are mapped from (default TRUE_POSE)")
    parser.add_argument("--log", metavar="FILE", help="run on this LCM log as fast as possible instead of live")
    parser.add_argument("--out", metavar="DIR", default="out/slam",
                        help="with --log: where the map, trajectory, RMS errors and plots go (default out/slam)")
    parser.add_argument("--record", metavar="FILE", type=output_file(),
                        help="with --log: also write the input and SLAM's output here")
    parser.add_argument("--no-progress", action="store_true", help="with --log: no progress bar")
    add_method_argument(parser)
    parser.add_argument("--particles", type=positive_int, default=ParticleFilterParams.num_particles,
                        help="a fixed particle count (default: adaptive, by KLD sampling between --min-particles "
                             "and --max-particles)")
    parser.add_argument("--min-particles", type=positive_int, default=KldParams.min_particles, metavar="N",
                        help=f"the adaptive count's smallest (default {KldParams.min_particles})")
    parser.add_argument("--max-particles", type=positive_int, default=KldParams.max_particles, metavar="N",
                        help=f"the adaptive count's largest (default {KldParams.max_particles})")
    parser.add_argument("--recovery", choices=RECOVERIES, default=GlobalLocalizationParams.recovery,
                        help="with --map: how a kidnapping is recovered from: the fit-collapse detector that "
                             "re-spreads the particles, or augmented MCL's random particles "
                             f"(default {GlobalLocalizationParams.recovery})")
    parser.add_argument("--sensor-model", choices=MODELS, default=SensorModelParams.model,
                        help=f"how scans are scored (default {SensorModelParams.model})")
    parser.add_argument("--beams", type=positive_int, default=SensorModelParams.max_beams,
                        help=f"beams scored per particle (default {SensorModelParams.max_beams})")
    parser.add_argument("--map-size", nargs=2, type=positive_float, metavar=("W", "H"),
                        default=(MappingParams.width_m, MappingParams.height_m),
                        help=f"initial map size in metres, centred on the start; it grows as needed "
                             f"(default {MappingParams.width_m:g} {MappingParams.height_m:g})")
    parser.add_argument("--cell-size", type=positive_float, default=MappingParams.meters_per_cell, metavar="M",
                        help=f"map cell size in metres (default {MappingParams.meters_per_cell})")
    parser.add_argument("--map-rule", choices=MAP_RULES, default=MappingParams.rule,
                        help="how scans become log-odds: the inverse sensor model with a guard before each return "
                             f"and a clamp, or the seed's +3/-1 (default {MappingParams.rule})")
    parser.add_argument("--start-pose", nargs=3, type=finite_float, metavar=("X", "Y", "THETA"),
                        help="map-frame pose of the first scan (default: TRUE_POSE then if heard, else 0 0 0)")
    parser.add_argument("--seed", type=int, default=0, help="random seed of the particle filter (default 0)")
    parser.add_argument("--max-range-m", type=positive_float, default=MappingParams.max_range_m, metavar="M",
                        help="the lidar's maximum range: a reading there (within "
                             f"{MappingParams.max_range_tolerance_m:g} m) or beyond is a no-return, free space "
                             f"and no wall (default {MappingParams.max_range_m:g}, the RPLidar A1's; the course "
                             "simulator's is 8)")
    parser.add_argument("--max-lateness", type=positive_float, default=ScanSyncParams.max_lateness_s, metavar="S",
                        help="a scan arriving up to S seconds after its beam times is still placed by them "
                             f"(default {ScanSyncParams.max_lateness_s:g})")
    parser.add_argument("--input-timeout", type=positive_float, metavar="S",
                        help=adaptive_limit_help("report LIDAR or the pose source silent after S seconds",
                                                 SlamNodeParams.input_timeout))
    parser.add_argument("--map-period", type=positive_float, default=SlamNodeParams.map_period_s, metavar="S",
                        help=f"publish SLAM_MAP every S seconds (default {SlamNodeParams.map_period_s:g})")
    parser.add_argument("--autosave", metavar="PREFIX", type=output_file(),  # PREFIX.map and PREFIX.pose
                        help="save map and pose to PREFIX.map and PREFIX.pose now and then, and at exit")
    parser.add_argument("--autosave-period", type=positive_float, default=SlamNodeParams.autosave_period_s,
                        metavar="S", help=f"autosave every S seconds (default {SlamNodeParams.autosave_period_s:g})")
    parser.add_argument("--resume", metavar="PREFIX", help="start from a state saved with --autosave PREFIX")
    add_lcm_arguments(parser)


def _mode(args: argparse.Namespace) -> str:
    if args.mapping_only:
        return MAPPING_ONLY
    if args.map:
        return LOCALIZATION_ONLY
    return ACTION_ONLY if args.action_only else FULL


def node_from_args(args: argparse.Namespace) -> SlamNode:
    """The SLAM node the arguments describe (files read, UserError on a bad one)."""
    mode = _mode(args)
    if mode != LOCALIZATION_ONLY and (args.global_start or args.no_recovery):
        raise UserError("--global and --no-recovery need --map (localization on a given map)")
    if args.max_range_m <= MappingParams.min_range_m:
        raise UserError(f"--max-range-m {args.max_range_m:g} is not beyond the lidar's minimum range "
                        f"({MappingParams.min_range_m:g} m)")
    if args.global_start and args.start_pose:
        raise UserError("--global starts anywhere on the map: it takes no --start-pose")
    if args.min_particles > args.max_particles:
        raise UserError(f"--min-particles {args.min_particles} exceeds --max-particles {args.max_particles}")
    slam_params = SlamParams(
        mode=mode,
        method=args.method,
        mapping=dataclasses.replace(MappingParams(), width_m=args.map_size[0], height_m=args.map_size[1],
                                    meters_per_cell=args.cell_size, max_range_m=args.max_range_m,
                                    rule=args.map_rule),
        sensor=dataclasses.replace(SensorModelParams(), model=args.sensor_model, max_beams=args.beams),
        filter=dataclasses.replace(ParticleFilterParams(), num_particles=args.particles,
                                   kld=dataclasses.replace(KldParams(), min_particles=args.min_particles,
                                                           max_particles=args.max_particles)),
        global_localization=GlobalLocalizationParams(unknown_start=args.global_start,
                                                     recover_kidnapping=not args.no_recovery, recovery=args.recovery,
                                                     global_particles=args.global_particles))
    grid = load_map(args.map) if args.map else None
    if grid is not None and args.global_start:
        clearance = slam_params.global_localization.min_clearance_m
        if len(FreeSpace(grid, clearance)) == 0:
            raise UserError(f"{args.map} has no free cell {clearance} m from walls and unknown space: "
                            "nowhere to start global localization")
    resume = autosave.load(args.resume) if args.resume else None
    params = SlamNodeParams(
        slam=slam_params,
        pose_source=args.pose_source if mode == MAPPING_ONLY else channels.ODOMETRY,
        start_pose=Pose(*args.start_pose) if args.start_pose else None,
        map_period_s=args.map_period,
        sync=dataclasses.replace(SlamNodeParams.sync, max_lateness_s=args.max_lateness),
        input_timeout=dataclasses.replace(SlamNodeParams.input_timeout, limit_s=args.input_timeout),
        autosave_prefix=args.autosave,
        autosave_period_s=args.autosave_period,
        record_trajectory=args.log is not None,
        seed=args.seed)
    return SlamNode(params, grid=grid, resume=resume)


def run(args: argparse.Namespace) -> int:
    if args.log is None and (args.record or args.no_progress):
        raise UserError("--record and --no-progress only apply with --log")
    node = node_from_args(args)
    if args.log is not None:
        make_output_folder(args.out, "--out")
    if args.log is None:
        LiveRunner([node], args.lcm_url, args.channel_prefix).run()
        return 0
    bar = None if args.no_progress else ProgressBar(f"slam {args.log}")
    try:
        result = replay(args.log, node, progress=bar, record=args.record)
    finally:
        if bar is not None:
            bar.close()
    if result.feed.events == 0:
        raise UserError(f"{args.log}: no LIDAR, ODOMETRY or TRUE_POSE events in this file (is it an LCM log?)")
    written = write_outputs(args.out, result)
    counts = node.counts()
    print(f"{args.log}: {result.log_s:.1f} s of log in {result.wall_s:.2f} s ({result.speedup:.0f}x real time); "
          f"{counts.get('filter_updates', 0)} filter updates")
    print(node.summary())
    errors = result.errors()
    if errors is not None:
        print(errors.table())
    print("wrote " + ", ".join(str(p) for p in written))
    if counts["scans_processed"] == 0:
        print(f"mbot slam: warning: no scan of {args.log} could be processed", file=sys.stderr)
    return 0
