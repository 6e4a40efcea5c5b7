"""Statistics of a weighted particle set: its spread, and pose estimates that cope with mostly wrong particles."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slam import _kernels


@dataclass(frozen=True)
class Spread:
    """How far a weighted particle set is spread: rms distance of the particles from their weighted mean
    position (metres), and the circular standard deviation of their headings, sqrt(-2 ln R) for the mean
    resultant length R (radians; about 2.9 for 1000 uniform headings, at most 7.4: R is floored at 1e-12)."""

    position_m: float
    heading_rad: float


def _check(poses: np.ndarray, weights: np.ndarray) -> None:
    if poses.ndim != 2 or poses.shape[1] != 3 or weights.shape != (poses.shape[0],) or poses.shape[0] < 1:
        raise ValueError(f"need poses (n, 3) and weights (n,) with n >= 1, got {poses.shape} and {weights.shape}")


def _circular_std(headings: np.ndarray, w: np.ndarray) -> float:
    resultant = math.hypot(float(w @ np.cos(headings)), float(w @ np.sin(headings)))
    return math.sqrt(-2.0 * math.log(min(1.0, max(resultant, 1e-12))))


def _nearest_share(deviation: np.ndarray, w: np.ndarray, share: float) -> np.ndarray:
    """Weights of the particles nearest by `deviation` that hold `share` of the weight, renormalised (a
    particle straddling the cut counts in full); the others get 0."""
    order = np.argsort(deviation, kind="stable")
    before = np.cumsum(w[order]) - w[order]   # weight of the particles nearer than each one
    kept = np.zeros_like(w)
    kept[order] = np.where(before < share, w[order], 0.0)
    return kept / kept.sum()


def spread(poses: np.ndarray, weights: np.ndarray, outlier_share: float = 0.0) -> Spread:
    """The spread of particles `poses` ((n, 3)) with non-negative `weights` ((n,), any positive sum).

    With `outlier_share` > 0 the particles farthest from the mean, holding that share of the weight, are
    left out (positions and headings each by their own deviation): a thousandth of the weight on a
    look-alike place 3 m away adds 0.1 m to the rms spread of a set that otherwise agrees to a centimetre.
    """
    _check(poses, weights)
    if not 0 <= outlier_share < 1:
        raise ValueError(f"outlier_share must lie in [0, 1), got {outlier_share}")
    w = weights / weights.sum()
    mx, my = float(w @ poses[:, 0]), float(w @ poses[:, 1])
    squared = (poses[:, 0] - mx) ** 2 + (poses[:, 1] - my) ** 2
    heading_w = w
    if outlier_share > 0:
        mean_heading = math.atan2(float(w @ np.sin(poses[:, 2])), float(w @ np.cos(poses[:, 2])))
        turn = np.abs(np.remainder(poses[:, 2] - mean_heading + math.pi, 2 * math.pi) - math.pi)
        heading_w = _nearest_share(turn, w, 1.0 - outlier_share)
        w = _nearest_share(squared, w, 1.0 - outlier_share)
        mx, my = float(w @ poses[:, 0]), float(w @ poses[:, 1])
        squared = (poses[:, 0] - mx) ** 2 + (poses[:, 1] - my) ** 2
    return Spread(math.sqrt(max(0.0, float(w @ squared))), _circular_std(poses[:, 2], heading_w))


def mean_of_best(poses: np.ndarray, weights: np.ndarray, fraction: float) -> tuple[float, float, float]:
    """Weighted mean position and circular mean heading of the best `fraction` (0..1] of the particles by
    weight (the seed's global-localization estimate uses the best 20%)."""
    _check(poses, weights)
    if not 0 < fraction <= 1:
        raise ValueError(f"fraction must lie in (0, 1], got {fraction}")
    if fraction < 1.0:
        k = max(1, math.ceil(fraction * weights.shape[0]))
        best = np.argpartition(-weights, k - 1)[:k]
        poses, weights = np.ascontiguousarray(poses[best]), np.ascontiguousarray(weights[best])
    x, y, theta = _kernels.weighted_mean_pose(np.ascontiguousarray(poses, np.float64),
                                              np.ascontiguousarray(weights, np.float64))
    return float(x), float(y), float(theta)


def _near(poses: np.ndarray, centres: np.ndarray, radius_m: float, radius_rad: float) -> np.ndarray:
    """(k, n) mask: particle i lies within radius_m and radius_rad of centre c."""
    dx = poses[None, :, 0] - centres[:, None, 0]
    dy = poses[None, :, 1] - centres[:, None, 1]
    dtheta = np.remainder(poses[None, :, 2] - centres[:, None, 2] + math.pi, 2 * math.pi) - math.pi
    return (dx * dx + dy * dy <= radius_m * radius_m) & (np.abs(dtheta) <= radius_rad)


def densest_cluster(poses: np.ndarray, weights: np.ndarray, radius_m: float, radius_rad: float,
                    candidates: int) -> tuple[tuple[float, float, float], float]:
    """The pose of the heaviest cluster of particles and the share of the total weight it holds.

    The possible cluster centres are the heaviest particle and `candidates` particles drawn by weight
    (low-variance, so deterministic: where the weight is, not only where the heaviest few are); a centre's
    cluster is every particle within `radius_m` and `radius_rad` of it. The centre whose cluster weighs most
    wins (ties: the first drawn), and the estimate is the weighted mean of its cluster, re-centred once on
    that mean. So a few heavy particles in a wrong place lose to a crowd of good ones, and particles in
    other places never pull the estimate between two hypotheses, as a plain mean does.
    """
    _check(poses, weights)
    if not (radius_m > 0 and radius_rad > 0 and candidates >= 1):
        raise ValueError("cluster radii must be positive and candidates at least 1")
    w = weights / weights.sum()
    drawn = np.minimum(np.searchsorted(np.cumsum(w), (0.5 + np.arange(candidates)) / candidates), w.shape[0] - 1)
    centres = np.concatenate(([int(np.argmax(w))], drawn))
    masses = _near(poses, poses[centres], radius_m, radius_rad) @ w
    centre = poses[centres[int(np.argmax(masses))]]
    for _ in range(2):  # the centre particle's cluster, then the cluster around that cluster's mean
        members = _near(poses, centre[None, :], radius_m, radius_rad)[0]
        if not members.any():  # the mean of a cluster with a hole in the middle: keep the centre
            break
        centre = np.array(_kernels.weighted_mean_pose(np.ascontiguousarray(poses[members]),
                                                      np.ascontiguousarray(w[members])))
    members = _near(poses, centre[None, :], radius_m, radius_rad)[0]
    share = float(w[members].sum())
    return (float(centre[0]), float(centre[1]), float(centre[2])), share
