"""Seed Table XII on this machine: time per particle-filter update (resample + action + sensor + pose estimate)
for 100 .. 10000 particles on a real ~310-beam scan of the obstacle log, beside the seed's Raspberry Pi 4
figures; and the map update time per scan.

    .venv/bin/python benchmarks/bench_slam_filter.py [--log logs/obstacle_slam_10mx10m_5cm.log]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from mbot import channels
from mbot.geometry import Pose
from mbot.runtime import feed_log
from slam.action_model import ActionModel
from slam.beams import prepare_beams, reference_time_us
from slam.mapping import Mapper
from slam.node import SlamNode, SlamNodeParams
from slam.particle_filter import ParticleFilter, ParticleFilterParams
from slam.sensor_model import LikelihoodField, SensorModelParams, make_sensor_model
from slam.slam import MAPPING_ONLY, SlamParams

# seed Table XII (microseconds, C++ on a Raspberry Pi 4); 5000 and 10000 from the seed's own fit, eq. 26
SEED_US = {100: 24583, 300: 40287, 500: 66212, 1000: 132647}
SEED_FIT = {n: 122.96 * n + 7524.63 for n in (5000, 10000)}
COUNTS = (100, 300, 500, 1000, 5000, 10000)


class Capture(SlamNode):
    """Mapping-only SLAM from TRUE_POSE that keeps every scan with its beams and the pose it was mapped from."""

    def __init__(self) -> None:
        super().__init__(SlamNodeParams(slam=SlamParams(mode=MAPPING_ONLY), pose_source=channels.TRUE_POSE))
        self.scans: list = []

    def _handle(self, scan, source_pose):
        if self.slam is not None:
            s = self.slam
            beams = prepare_beams(scan, s.last_odometry, source_pose, s._time_us, 0.15, 12.0)
            self.scans.append((scan, beams, source_pose))
        super()._handle(scan, source_pose)


def best_and_median_us(fn, repeats: int, setup=lambda: None) -> tuple[float, float]:
    """Best and median time of `fn()` in microseconds; `setup()` runs untimed before each call."""
    setup()
    fn()  # warm (compiled, caches filled)
    times = []
    for _ in range(repeats):
        setup()
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times) * 1e6, float(np.median(times)) * 1e6


def filter_update_us(mapper: Mapper, beams, truth: Pose, n: int, sensor: SensorModelParams) -> tuple[float, float]:
    pf = ParticleFilter(ParticleFilterParams(num_particles=n), ActionModel(), make_sensor_model(sensor),
                        np.random.default_rng(0))
    pf.initialize_gaussian(truth, Pose(0.0, 0.0, 0.0))
    rng = np.random.default_rng(1)
    step = [0]

    def cloud():  # a converged cloud around the truth, the odometry 3 cm on: every update moves, weighs, resamples
        pf.poses[:, :] = np.array([truth.x, truth.y, truth.theta]) + rng.normal(0, 0.02, pf.poses.shape)
        pf.odometry = Pose(0.03 * step[0], 0.0, 0.0)
        step[0] += 1

    return best_and_median_us(lambda: pf.update(Pose(0.03 * step[0], 0.0, 0.0), beams, mapper),
                              200 if n <= 1000 else 20, setup=cloud)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--log", default="logs/obstacle_slam_10mx10m_5cm.log")
    args = parser.parse_args()

    capture = Capture()
    feed_log(args.log, [capture])
    mapper = capture.slam.mapper
    scan, beams, truth = max(capture.scans[len(capture.scans) // 2:], key=lambda s: len(s[0]))
    LikelihoodField().nearest_points(mapper)  # compile
    print(f"map {mapper.grid.width} x {mapper.grid.height} cells; scan of {len(scan)} beams "
          f"({int(beams.hits.sum())} returns) at t = {(reference_time_us(scan) - capture.scans[0][0].utime) / 1e6:.1f} s")

    field = SensorModelParams()
    variants = [("likelihood field, 120 beams (default)", field),
                ("likelihood field, all beams", dataclasses.replace(field, max_beams=10_000)),
                ("simplified, 120 beams", dataclasses.replace(field, model="simplified"))]
    print("\nTime per filter update (resample + action + sensor + pose estimate), best of repeats, microseconds")
    header = "| particles | seed (Pi 4, C++) | " + " | ".join(name for name, _ in variants) + " |"
    print(header)
    print("|" + "---|" * (header.count("|") - 1))
    for n in COUNTS:
        seed = f"{SEED_US[n]}" if n in SEED_US else f"{SEED_FIT[n]:.0f} (eq. 26 fit)"
        cells = []
        for _, sensor in variants:
            best, median = filter_update_us(mapper, beams, truth, n, sensor)
            cells.append(f"{best:.0f} (median {median:.0f})")
        print(f"| {n} | {seed} | " + " | ".join(cells) + " |")

    print("\nMap update per scan, microseconds (best / median over the log's scans)")
    fresh = Mapper(mapper.params)
    per_scan = []
    for _, scan_beams, pose in capture.scans:
        start = time.perf_counter()
        fresh.update(scan_beams, pose)
        per_scan.append(time.perf_counter() - start)
    print(f"  log-odds rays (Bresenham, hit means):  {min(per_scan) * 1e6:.0f} / {np.median(per_scan) * 1e6:.0f}")
    prep = best_and_median_us(lambda: prepare_beams(scan, truth, truth, scan.utime - 143_000, 0.15, 12.0), 200)
    print(f"  beams from the scan (moving-scan fix):  {prep[0]:.0f} / {prep[1]:.0f}")
    field_model = LikelihoodField()
    field_model.nearest_points(mapper)

    def refresh_after_a_scan() -> float:
        """Seconds to refresh the field after the mapper took one more scan (in the window it changed)."""
        mapper.update(beams, truth)
        start = time.perf_counter()
        field_model.nearest_points(mapper)
        return time.perf_counter() - start

    def rebuild() -> None:
        field_model._key = None  # forgets what it was built for: from scratch
        field_model.nearest_points(mapper)

    after_scans = [refresh_after_a_scan() for _ in range(100)]
    incremental = (min(after_scans) * 1e6, float(np.median(after_scans)) * 1e6)
    full = best_and_median_us(rebuild, 50)
    print(f"  likelihood field refresh after a scan: {incremental[0]:.0f} / {incremental[1]:.0f}")
    print(f"  likelihood field refresh, from scratch: {full[0]:.0f} / {full[1]:.0f}")


if __name__ == "__main__":
    main()
