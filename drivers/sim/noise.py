"""Seeded random numbers for the world, drawn from numpy in blocks and served as Python floats.

Drawing one number at a time from numpy costs about a microsecond; a block of thousands costs about
as much per block, so the per-step cost is an index and a list lookup.
"""

from __future__ import annotations

import math

import numpy as np

NORMAL_BLOCK_SIZE = 4096
"""Standard normals drawn per refill: a few hundred steps' worth, small enough to start fast."""


class NormalStream:
    """Standard normal deviates from one ``numpy.random.Generator``, block by block."""

    __slots__ = ("_block", "_i", "_rng")

    def __init__(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._block: list[float] = []
        self._i = 0

    def next(self) -> float:
        """The next N(0, 1) deviate."""
        i = self._i
        if i >= len(self._block):
            self._block = self._rng.standard_normal(NORMAL_BLOCK_SIZE).tolist()
            i = 0
        self._i = i + 1
        return self._block[i]

    def next3(self) -> tuple[float, float, float]:
        """The next three deviates, as three ``next()`` calls give them (one call while the block lasts)."""
        i = self._i
        block = self._block
        if i + 3 <= len(block):
            self._i = i + 3
            return block[i], block[i + 1], block[i + 2]
        return self.next(), self.next(), self.next()


class OrnsteinUhlenbeck:
    """Band-limited noise of unit std with correlation time ``correlation_s``, exactly discretised:

    x ← x · e^(−dt/θ) + √(1 − e^(−2dt/θ)) · N(0, 1), which keeps the stationary std at 1 for any dt.
    It starts from its stationary distribution so there is no warm-up transient.
    """

    __slots__ = ("_correlation_s", "_decay", "_diffusion", "_dt_s", "_normals", "value")

    def __init__(self, correlation_s: float, normals: NormalStream) -> None:
        self._correlation_s = correlation_s
        self._normals = normals
        self._dt_s = -1.0
        self._decay = 0.0
        self._diffusion = 0.0
        self.value = normals.next()

    def step(self, dt_s: float) -> float:
        """Advance by ``dt_s`` and return the new value."""
        if dt_s != self._dt_s:
            # The loop runs at a fixed rate, so the coefficients are computed once, not every step.
            self._dt_s = dt_s
            self._decay = math.exp(-dt_s / self._correlation_s)
            self._diffusion = math.sqrt(1.0 - self._decay * self._decay)
        self.value = self.value * self._decay + self._diffusion * self._normals.next()
        return self.value
