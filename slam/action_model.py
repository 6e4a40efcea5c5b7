"""The odometry action model: rotation, translation, rotation with Gaussian noise (seed eqs 16-24)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mbot.geometry import Pose, wrap_angle
from slam import _kernels


@dataclass(frozen=True)
class ActionModelParams:
    """Noise coefficients (seed Table XI): variances proportional to squared rotations and translation."""

    k1: float = 0.01     # rotation variance per squared rotation
    k2: float = 0.005    # rotation variance per squared translation
    k3: float = 0.01     # translation variance per squared translation
    k4: float = 0.001    # translation variance per squared rotation
    # Below this translation the direction of travel is noise: the motion is a turn in place (rot1 = 0).
    min_translation_for_heading_m: float = 0.001

    def __post_init__(self) -> None:
        if min(self.k1, self.k2, self.k3, self.k4) < 0:
            raise ValueError("action model coefficients k1..k4 must be non-negative")


@dataclass(frozen=True)
class Motion:
    """One odometry step as rotation, signed translation (negative when reversing) and rotation."""

    rot1: float
    trans: float
    rot2: float

    @property
    def is_zero(self) -> bool:
        return self.rot1 == 0.0 and self.trans == 0.0 and self.rot2 == 0.0


def decompose(previous: Pose, current: Pose, min_translation_for_heading_m: float = 0.001) -> Motion:
    """The rot1-trans-rot2 motion taking `previous` to `current` (both odometry poses).

    A robot driving backwards moves against its heading: atan2 would give rot1 near pi, so the
    translation is made negative and rot1 turned by pi instead, keeping both rotations small.
    """
    dx, dy = current.x - previous.x, current.y - previous.y
    dtheta = wrap_angle(current.theta - previous.theta)
    trans = math.hypot(dx, dy)
    if trans < min_translation_for_heading_m:
        return Motion(0.0, _signed(trans, dx, dy, previous), dtheta)
    rot1 = wrap_angle(math.atan2(dy, dx) - previous.theta)
    if abs(rot1) > math.pi / 2:
        rot1 = wrap_angle(rot1 - math.pi)
        trans = -trans
    return Motion(rot1, trans, wrap_angle(dtheta - rot1))


def _signed(trans: float, dx: float, dy: float, previous: Pose) -> float:
    """`trans` with the sign of its projection on the heading (a tiny forward or backward creep)."""
    forward = dx * math.cos(previous.theta) + dy * math.sin(previous.theta)
    return trans if forward >= 0 else -trans


class ActionModel:
    """Samples particle motion from odometry; a robot that did not move leaves its particles untouched."""

    def __init__(self, params: ActionModelParams = ActionModelParams()) -> None:
        self.params = params

    def motion(self, previous: Pose, current: Pose) -> Motion:
        return decompose(previous, current, self.params.min_translation_for_heading_m)

    def sigmas(self, motion: Motion) -> tuple[float, float, float]:
        """Standard deviations of rot1, trans and rot2 (seed eqs 16-18)."""
        p = self.params
        r1, t, r2 = motion.rot1 ** 2, motion.trans ** 2, motion.rot2 ** 2
        return (math.sqrt(p.k1 * r1 + p.k2 * t), math.sqrt(p.k3 * t + p.k4 * (r1 + r2)),
                math.sqrt(p.k1 * r2 + p.k2 * t))

    def apply(self, poses: np.ndarray, motion: Motion, rng: np.random.Generator) -> None:
        """Move the particles `poses` ((n, 3) float64, in place) by a noisy sample of `motion` each."""
        if poses.dtype != np.float64 or poses.ndim != 2 or poses.shape[1] != 3:
            raise ValueError(f"poses must be (n, 3) float64, got {poses.dtype} {poses.shape}")
        if motion.is_zero:
            return
        noise = rng.standard_normal((poses.shape[0], 3))
        _kernels.sample_rotation_translation_rotation(poses, motion.rot1, motion.trans, motion.rot2,
                                                      *self.sigmas(motion), noise)
