"""Seed Table XII on this machine: time per particle-filter update (resample + action + sensor + pose estimate)
for 100 .. 10000 particles on a real ~310-beam scan of the obstacle log, beside the seed's Raspberry Pi 4
figures, and for the adaptive (KLD) count in the same cloud; the map update time per scan; and in situ, the
time per filter update and per scan while `mbot slam --log` replays the log, with a fixed and with the
adaptive particle count, and the time of each part of the fixed count's update.

    nice .venv/bin/python benchmarks/bench_slam_filter.py [--log logs/obstacle_slam_10mx10m_5cm.log] [--quick]

Each figure is the best and the median of its repeats (wall clock), and the load average of the machine is
printed before and after: the machine is shared, and the medians suffer most from other jobs.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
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
from slam.replay import replay
from slam.sensor_model import LikelihoodField, SensorModelParams, make_sensor_model
from slam.slam import MAPPING_ONLY, PF, Slam, SlamParams

# seed Table XII (microseconds, C++ on a Raspberry Pi 4); 5000 and 10000 from the seed's own fit, eq. 26
SEED_US = {100: 24583, 300: 40287, 500: 66212, 1000: 132647}
SEED_FIT = {n: 122.96 * n + 7524.63 for n in (5000, 10000)}
COUNTS = (100, 300, 500, 1000, 5000, 10000)


class Capture(SlamNode):
    """Mapping-only SLAM from TRUE_POSE that keeps every scan with its beams and the pose it was mapped from."""

    def __init__(self) -> None:
        super().__init__(SlamNodeParams(slam=SlamParams(mode=MAPPING_ONLY), pose_source=channels.TRUE_POSE))
        self.scans: list = []

    def _handle(self, placed, source_pose):
        if self.slam is not None:
            s, scan = self.slam, placed.scan
            beams = prepare_beams(scan, s.last_odometry, source_pose, s._time_us, 0.15, 12.0)
            self.scans.append((scan, beams, source_pose))
        super()._handle(placed, source_pose)


def best_and_median_us(fn, repeats: int, setup=lambda: None) -> tuple[float, float, float]:
    """Best and median wall time of `fn()` and the median of the CPU time its thread used, in microseconds
    (other jobs' share of the cores shows in the wall time only); `setup()` runs untimed before each call."""
    setup()
    fn()  # warm (compiled, caches filled)
    times, cpu = [], []
    for _ in range(repeats):
        setup()
        start, start_cpu = time.perf_counter(), time.thread_time()
        fn()
        times.append(time.perf_counter() - start)
        cpu.append(time.thread_time() - start_cpu)
    return min(times) * 1e6, float(np.median(times)) * 1e6, float(np.median(cpu)) * 1e6


PARTS = ((ParticleFilter, "resample"), (ParticleFilter, "predict"), (LikelihoodField, "nearest_points"),
         (ParticleFilter, "weigh"), (ParticleFilter, "estimate"))


def in_situ_parts(log: str, particle_filter: ParticleFilterParams) -> dict[str, float]:
    """Median wall time (microseconds) of each part of the filter update over a replay of `log`: resampling,
    the action model, the likelihood field's refresh for the scans mapped since, the weighing (sensor model
    and normalisation, without that refresh) and the estimate."""
    times: dict[str, list[float]] = {name: [] for _, name in PARTS}
    refreshing = [0.0]   # seconds spent refreshing the field so far
    originals = [(owner, name, getattr(owner, name)) for owner, name in PARTS]

    def timed(name, method):
        def run(*args, **kwargs):
            start, refreshed = time.perf_counter(), refreshing[0]
            result = method(*args, **kwargs)
            elapsed = time.perf_counter() - start
            if name == "nearest_points":
                refreshing[0] += elapsed
            times[name].append(elapsed - (refreshing[0] - refreshed if name == "weigh" else 0.0))
            return result
        return run

    for owner, name, method in originals:
        setattr(owner, name, timed(name, method))
    try:
        replay(log, SlamNode(SlamNodeParams(slam=SlamParams(filter=particle_filter))))
    finally:
        for owner, name, method in originals:
            setattr(owner, name, method)
    return {name: float(np.median(values)) * 1e6 for name, values in times.items()}


def in_situ(log: str, particle_filter: ParticleFilterParams) -> dict:
    """Replay `log` through full SLAM as `mbot slam --log` does, timing every filter update and every scan."""
    updates: list[float] = []
    cpu: list[float] = []
    scans: list[float] = []
    counts: list[int] = []
    original_update, original_scan = ParticleFilter.update, Slam.update

    def timed_update(self, *args, **kwargs):
        start, start_cpu = time.perf_counter(), time.thread_time()
        pose = original_update(self, *args, **kwargs)
        updates.append(time.perf_counter() - start)
        cpu.append(time.thread_time() - start_cpu)
        counts.append(self.poses.shape[0])
        return pose

    def timed_scan(self, *args, **kwargs):
        start = time.perf_counter()
        pose = original_scan(self, *args, **kwargs)
        scans.append(time.perf_counter() - start)
        return pose

    ParticleFilter.update, Slam.update = timed_update, timed_scan
    try:
        run = replay(log, SlamNode(SlamNodeParams(slam=SlamParams(method=PF, filter=particle_filter), record_trajectory=True)))
    finally:
        ParticleFilter.update, Slam.update = original_update, original_scan
    errors = run.errors()
    return dict(update=(min(updates) * 1e6, float(np.median(updates)) * 1e6, float(np.median(cpu)) * 1e6),
                scan=(min(scans) * 1e6, float(np.median(scans)) * 1e6), updates=len(updates),
                mean_count=float(np.mean(counts)), counts=(min(counts), max(counts)),
                rms=errors.rms if errors else (np.nan,) * 3, speedup=run.speedup)


def load() -> str:
    return "load average " + " ".join(f"{v:.1f}" for v in os.getloadavg())


def filter_update_us(mapper: Mapper, beams, truth: Pose, n: int | None, sensor: SensorModelParams
                     ) -> tuple[float, float, float, float]:
    """Best, median and median CPU time (microseconds) of one update of `n` particles (None: the adaptive count,
    from its largest), and the mean count the updates resampled to."""
    params = ParticleFilterParams(num_particles=n)
    pf = ParticleFilter(params, ActionModel(), make_sensor_model(sensor), np.random.default_rng(0))
    rng = np.random.default_rng(1)
    step = [0]
    counts: list[int] = []

    def cloud():  # a converged cloud around the truth, the odometry 3 cm on: every update moves, weighs, resamples
        count = params.start_particles
        pf.poses = np.array([truth.x, truth.y, truth.theta]) + rng.normal(0, 0.02, (count, 3))
        pf.weights = np.full(count, 1.0 / count)
        pf.odometry = Pose(0.03 * step[0], 0.0, 0.0)
        step[0] += 1

    def update():
        pf.update(Pose(0.03 * step[0], 0.0, 0.0), beams, mapper)
        counts.append(pf.poses.shape[0])

    small = params.start_particles <= 2000
    return best_and_median_us(update, 200 if small else 20, setup=cloud) + (float(np.mean(counts)),)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--log", default="logs/obstacle_slam_10mx10m_5cm.log")
    parser.add_argument("--quick", action="store_true",
                        help="only the default model at 1000, 10000 and the adaptive count, and in situ")
    args = parser.parse_args()
    print(f"{os.cpu_count()} cores, {load()}")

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
    if args.quick:
        variants = variants[:1]
    print("\nTime per filter update (resample + action + sensor + pose estimate), best (median; median CPU time) "
          "of repeats, microseconds")
    header = "| particles | seed (Pi 4, C++) | " + " | ".join(name for name, _ in variants) + " |"
    print(header)
    print("|" + "---|" * (header.count("|") - 1))
    for n in (1000, 10000) if args.quick else COUNTS:
        seed = f"{SEED_US[n]}" if n in SEED_US else f"{SEED_FIT[n]:.0f} (eq. 26 fit)"
        cells = []
        for _, sensor in variants:
            best, median, cpu, _ = filter_update_us(mapper, beams, truth, n, sensor)
            cells.append(f"{best:.0f} ({median:.0f}; CPU {cpu:.0f})")
        print(f"| {n} | {seed} | " + " | ".join(cells) + " |")
    best, median, cpu, mean_count = filter_update_us(mapper, beams, truth, None, field)
    print(f"\nAdaptive count (KLD) from {ParticleFilterParams().kld.max_particles} particles in the same cloud, "
          f"resampled to {mean_count:.0f} on average: {best:.0f} ({median:.0f}; CPU {cpu:.0f})")
    print(f"({load()})")
    print(f"\nIn situ, full SLAM replaying {args.log} (best / median microseconds over the replay)")
    print("| particle count | filter updates | per filter update (CPU median) | per scan (map, filter, beams) | "
          "mean count (min-max) | RMS x / y (m), theta (rad) | replay speed |")
    print("|---|---|---|---|---|---|---|")
    for name, particle_filter in (("fixed 1000", ParticleFilterParams(num_particles=1000)),
                                  ("adaptive (KLD, default)", ParticleFilterParams())):
        r = in_situ(args.log, particle_filter)
        print(f"| {name} | {r['updates']} | {r['update'][0]:.0f} / {r['update'][1]:.0f} ({r['update'][2]:.0f}) | "
              f"{r['scan'][0]:.0f} / {r['scan'][1]:.0f} | {r['mean_count']:.0f} ({r['counts'][0]}-{r['counts'][1]}) | "
              f"{r['rms'][0]:.4f} / {r['rms'][1]:.4f}, {r['rms'][2]:.4f} | {r['speedup']:.0f}x |", flush=True)
    parts = in_situ_parts(args.log, ParticleFilterParams(num_particles=1000))
    print("In situ, fixed 1000, median microseconds of each part (a replay of its own, each part timed): "
          f"resample {parts['resample']:.0f}, action model {parts['predict']:.0f}, likelihood field refresh "
          f"{parts['nearest_points']:.0f}, sensor model and normalisation {parts['weigh']:.0f}, "
          f"estimate {parts['estimate']:.0f}")
    print(f"({load()})")
    if args.quick:
        return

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
