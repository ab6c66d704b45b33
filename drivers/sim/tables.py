"""Piecewise tables along one axis, evaluated with ``bisect`` on Python floats (no numpy per call).

``PiecewiseLinear`` interpolates between its points and holds the end values outside them (clamped
ends), which is how the scenario contract defines thickness, surface and stiffness tables.
``PiecewiseConstant`` is a step function over half-open intervals ``[start, end)``; hard spots use it.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Sequence
from itertools import pairwise


class PiecewiseLinear:
    """y(x) through ``points`` (strictly increasing x), linear in between, the end value beyond an end."""

    __slots__ = ("_slopes", "_xs", "_ys")

    def __init__(self, points: Sequence[tuple[float, float]]) -> None:
        if not points:
            raise ValueError("a table needs at least one (x, y) point")
        xs = [float(p[0]) for p in points]
        ys = [float(p[1]) for p in points]
        if any(b <= a for a, b in pairwise(xs)):
            raise ValueError(f"table x values must be strictly increasing, got {xs}")
        self._xs = xs
        self._ys = ys
        # Slopes are precomputed so that a lookup is one bisect, one multiply and one add.
        self._slopes = [(ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i]) for i in range(len(xs) - 1)]

    def __call__(self, x: float) -> float:
        """The table's value at ``x``."""
        xs = self._xs
        i = bisect_right(xs, x)
        if i == 0:
            return self._ys[0]
        if i == len(xs):
            return self._ys[-1]
        return self._ys[i - 1] + self._slopes[i - 1] * (x - xs[i - 1])


class PiecewiseConstant:
    """A step function: ``value`` on ``[start, end)`` of each interval, ``default`` elsewhere.

    Overlapping intervals multiply (two hard spots over the same stretch compound), which is why the
    constructor takes factors rather than values to add.
    """

    __slots__ = ("_edges", "_values")

    def __init__(self, intervals: Sequence[tuple[float, float, float]], default: float = 1.0) -> None:
        for start, end, _ in intervals:
            if not end > start:
                raise ValueError(f"interval [{start}, {end}) must end after it starts")
        edges = sorted({float(e) for start, end, _ in intervals for e in (start, end)})
        values = [default]
        for left, right in pairwise(edges):
            mid = 0.5 * (left + right)
            value = default
            for start, end, factor in intervals:
                if start <= mid < end:
                    value *= factor
            values.append(value)
        values.append(default)
        self._edges = edges
        self._values = values

    def __call__(self, x: float) -> float:
        """The value at ``x`` (an interval includes its start and excludes its end)."""
        return self._values[bisect_right(self._edges, x)]
