"""The force cross-check's windows of one axis (``AxisWindows``, for ``safety.cross_check``): running
sums, so that a pair costs the same whatever the windows' lengths, and the arm's range scanned only
when it is asked for.

Pure data structure, no I/O, no clock.

**The windows** (``safety.plausibility``'s checks 1 and 1b), over the pairs since the last ``clear``:
the differences d = F_ft − F_arm over check 1's N samples; while the arm's channel qualifies, their
squares and the tared F/T values over the same N (the free-air test; once qualified they are not read
again until a clear); once qualified, the step check's short window (the newest k differences) and its
baseline (the N before them), both counted from the first pair fed as qualified; and the arm's own
estimates over the longest span a range is taken over (k + N + n_L).

**Running sums.** Each window's sum is kept by adding the value that enters and subtracting the one
that leaves, in that order, exactly as the cross-check always has: the floats are the same, bit for
bit, as before this class existed (a recomputed sum would round differently and could move a
decision at a tolerance's edge by an ulp). Their rounding does not matter here: each add and subtract
rounds by at most half an ulp of the sum (a window of 100 differences of a few N: below 10⁻¹³ N), so
over a 10-minute run of 120,000 samples the error stays below 10⁻⁸ N in a sum and 10⁻¹⁰ N in a mean,
against tolerances of ~1 N; a clear (a tare, a gap in the pairs) starts the sums from 0 again.

**The arm's range on demand.** max − min of the arm's estimates over a span is scanned when asked
for, not kept up to date at every pair. The cross-check asks only when a difference is beyond the
least tolerance (``safety.plausibility.Tolerances``), which an honest run almost never is (in none of
the 9,678 qualified ticks of a default dog run), while running extremes (two monotonic deques per
axis) cost every pair: measured here 357 ns a push against 37 ns for the plain append. The scan is
bounded by the span (123 values at 200 Hz: ~1.5 µs for max and min), so the worst tick stays bounded
too, and it is the same float as ``max(values) − min(values)``: it is that.

The methods write each window out rather than calling a generic window class per value: one call per
axis and pair, not six (this runs in every tick; tests/safety/unit/test_safety_windows.py checks every
window against a brute-force scan).
"""

from __future__ import annotations

import math
from collections import deque
from itertools import islice


class AxisWindows:
    """One axis's windows (module docstring). ``window_samples`` N, ``step_samples`` k,
    ``latency_samples`` n_L (the range spans: N + n_L for check 1, k + N + n_L for check 1b)."""

    __slots__ = (
        "_arm",
        "_base",
        "_count",
        "_d",
        "_ft",
        "_qualified_at",
        "_short",
        "base_sum",
        "d_sum",
        "d_sum_sq",
        "ft_sum",
        "k",
        "n",
        "short_sum",
        "step_span",
        "window_span",
    )

    def __init__(self, window_samples: int, step_samples: int, latency_samples: int) -> None:
        if window_samples < 1 or step_samples < 1 or latency_samples < 0:
            raise ValueError(
                f"windows of {window_samples} and {step_samples} samples, {latency_samples} of latency"
            )
        self.n, self.k = window_samples, step_samples
        self.window_span = window_samples + latency_samples
        self.step_span = step_samples + window_samples + latency_samples
        self._d: deque[float] = deque()
        self._ft: deque[float] = deque()
        self._short: deque[float] = deque()
        self._base: deque[float] = deque()
        self._arm: deque[float] = deque(maxlen=self.step_span)
        self._count = 0
        """Pairs fed since the last clear (the arm stream's next index)."""
        self._qualified_at = 0
        """The arm stream's index of the first pair fed as qualified."""
        self.d_sum = self.d_sum_sq = self.ft_sum = self.short_sum = self.base_sum = 0.0

    def clear(self) -> None:
        self._d.clear()
        self._ft.clear()
        self._short.clear()
        self._base.clear()
        self._arm.clear()
        self._count = self._qualified_at = 0
        self.d_sum = self.d_sum_sq = self.ft_sum = self.short_sum = self.base_sum = 0.0

    def add_qualifying(self, ft_n: float, d_n: float, arm_n: float) -> None:
        """A pair while the arm's channel qualifies: d with its square, the F/T value, the arm's."""
        self._count += 1
        self._arm.append(arm_n)
        d = self._d
        d.append(d_n)
        self.d_sum += d_n
        self.d_sum_sq += d_n * d_n
        ft = self._ft
        ft.append(ft_n)
        self.ft_sum += ft_n
        if len(d) > self.n:
            old = d.popleft()
            self.d_sum -= old
            self.d_sum_sq -= old * old
            self.ft_sum -= ft.popleft()

    def qualified(self) -> None:
        """The channel qualified with the last pair: the step windows start with the next."""
        self._qualified_at = self._count

    def add_qualified(self, d_n: float, arm_n: float) -> None:
        """A pair once qualified: d into check 1's window and the step windows, the arm's value."""
        self._count += 1
        self._arm.append(arm_n)
        d = self._d
        d.append(d_n)
        self.d_sum += d_n
        if len(d) > self.n:
            self.d_sum -= d.popleft()
        short = self._short
        short.append(d_n)
        self.short_sum += d_n
        if len(short) > self.k:
            moved = short.popleft()
            self.short_sum -= moved
            base = self._base
            base.append(moved)
            self.base_sum += moved
            if len(base) > self.n:
                self.base_sum -= base.popleft()

    @property
    def window_full(self) -> bool:
        """Check 1's window holds N differences."""
        return len(self._d) >= self.n

    @property
    def mean_n(self) -> float:
        """Check 1's mean difference (over the differences so far, N once full)."""
        return self.d_sum / len(self._d)

    @property
    def std_n(self) -> float:
        """The differences' std over check 1's window (only while qualifying: the squares are kept
        only then)."""
        n = len(self._d)
        return math.sqrt(max(0.0, self.d_sum_sq / n - (self.d_sum / n) ** 2))

    @property
    def ft_mean_n(self) -> float:
        """The F/T values' mean over check 1's window (only while qualifying)."""
        return self.ft_sum / len(self._ft)

    @property
    def step_full(self) -> bool:
        """Both step windows are full (k + N pairs fed as qualified)."""
        return len(self._base) >= self.n

    @property
    def step_n(self) -> float:
        """The short window's mean difference less the baseline's (both full)."""
        return self.short_sum / len(self._short) - self.base_sum / len(self._base)

    def window_arm_range_n(self) -> float:
        """max − min of the arm's estimates over check 1's window and the n_L pairs before it (those
        fed so far, when fewer)."""
        return self._arm_range_since(self._count - self.window_span)

    def step_arm_range_n(self) -> float:
        """max − min of the arm's estimates over the step windows and the n_L pairs before them,
        counted from the first pair fed as qualified."""
        return self._arm_range_since(max(self._qualified_at, self._count - self.step_span))

    def _arm_range_since(self, start: int) -> float:
        arm = self._arm
        skip = start - (self._count - len(arm))
        if skip <= 0:
            return max(arm) - min(arm)
        return max(islice(arm, skip, None)) - min(islice(arm, skip, None))
