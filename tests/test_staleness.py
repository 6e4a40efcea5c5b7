"""The staleness limit kept incrementally: the same limits as numpy's percentile over the window, message by
message, on random arrival times."""

from __future__ import annotations

import numpy as np
import pytest

from mbot.staleness import Staleness, StalenessParams, sorted_percentile


def reference_limit_s(intervals_us: list[int], params: StalenessParams) -> float:
    """The limit worked out afresh: numpy's percentile over the last `window` intervals."""
    if params.limit_s is not None:
        return params.limit_s
    window = intervals_us[-params.window:]
    if not window:
        return params.floor_s
    longer_s = float(np.percentile(np.array(window, float), params.longer_percentile)) / 1e6
    return max(params.floor_s, params.periods * longer_s)


@pytest.mark.parametrize("seed", range(8))
def test_sorted_percentile_is_numpys_percentile(seed):
    rng = np.random.default_rng(seed)
    for _ in range(300):
        values = sorted(rng.integers(0, [2, 50, 10**6, 10**12][rng.integers(4)], rng.integers(1, 130)).tolist())
        q = float(rng.choice([0.0, 50.0, 90.0, 99.0, 100.0, rng.uniform(0, 100)]))
        assert sorted_percentile(values, q) == float(np.percentile(np.array(values, float), q))


@pytest.mark.parametrize("seed", range(6))
def test_the_limit_equals_the_percentile_over_the_window_at_every_message(seed):
    rng = np.random.default_rng(seed)
    params = StalenessParams(floor_s=float(rng.choice([0.01, 0.5, 1.0])), periods=float(rng.uniform(1, 6)),
                             window=int(rng.choice([1, 2, 7, 100])),
                             longer_percentile=float(rng.choice([90.0, 50.0, 100.0, rng.uniform(0, 100)])))
    staleness = Staleness(params)
    now_us, last_us, intervals = 0, None, []
    for _ in range(600):
        # steady, bursty, outages, repeated and backwards stamps (which add no interval)
        step = int(rng.choice([rng.integers(90_000, 110_000), rng.integers(0, 3), rng.integers(10**6, 5 * 10**6),
                               -int(rng.integers(0, 1000)), 100_000]))
        now_us += step
        staleness.heard(now_us)
        if last_us is not None and now_us > last_us:
            intervals.append(now_us - last_us)
        last_us = now_us
        assert staleness.limit_s == reference_limit_s(intervals, params)
        assert staleness.stale(now_us + 1_500_000) == (1.5 > reference_limit_s(intervals, params))


def test_a_fixed_limit_and_no_interval_yet():
    assert Staleness(StalenessParams(limit_s=0.3)).limit_s == 0.3
    fresh = Staleness(StalenessParams(floor_s=2.0))
    assert fresh.limit_s == 2.0
    fresh.heard(5)
    assert fresh.limit_s == 2.0 and fresh.age_s(1_000_005) == 1.0
    with pytest.raises(ValueError):
        StalenessParams(longer_percentile=101.0)
