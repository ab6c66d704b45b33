"""The staleness bound as a time (``safety.stale``): the gap limit less the sensor's latency and the loop
period, refused when it is shorter than a sensor period. Pure logic; imports only ``safety``."""

from __future__ import annotations

import math

import pytest

from safety.overrun import DEFAULT_GAP_LIMIT_S, unsafe_gap_s
from safety.stale import StaleLimitError, is_stale, stale_limit_s

LATENCY_S = 0.005
"""The hardware profiles' stated F/T latency (``[channels] ft_latency_s``)."""


@pytest.mark.parametrize(
    ("gap_limit_s", "period_s", "expected_s"),
    [
        (unsafe_gap_s(10.0), 0.005, 0.030),  # dog at 200 Hz: 40 − 5 − 5
        (unsafe_gap_s(15.0), 0.005, 0.020),  # goat at 200 Hz: 30 − 5 − 5
        (DEFAULT_GAP_LIMIT_S, 0.005, 0.020),  # no profile
        (unsafe_gap_s(10.0), 0.001, 0.034),  # dog at 1 kHz
        (unsafe_gap_s(15.0), 0.001, 0.024),  # goat at 1 kHz
    ],
)
def test_the_derivation_written_down(gap_limit_s: float, period_s: float, expected_s: float) -> None:
    limit_s = stale_limit_s(gap_limit_s, LATENCY_S, period_s, period_s)
    assert limit_s == expected_s  # exactly: rounded to the nanosecond, so whole periods compare equal
    # The blind time at the tick that trips: the latency, the bound and the tick, the whole gap limit.
    assert LATENCY_S + limit_s + period_s == pytest.approx(gap_limit_s)


def test_an_age_of_whole_periods_at_the_bound_is_not_stale_and_one_more_is() -> None:
    limit_s = stale_limit_s(unsafe_gap_s(10.0), LATENCY_S, 0.005, 0.005)
    assert not is_stale(6 * 0.005, limit_s, has_sample=True)
    assert is_stale(7 * 0.005, limit_s, has_sample=True)


def test_no_sample_and_a_nan_age_are_stale() -> None:
    assert is_stale(0.0, 0.020, has_sample=False)
    assert is_stale(math.nan, 0.020, has_sample=True)


def test_a_tighter_gap_limit_tightens_the_bound_by_as_much() -> None:
    loose = stale_limit_s(0.040, LATENCY_S, 0.005, 0.005)
    tight = stale_limit_s(0.020, LATENCY_S, 0.005, 0.005)
    assert loose - tight == pytest.approx(0.020)
    assert tight == 0.010


def test_a_later_sensor_or_a_slower_loop_shortens_the_bound() -> None:
    assert stale_limit_s(0.040, 0.010, 0.005, 0.005) == 0.025
    assert stale_limit_s(0.040, LATENCY_S, 0.010, 0.005) == 0.025


def test_a_bound_of_exactly_one_sensor_period_is_accepted() -> None:
    assert stale_limit_s(0.030, LATENCY_S, 0.010, 0.015) == 0.015


@pytest.mark.parametrize(
    ("gap_limit_s", "period_s"),
    [
        (0.040, 0.020),  # a 50 Hz sensor and loop under the dog's 40 ms: 15 ms < 20 ms
        (0.030, 0.0126),  # goat at 79 Hz: 30 − 5 − 12.6 = 12.4 ms < 12.6 ms
        (0.012, 0.005),  # a profile's 12 ms at 200 Hz: 2 ms
        (0.008, 0.005),  # below zero
    ],
)
def test_a_sensor_too_slow_for_the_gap_limit_is_refused(gap_limit_s: float, period_s: float) -> None:
    with pytest.raises(StaleLimitError, match="too slow for the gap limit"):
        stale_limit_s(gap_limit_s, LATENCY_S, period_s, period_s)


@pytest.mark.parametrize(
    "args",
    [
        (math.nan, LATENCY_S, 0.005, 0.005),
        (math.inf, LATENCY_S, 0.005, 0.005),
        (0.040, math.nan, 0.005, 0.005),
        (0.040, -0.001, 0.005, 0.005),
        (0.040, LATENCY_S, 0.0, 0.005),
        (0.040, LATENCY_S, 0.005, -0.005),
    ],
)
def test_bad_inputs_are_refused(args: tuple[float, float, float, float]) -> None:
    with pytest.raises(StaleLimitError):
        stale_limit_s(*args)
