"""Checks shared by the exploration parameter groups: fields that must be finite and positive, or >= 0."""

from __future__ import annotations

import math


def require_positive(params: object, *names: str) -> None:
    """ValueError unless every named field of `params` is a finite number > 0."""
    for name in names:
        value = getattr(params, name)
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive finite number, got {value}")


def require_non_negative(params: object, *names: str) -> None:
    """ValueError unless every named field of `params` is a finite number >= 0."""
    for name in names:
        value = getattr(params, name)
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be a finite number >= 0, got {value}")


def require_at_least_one(params: object, *names: str) -> None:
    """ValueError unless every named (integer) field of `params` is at least 1."""
    for name in names:
        if getattr(params, name) < 1:
            raise ValueError(f"{name} must be at least 1, got {getattr(params, name)}")
