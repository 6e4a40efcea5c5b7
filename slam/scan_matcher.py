"""Scan-to-grid matching: branch-and-bound correlative search over a window, then Gauss-Newton refinement."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mbot.geometry import Pose
from slam import _match_kernels


@dataclass(frozen=True)
class MatcherParams:
    """How a scan is matched to a submap.

    The correlative search scores a pose by the mean over the scan points of exp(-d^2 / 2 sigma^2), d the
    distance from the point's cell centre to the nearest obstacle point, over every shift of whole cells and
    every rotation step (one cell at the farthest point) in the window; the best is refined by Gauss-Newton on
    the points' exact distances to their nearest obstacle points, pulled toward the guess with the prior
    weights (none for loop closures).
    """

    window_m: float = 0.6              # tracking: search +- this around the odometry prediction ...
    window_rad: float = 0.45           # ... and +- this in heading
    sigma_m: float = 0.05              # width of the correlative score
    max_points: int = 200              # scan points matched, spread evenly over the scan
    max_levels: int = 7                # at most 2^(levels - 1) cells per side on the coarsest level
    angle_step_reach_m: float = 8.0    # rotation steps move the farthest point, at most this far, by one cell
    refine_iterations: int = 15
    refine_max_distance_m: float = 0.2 # points farther than this from an obstacle point are outliers ...
    refine_huber_m: float = 0.02       # ... and those farther than this pull less (Huber)
    # tracking pulls toward the odometry's guess (in a corridor nothing else says where along it the robot is):
    search_penalty_per_m2: float = 0.5     # the search's score loses this times the squared shift ...
    search_penalty_per_rad2: float = 1.0   # ... and this times the squared turn from the guess
    prior_weight_per_m2: float = 0.01      # the refinement's pull, per point (1 / m^2) ...
    prior_weight_per_rad2: float = 0.01    # ... and in heading (1 / rad^2)

    def __post_init__(self) -> None:
        if not (self.window_m >= 0 and self.window_rad >= 0 and self.sigma_m > 0 and self.max_points >= 3
                and 1 <= self.max_levels <= 12 and self.refine_iterations >= 0 and self.refine_max_distance_m > 0):
            raise ValueError("matcher needs windows >= 0, sigma_m > 0, max_points >= 3, 1 <= max_levels <= 12")


@dataclass(frozen=True)
class MatchResult:
    """A matched pose in the grid's frame; `score` its correlative score (0..1), `rms_m` the points' rms
    distance to the obstacle points after refinement, `inliers` the share of points within the refinement's
    outlier distance, `constraint` how well the points pin the position in their worst direction against the
    best: the ratio of the eigenvalues of the refinement's 2 x 2 position information (near 0 in a corridor,
    where the scan fits anywhere along it; 1 when every direction is pinned alike)."""

    pose: Pose
    score: float
    rms_m: float
    inliers: float
    constraint: float = 1.0


class MatchGrid:
    """A grid prepared for matching, made from the nearest obstacle point of each cell (cell units, NaN when
    none within reach): per cell the correlative score of its centre and its squared distance to that point
    (the points themselves are not kept: 8 bytes a cell per finished submap); the max-pooled levels of the
    score are made for each search."""

    def __init__(self, nearest: np.ndarray, origin_x_m: float, origin_y_m: float, meters_per_cell: float,
                 sigma_m: float) -> None:
        if nearest.dtype != np.float32 or nearest.ndim != 3 or nearest.shape[2] != 2:
            raise ValueError(f"nearest must be (h, w, 2) float32, got {nearest.dtype} {nearest.shape}")
        self.origin_x_m, self.origin_y_m, self.meters_per_cell = float(origin_x_m), float(origin_y_m), meters_per_cell
        self.score = np.empty(nearest.shape[:2], np.float32)
        self.distance_sq = np.empty(nearest.shape[:2], np.float32)
        _match_kernels.score_grids(nearest, float(meters_per_cell), float(sigma_m), self.score, self.distance_sq)

    @property
    def nbytes(self) -> int:
        return self.score.nbytes + self.distance_sq.nbytes

    def levels(self, depth: int, rows: slice = slice(None), cols: slice = slice(None)) -> np.ndarray:
        """(depth, h, w) over the crop `rows`, `cols` of the grid: level k is the max of the score over the
        2^k x 2^k window starting at each cell (0 beyond the crop)."""
        score = self.score[rows, cols]
        levels = np.empty((depth,) + score.shape, np.float32)
        levels[0] = score
        for k in range(1, depth):
            _match_kernels.pool_level(levels[k - 1], 1 << (k - 1), levels[k])
        return levels


def scan_points(ends: np.ndarray, max_points: int) -> np.ndarray:
    """At most `max_points` of the (n, 2) points `ends`, spread evenly over the scan, as contiguous float64."""
    if ends.shape[0] > max_points:
        ends = ends[np.unique(np.linspace(0, ends.shape[0] - 1, max_points).round().astype(np.int64))]
    return np.ascontiguousarray(ends, np.float64)


def _angle_step(points: np.ndarray, meters_per_cell: float, reach_m: float) -> float:
    """The rotation that moves the farthest point, or one `reach_m` away when that is nearer, by about one
    cell."""
    reach = max(min(float(np.max(np.hypot(points[:, 0], points[:, 1]))), reach_m), 3 * meters_per_cell)
    return math.acos(max(-1.0, 1.0 - meters_per_cell ** 2 / (2 * reach ** 2)))


def _cells(points: np.ndarray, x: float, y: float, thetas: np.ndarray, grid: MatchGrid) -> np.ndarray:
    """(a, n, 2) int32 (column, row) of the points seen from (x, y, thetas[k])."""
    c, s = np.cos(thetas)[:, None], np.sin(thetas)[:, None]
    wx = x + c * points[None, :, 0] - s * points[None, :, 1]
    wy = y + s * points[None, :, 0] + c * points[None, :, 1]
    mpc = grid.meters_per_cell
    cols = np.floor((wx - grid.origin_x_m) / mpc)
    rows = np.floor((wy - grid.origin_y_m) / mpc)
    return np.ascontiguousarray(np.clip(np.stack((cols, rows), axis=2), -2**30, 2**30).astype(np.int32))


def score_at(grid: MatchGrid, points: np.ndarray, pose: Pose) -> float:
    """The correlative score of `points` (scan frame, metres) seen from `pose` (grid frame)."""
    cells = _cells(points, pose.x, pose.y, np.array([pose.theta]), grid)
    return float(_match_kernels.mean_score(grid.score, cells, 0, 0, 0))


def search(grid: MatchGrid, points: np.ndarray, guess: Pose, window_m: float, window_rad: float,
           params: MatcherParams, min_score: float = 0.0, use_prior: bool = True) -> tuple[Pose, float] | None:
    """The best pose of the correlative score within the window around `guess` (branch and bound), less the
    params' penalties for leaving the guess when `use_prior`; None when none scores above `min_score`."""
    if points.ndim != 2 or points.shape[1] != 2 or points.shape[0] == 0:
        raise ValueError(f"points must be (n, 2) with n > 0, got {points.shape}")
    mpc = grid.meters_per_cell
    step = _angle_step(points, mpc, params.angle_step_reach_m)
    n_steps = int(math.ceil(window_rad / step))
    thetas = guess.theta + step * np.arange(-n_steps, n_steps + 1)
    window_cells = int(math.ceil(window_m / mpc))
    depth = max(1, min(params.max_levels, int(math.ceil(math.log2(max(window_cells, 1)))) + 1))
    cells = _cells(points, guess.x, guess.y, thetas, grid)
    # the levels are pooled only over the cells the search can read: the points' box grown by the window
    # (and a top-level box's side beyond it), within the grid
    side = 1 << (depth - 1)
    h, w = grid.score.shape
    c0, r0 = (max(0, int(cells[..., k].min()) - window_cells) for k in (0, 1))
    c1 = min(w, int(cells[..., 0].max()) + window_cells + side)
    r1 = min(h, int(cells[..., 1].max()) + window_cells + side)
    if c0 >= c1 or r0 >= r1:
        return None
    cells -= np.array([c0, r0], np.int32)
    offsets = thetas - guess.theta
    angle_penalties = params.search_penalty_per_rad2 * offsets ** 2 if use_prior else np.zeros_like(offsets)
    shift_penalty = params.search_penalty_per_m2 * mpc ** 2 if use_prior else 0.0
    score, a, dx, dy = _match_kernels.branch_and_bound(grid.levels(depth, slice(r0, r1), slice(c0, c1)), cells,
                                                       window_cells, window_cells, float(min_score),
                                                       angle_penalties, shift_penalty)
    if a < 0:
        return None
    return Pose(guess.x + dx * mpc, guess.y + dy * mpc, float(thetas[a])), float(score)


