"""Sliding windows for the force cross-check (``safety.plausibility``), kept incrementally so that a
tick costs the same whatever the windows' lengths: running sums and running extremes.

Pure data structures, no I/O, no clock.

**Running sums** (``SlidingSum``, ``StepSums``). Each keeps the sum of the values in its window by adding
the value that enters and subtracting the one that leaves, in that order, exactly as the cross-check
has always done: the floats are the same, bit for bit, as before these classes existed (a recomputed
sum would round differently and could move a decision at a tolerance's edge by one ulp). The rounding
of a running sum does not grow without bound in a way that matters here: each add and subtract rounds
by at most half an ulp of the sum's magnitude (a few N: ~10⁻¹⁵ N), and a window is cleared whenever the
pairs stop (a tare, a non-finite sample), so over a 10-minute run of 120,000 samples the accumulated
error stays below ~10⁻¹⁰ N against tolerances of ~1 N.

**Running extremes** (``SlidingRange``). The range (max − min) of the last values, from two monotonic
deques: the max deque holds the (index, value) of every value that is larger than every later one (a
value that a later, not smaller, one follows can never again be a window's max), so its values fall
from front to back and its front is the max of the whole window; the min deque likewise. Each value
enters and leaves each deque once: O(1) amortised per push, however long the window. The max over a
shorter suffix of the window (the values from index ``start`` on) is the first entry whose index is at
least ``start``: the last index at which that suffix's max occurs is in the deque (nothing after it
is as large), and no entry between ``start`` and it can be (it would be larger than the max). So one
structure answers both windows of the cross-check (its N + n_L samples and the step check's
k + N + n_L). The values are the inputs themselves, so the range is the same float as
``max(values) − min(values)`` (a tie between 0.0 and −0.0 may keep the other zero; the range is then
±0 either way, and it is only ever added to a positive swing).
"""

from __future__ import annotations

import math
from collections import deque


class SlidingSum:
    """The sum (and optionally the sum of squares) of the last ``size`` values.

    ``add`` keeps both sums; ``add_sum_only`` keeps the sum alone (the sum of squares is then stale
    until ``clear``: a caller that needs ``std`` again must have cleared the window since).
    """

    __slots__ = ("_values", "size", "sum", "sum_sq")

    def __init__(self, size: int) -> None:
        self.size = size
        self._values: deque[float] = deque()
        self.sum = 0.0
        self.sum_sq = 0.0

    def add(self, value: float) -> None:
        values = self._values
        values.append(value)
        self.sum += value
        self.sum_sq += value * value
        if len(values) > self.size:
            old = values.popleft()
            self.sum -= old
            self.sum_sq -= old * old

    def add_sum_only(self, value: float) -> None:
        values = self._values
        values.append(value)
        self.sum += value
        if len(values) > self.size:
            self.sum -= values.popleft()

    def clear(self) -> None:
        self._values.clear()
        self.sum = self.sum_sq = 0.0

    def __len__(self) -> int:
        return len(self._values)

    @property
    def full(self) -> bool:
        return len(self._values) >= self.size

    @property
    def mean(self) -> float:
        return self.sum / len(self._values)

    @property
    def std(self) -> float:
        n = len(self._values)
        return math.sqrt(max(0.0, self.sum_sq / n - (self.sum / n) ** 2))


class StepSums:
    """The step check's two windows over one stream: the newest ``short_size`` values (the short
    window) and the ``base_size`` before them (the baseline), with their running sums."""

    __slots__ = ("_base", "_short", "base_size", "base_sum", "short_size", "short_sum")

    def __init__(self, short_size: int, base_size: int) -> None:
        self.short_size, self.base_size = short_size, base_size
        self._short: deque[float] = deque()
        self._base: deque[float] = deque()
        self.short_sum = self.base_sum = 0.0

    def add(self, value: float) -> None:
        short = self._short
        short.append(value)
        self.short_sum += value
        if len(short) > self.short_size:
            moved = short.popleft()
            self.short_sum -= moved
            base = self._base
            base.append(moved)
            self.base_sum += moved
            if len(base) > self.base_size:
                self.base_sum -= base.popleft()

    def clear(self) -> None:
        self._short.clear()
        self._base.clear()
        self.short_sum = self.base_sum = 0.0

    @property
    def full(self) -> bool:
        return len(self._base) >= self.base_size and len(self._short) >= self.short_size

    @property
    def step(self) -> float:
        """The short window's mean less the baseline's (both full: see ``full``)."""
        return self.short_sum / len(self._short) - self.base_sum / len(self._base)


class SlidingRange:
    """max − min of the last ``capacity`` values pushed, or of a shorter suffix of them (module
    docstring: two monotonic deques, O(1) amortised per push). Values must not be NaN."""

    __slots__ = ("_count", "_high", "_low", "capacity")

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"a window holds at least one value, got {capacity}")
        self.capacity = capacity
        self._count = 0
        self._high: deque[tuple[int, float]] = deque()
        self._low: deque[tuple[int, float]] = deque()

    @property
    def count(self) -> int:
        """How many values were pushed since the last ``clear`` (the next value's index)."""
        return self._count

    def push(self, value: float) -> None:
        i = self._count
        self._count = i + 1
        expired = i - self.capacity
        high = self._high
        while high and high[-1][1] <= value:
            high.pop()
        high.append((i, value))
        if high[0][0] <= expired:
            high.popleft()
        low = self._low
        while low and low[-1][1] >= value:
            low.pop()
        low.append((i, value))
        if low[0][0] <= expired:
            low.popleft()

    def clear(self) -> None:
        self._count = 0
        self._high.clear()
        self._low.clear()

    def range_since(self, start: int) -> float:
        """max − min of the values with index ≥ ``start`` (clamped to the last ``capacity``); at least
        one value must have been pushed, and ``start`` must not be past the newest."""
        if not self._count or start >= self._count:
            raise ValueError(f"no values from index {start} on ({self._count} pushed)")
        high = low = math.nan
        for index, high in self._high:  # noqa: B007 (the loop's last value is the answer)
            if index >= start:
                break
        for index, low in self._low:  # noqa: B007
            if index >= start:
                break
        return high - low

    def range_of_last(self, n: int) -> float:
        """max − min of the last ``n`` values (all of them when fewer were pushed; n ≤ capacity)."""
        return self.range_since(self._count - n)
