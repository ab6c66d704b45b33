"""The world's seeded noise: block-drawn normals and the exactly discretised Ornstein–Uhlenbeck process."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drivers.sim.noise import NORMAL_BLOCK_SIZE, NormalStream, OrnsteinUhlenbeck

STEPS = 40_000
CORRELATION_S = 0.05
DT_S = 0.005


def test_normal_stream_serves_the_generator_in_order_across_blocks() -> None:
    stream = NormalStream(np.random.default_rng(3))
    served = [stream.next() for _ in range(NORMAL_BLOCK_SIZE + 10)]
    reference = np.random.default_rng(3)
    expected = reference.standard_normal(NORMAL_BLOCK_SIZE).tolist()
    expected += reference.standard_normal(NORMAL_BLOCK_SIZE).tolist()[:10]
    assert served == expected


@pytest.mark.parametrize("dt_s", [DT_S, 2 * DT_S])
def test_ornstein_uhlenbeck_keeps_unit_std_and_its_correlation(dt_s: float) -> None:
    """Stationary std 1 and lag-one autocorrelation e^(−dt/θ) at any step size.

    Over 40,000 correlated steps the effective sample is about N (1 − ρ) / (1 + ρ) ≈ 2,000–4,000, so the
    std's standard error is about 0.015; the autocorrelation's is about (1 − ρ²) / √N ≈ 0.001–0.002.
    The bounds are 5 or more of those (seeds 0–4 stayed within 0.02 and 0.004).
    """
    process = OrnsteinUhlenbeck(CORRELATION_S, NormalStream(np.random.default_rng(7)))
    x = np.array([process.step(dt_s) for _ in range(STEPS)])
    assert x.std() == pytest.approx(1.0, abs=0.08)
    rho = math.exp(-dt_s / CORRELATION_S)
    lag_one = float(np.corrcoef(x[:-1], x[1:])[0, 1])
    assert lag_one == pytest.approx(rho, abs=0.01)
    assert process.value == x[-1]


def test_three_at_a_time_serves_what_three_single_draws_serve_across_blocks() -> None:
    """``next3`` is a shortcut for three ``next()`` calls: the same numbers in the same order, through
    a block's end (4096 is not a multiple of 3, so some triple straddles two blocks)."""
    by_three = NormalStream(np.random.default_rng(5))
    by_one = NormalStream(np.random.default_rng(5))
    triples = [by_three.next3() for _ in range(NORMAL_BLOCK_SIZE // 3 + 5)]
    assert triples == [(by_one.next(), by_one.next(), by_one.next()) for _ in triples]
    assert by_three.next() == by_one.next()
