"""The cross-check's windows of one axis (``safety.windows.AxisWindows``) against a brute-force scan of
the same values: every mean, std, step and range is the one of the window it names, across clears,
qualifications and ties."""

from __future__ import annotations

import math
import random
import statistics

import pytest

from safety.windows import AxisWindows


def _value(rng: random.Random, level: float) -> float:
    """Random data with monotone runs, plateaus and exact ties, and a few steps of hundreds of N."""
    kind = rng.random()
    if kind < 0.2:
        return level + rng.uniform(0.0, 1.0)
    if kind < 0.4:
        return level - rng.uniform(0.0, 1.0)
    if kind < 0.5:
        return float(rng.randint(-3, 3))
    if kind < 0.52:
        return rng.choice([-800.0, 800.0, -0.0, 0.0])
    return level + rng.gauss(0.0, 0.5) if kind > 0.8 else level


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize(("n", "k", "latency"), [(100, 20, 3), (5, 2, 0), (1, 1, 1), (10, 20, 4)])
def test_every_window_is_the_scanned_window(seed: int, n: int, k: int, latency: int) -> None:
    rng = random.Random(seed)
    windows = AxisWindows(n, k, latency)
    ds: list[float] = []
    fts: list[float] = []
    arms: list[float] = []
    qualified_at: int | None = None
    level = 0.0
    for _ in range(1500):
        u = rng.random()
        if u < 0.004:
            windows.clear()
            ds, fts, arms, qualified_at = [], [], [], None
        elif qualified_at is None and u < 0.02 and ds:
            windows.qualified()
            qualified_at = len(arms)
        level = _value(rng, level)
        ft, arm = level + rng.gauss(0.0, 0.02), level + rng.gauss(0.0, 0.5)
        d = ft - arm
        if qualified_at is None:
            windows.add_qualifying(ft, d, arm)
            fts.append(ft)
        else:
            windows.add_qualified(d, arm)
        ds.append(d)
        arms.append(arm)

        last = ds[-n:]
        assert windows.window_full == (len(ds) >= n)
        assert windows.mean_n == pytest.approx(statistics.fmean(last), abs=1e-9)
        if qualified_at is None:
            assert windows.ft_mean_n == pytest.approx(statistics.fmean(fts[-n:]), abs=1e-9)
            # E[x²] − E[x]²: its rounding is of the squares' scale (800² here), not of the variance's.
            assert windows.std_n**2 == pytest.approx(statistics.pvariance(last), abs=1e-6)
        # The ranges are exact: the same floats as a scan of the span.
        span = arms[-(n + latency) :]
        assert windows.window_arm_range_n() == max(span) - min(span)
        if qualified_at is not None:
            fed = ds[qualified_at:]
            assert windows.step_full == (len(fed) >= k + n)
            if windows.step_full:
                short, base = fed[-k:], fed[-k - n : -k]
                step = statistics.fmean(short) - statistics.fmean(base)
                assert windows.step_n == pytest.approx(step, abs=1e-9)
                span = arms[qualified_at:][-(k + n + latency) :]
                assert windows.step_arm_range_n() == max(span) - min(span)


def test_the_sums_are_the_running_sums_of_the_cross_check() -> None:
    """Bit for bit what the cross-check always computed: add what enters, then subtract what leaves
    (a recomputed sum would round differently; the decisions at a tolerance's edge depend on it)."""
    rng = random.Random(7)
    windows = AxisWindows(4, 2, 1)
    total = 0.0
    values: list[float] = []
    for _ in range(200):
        d = rng.uniform(-5.0, 5.0) * 10.0 ** rng.randint(-3, 3)
        windows.add_qualifying(0.0, d, 0.0)
        values.append(d)
        total += d
        if len(values) > 4:
            total -= values.pop(0)
        assert windows.d_sum == total
        assert math.isfinite(windows.std_n)


def test_windows_must_hold_samples() -> None:
    with pytest.raises(ValueError):
        AxisWindows(0, 20, 3)
    with pytest.raises(ValueError):
        AxisWindows(100, 0, 3)
    with pytest.raises(ValueError):
        AxisWindows(100, 20, -1)
