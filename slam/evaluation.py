"""Judging a SLAM run: RMS error against the true pose (seed Table XIII), TUM trajectories, the Fig. 15 plot."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mbot.geometry import Pose, compose, relative_pose
from mbot.grid import OccupancyGrid


def as_array(poses: Sequence[Pose]) -> np.ndarray:
    """(n, 4) array of utime, x, y, theta."""
    return np.array([(p.utime, p.x, p.y, p.theta) for p in poses], np.float64).reshape(-1, 4)


def interpolate_track(track: np.ndarray, utimes: np.ndarray) -> np.ndarray:
    """(m, 3) poses of `track` ((n, 4) utime, x, y, theta, in time order) at `utimes`; headings unwrapped."""
    theta = np.unwrap(track[:, 3])
    x = np.interp(utimes, track[:, 0], track[:, 1])
    y = np.interp(utimes, track[:, 0], track[:, 2])
    t = np.interp(utimes, track[:, 0], theta)
    return np.column_stack((x, y, np.remainder(t + np.pi, 2 * np.pi) - np.pi))


class Recording:
    """A SLAM run kept for judging: every estimate, the pose source's pose at each scan moved to start where
    SLAM did (dead reckoning, for the plot), and every true pose."""

    def __init__(self) -> None:
        self.trajectory: list[Pose] = []
        self.dead_reckoning: list[Pose] = []
        self.truth: list[Pose] = []
        self._first_source: Pose | None = None

    def add_estimate(self, estimate: Pose, source_pose: Pose) -> None:
        """The estimate for a scan and the source's pose it was made from."""
        self.trajectory.append(estimate)
        if self._first_source is None:
            self._first_source = source_pose
        self.dead_reckoning.append(compose(self.trajectory[0], relative_pose(self._first_source, source_pose),
                                           estimate.utime))


@dataclass(frozen=True)
class TrackErrors:
    """Errors of an estimated trajectory against the truth, at the estimate's times inside the truth's span."""

    utimes: np.ndarray        # (m,)
    errors: np.ndarray        # (m, 3): x, y (m) and heading (rad, wrapped)

    @property
    def rms(self) -> tuple[float, float, float]:
        if self.errors.size == 0:
            return (float("nan"),) * 3
        return tuple(float(v) for v in np.sqrt(np.mean(self.errors ** 2, axis=0)))  # type: ignore[return-value]

    @property
    def mean_rms(self) -> float:
        return float(np.mean(self.rms))

    def table(self) -> str:
        """The figures as in seed Table XIII."""
        rx, ry, rt = self.rms
        return (f"RMS error in x      {rx:.4f} m\nRMS error in y      {ry:.4f} m\n"
                f"RMS error in theta  {rt:.4f} rad\nMean RMS error      {self.mean_rms:.4f}\n"
                f"({self.utimes.size} poses)")


def track_errors(estimate: Sequence[Pose], truth: Sequence[Pose]) -> TrackErrors:
    """Errors of `estimate` against `truth` interpolated at each estimated pose's time."""
    est, true = as_array(estimate), as_array(truth)
    if est.shape[0] == 0 or true.shape[0] < 2:
        return TrackErrors(np.zeros(0), np.zeros((0, 3)))
    inside = (est[:, 0] >= true[0, 0]) & (est[:, 0] <= true[-1, 0])
    est = est[inside]
    reference = interpolate_track(true, est[:, 0])
    errors = est[:, 1:] - reference
    errors[:, 2] = np.remainder(errors[:, 2] + np.pi, 2 * np.pi) - np.pi
    return TrackErrors(est[:, 0].astype(np.int64), errors)


def write_tum(path: str | Path, poses: Sequence[Pose]) -> None:
    """TUM trajectory text (`timestamp x y z qx qy qz qw`, seconds), as `evo` reads it."""
    lines = [f"{p.utime / 1e6:.6f} {p.x:.6f} {p.y:.6f} 0 0 0 {np.sin(p.theta / 2):.9f} {np.cos(p.theta / 2):.9f}\n"
             for p in poses]
    Path(path).write_text("".join(lines))


def plot_against_truth(path: str | Path, estimate: Sequence[Pose], truth: Sequence[Pose],
                       grid: OccupancyGrid | None = None, odometry: Sequence[Pose] = (),
                       title: str = "SLAM pose vs. true pose") -> None:
    """Seed Figs. 14 and 15 as a PNG: SLAM, true and (when given, started at the same pose) odometry
    trajectories over the map, and SLAM's errors in x, y and theta over time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mbot.maps.image import grey_levels

    est, true = as_array(estimate), as_array(truth)
    errs = track_errors(estimate, truth)
    fig, (ax, ax_err) = plt.subplots(1, 2, figsize=(13, 5.5), gridspec_kw={"width_ratios": [1.1, 1]})
    if grid is not None:
        extent = (grid.origin_x_m, grid.origin_x_m + grid.width_m, grid.origin_y_m, grid.origin_y_m + grid.height_m)
        ax.imshow(grey_levels(grid.cells), cmap="gray", vmin=0, vmax=1, origin="lower", extent=extent)
    ax.plot(true[:, 1], true[:, 2], "-", color="tab:green", lw=2.5, alpha=0.8, label="true pose")
    if len(odometry):
        odo = as_array(odometry)
        ax.plot(odo[:, 1], odo[:, 2], "--", color="tab:orange", lw=1.0, label="odometry")
    ax.plot(est[:, 1], est[:, 2], "-", color="tab:red", lw=1.0, label="SLAM pose")
    if est.shape[0]:
        ax.plot(est[0, 1], est[0, 2], "o", color="tab:blue", label="start")
    xy = np.vstack((true[:, 1:3], est[:, 1:3], np.zeros((1, 2)) if true.size + est.size == 0 else np.zeros((0, 2))))
    if grid is not None and grid.known().any():  # the whole mapped area
        rows, cols = np.nonzero(grid.known())
        corners = [grid.cell_center(int(cols.min()), int(rows.min())), grid.cell_center(int(cols.max()), int(rows.max()))]
        xy = np.vstack((xy, corners))
    pad = 0.3
    ax.set_xlim(xy[:, 0].min() - pad, xy[:, 0].max() + pad)
    ax.set_ylim(xy[:, 1].min() - pad, xy[:, 1].max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    ax.legend(loc="best")
    if errs.utimes.size:
        t = (errs.utimes - errs.utimes[0]) / 1e6
        rx, ry, rt = errs.rms
        ax_err.plot(t, errs.errors[:, 0] * 100, label=f"x (RMS {rx * 100:.1f} cm)")
        ax_err.plot(t, errs.errors[:, 1] * 100, label=f"y (RMS {ry * 100:.1f} cm)")
        ax_err.plot(t, np.degrees(errs.errors[:, 2]), label=f"theta (RMS {np.degrees(rt):.2f} deg)")
    ax_err.axhline(0, color="k", lw=0.5)
    ax_err.set_xlabel("time (s)")
    ax_err.set_ylabel("error (cm, deg)")
    ax_err.set_title("SLAM pose minus true pose")
    ax_err.legend(loc="best")
    ax_err.grid(alpha=0.3)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(str(path), dpi=110)
    plt.close(fig)
