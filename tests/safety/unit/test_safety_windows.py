"""The cross-check's incremental windows (``safety.windows``) against a brute-force scan of the same
values: the running extremes are exact, for the whole window and for any suffix of it, across clears
and ties; the running sums are the window's sums; the step windows' means are the brute-force means."""

from __future__ import annotations

import math
import random
import statistics

import pytest

from safety.windows import SlidingRange, SlidingSum, StepSums


def _values(rng: random.Random, count: int) -> list[float]:
    """Random data with long monotone runs, plateaus and exact ties (the cases a monotonic deque can
    get wrong), and a few steps of hundreds of N."""
    out: list[float] = []
    level = 0.0
    for _ in range(count):
        kind = rng.random()
        if kind < 0.2:
            level += rng.uniform(0.0, 1.0)  # rising runs
        elif kind < 0.4:
            level -= rng.uniform(0.0, 1.0)  # falling runs
        elif kind < 0.5:
            level = float(rng.randint(-3, 3))  # exact ties, ±0 among them
        elif kind < 0.52:
            level = rng.choice([-800.0, 800.0, -0.0, 0.0])
        out.append(level if kind < 0.6 else level + rng.gauss(0.0, 0.5))
    return out


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("capacity", [1, 2, 3, 23, 123])
def test_the_running_range_is_the_scanned_range_of_every_suffix(seed: int, capacity: int) -> None:
    rng = random.Random(seed * 1000 + capacity)
    window = SlidingRange(capacity)
    pushed: list[float] = []
    for value in _values(rng, 2000):
        if rng.random() < 0.005:
            window.clear()
            pushed.clear()
        window.push(value)
        pushed.append(value)
        assert window.count == len(pushed)
        last = pushed[-capacity:]
        assert window.range_of_last(capacity) == max(last) - min(last)
        n = rng.randint(1, capacity)
        assert window.range_of_last(n) == max(pushed[-n:]) - min(pushed[-n:])
        # A suffix by its start index, as the step check asks (indices count from the last clear).
        start = rng.randint(max(0, len(pushed) - capacity), len(pushed) - 1)
        suffix = pushed[start:]
        assert window.range_since(start) == max(suffix) - min(suffix)


def test_a_range_of_nothing_is_refused() -> None:
    window = SlidingRange(5)
    with pytest.raises(ValueError):
        window.range_since(0)
    window.push(1.0)
    with pytest.raises(ValueError):
        window.range_since(1)
    with pytest.raises(ValueError):
        SlidingRange(0)


def test_the_running_range_holds_only_the_candidates() -> None:
    """Each value enters and leaves once: after a falling run the max deque holds the run, after a
    rising one only its last value (so a push costs O(1) amortised, not the window's length)."""
    window = SlidingRange(100)
    for k in range(50):
        window.push(float(k))
    assert len(window._high) == 1 and len(window._low) == 50
    for k in range(50):
        window.push(-float(k))
    assert len(window._low) == 1


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("size", [1, 7, 100])
def test_the_running_sums_are_the_windows_sums(seed: int, size: int) -> None:
    rng = random.Random(seed)
    full, sum_only = SlidingSum(size), SlidingSum(size)
    values: list[float] = []
    for value in _values(rng, 3000):
        if rng.random() < 0.003:
            full.clear()
            sum_only.clear()
            values.clear()
        full.add(value)
        sum_only.add_sum_only(value)
        values.append(value)
        last = values[-size:]
        assert len(full) == len(last) and full.full == (len(values) >= size)
        # The two forms keep the same sum, bit for bit; against the exact sum, within rounding.
        assert sum_only.sum == full.sum
        assert full.sum == pytest.approx(math.fsum(last), abs=1e-9)
        assert full.mean == pytest.approx(statistics.fmean(last), abs=1e-9)
        # The variance as E[x²] − E[x]²: its rounding is of the squares' scale (800² here), not of
        # the variance's (the std of one value is 0 ± a few 10⁻⁶).
        assert full.std**2 == pytest.approx(statistics.pvariance(last), abs=1e-6)


@pytest.mark.parametrize("seed", range(4))
def test_the_step_windows_are_the_last_k_and_the_n_before(seed: int) -> None:
    rng = random.Random(seed)
    k, n = 20, 100
    steps = StepSums(k, n)
    values: list[float] = []
    for value in _values(rng, 2000):
        if rng.random() < 0.002:
            steps.clear()
            values.clear()
        steps.add(value)
        values.append(value)
        assert steps.full == (len(values) >= k + n)
        if steps.full:
            short, base = values[-k:], values[-k - n : -k]
            expected = statistics.fmean(short) - statistics.fmean(base)
            assert steps.step == pytest.approx(expected, abs=1e-9)