def refine(grid: MatchGrid, points: np.ndarray, start: Pose, prior: Pose, params: MatcherParams,
           use_prior: bool = True) -> tuple[Pose, float, float, float]:
    """Gauss-Newton from `start` on the points' distances to the obstacle surfaces, pulled toward
    `prior` when `use_prior`; (pose, rms metres, inlier share, eigenvalue ratio of the position information)."""
    weights = (np.array([params.prior_weight_per_m2, params.prior_weight_per_m2, params.prior_weight_per_rad2])
               if use_prior else np.full(3, 1e-6))   # a trace of prior keeps a corridor's system solvable
    prior_theta = start.theta + math.remainder(prior.theta - start.theta, 2 * math.pi)
    information = np.zeros((3, 3))
    x, y, theta, rms, inliers = _match_kernels.refine_pose(
        points, np.array([start.x, start.y, start.theta]), grid.distance_sq, grid.origin_x_m, grid.origin_y_m,
        grid.meters_per_cell, np.array([prior.x, prior.y, prior_theta]), weights, params.refine_max_distance_m,
        params.refine_huber_m, params.refine_iterations, information)
    eigen = np.linalg.eigvalsh(information[:2, :2])
    return Pose(x, y, theta), rms, inliers, float(eigen[0] / eigen[1]) if eigen[1] > 0 else 0.0


def match(grid: MatchGrid, points: np.ndarray, guess: Pose, params: MatcherParams, window_m: float | None = None,
          window_rad: float | None = None, min_score: float = 0.0, use_prior: bool = True) -> MatchResult | None:
    """Search the window around `guess` (default: the params' tracking window), then refine; None when no
    pose scores above `min_score`."""
    found = search(grid, points, guess, params.window_m if window_m is None else window_m,
                   params.window_rad if window_rad is None else window_rad, params, min_score, use_prior)
    if found is None:
        return None
    coarse, _ = found
    pose, rms, inliers, constraint = refine(grid, points, coarse, guess, params, use_prior)
    if not (pose.is_finite() and math.hypot(pose.x - coarse.x, pose.y - coarse.y) <= 2 * grid.meters_per_cell
            and abs(math.remainder(pose.theta - coarse.theta, 2 * math.pi)) <= 0.05):
        pose = coarse  # the refinement ran off (too few points near obstacles): keep the search's pose
    return MatchResult(Pose(pose.x, pose.y, math.remainder(pose.theta, 2 * math.pi)), score_at(grid, points, pose),
                       rms, inliers, constraint)
