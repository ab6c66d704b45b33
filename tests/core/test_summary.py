"""The summary's figures against values worked by hand on a synthetic tick table."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cranifsm.summary import METRIC_SKIP_S, axis_metrics, initial_settle_time, settle_time


def test_rmse_skips_the_first_seconds_of_milling() -> None:
    t = np.arange(0.0, 10.0, 0.005)
    measured = np.where(t < METRIC_SKIP_S, 5.0, 2.0)  # a large error only in the first 3 s
    measured[t >= 5.0] = 2.1  # +0.1 N over the last 5 s of the 7 s window
    true = np.full_like(t, 2.0)
    m = axis_metrics(t, measured, true, 2.0, 0.0)
    expected = math.sqrt(0.1**2 * (5.0 / 7.0))
    assert m["rmse_n"] == pytest.approx(expected, rel=1e-3)
    assert m["rmse_pct"] == pytest.approx(expected / 2.0 * 100.0, rel=1e-3)
    assert m["true_rmse_n"] == 0.0
    assert m["min_n"] == 2.0 and m["max_n"] == pytest.approx(2.1)


def test_negative_setpoint_uses_magnitude_for_percent() -> None:
    t = np.arange(0.0, 6.0, 0.005)
    measured = np.full_like(t, -5.5)
    m = axis_metrics(t, measured, measured, -5.0, 0.0)
    assert m["rmse_n"] == pytest.approx(0.5) and m["rmse_pct"] == pytest.approx(10.0)


def test_settle_time_is_after_the_last_excursion() -> None:
    t = np.arange(0.0, 10.0, 0.5)
    measured = np.full_like(t, 2.0)
    measured[t == 1.0] = 2.5
    measured[t == 4.0] = 1.8  # 10 % off: the last excursion
    measured[t == 6.0] = 2.09  # inside 5 %
    assert settle_time(t, measured, 2.0, 0.0) == pytest.approx(4.5)


def test_settle_time_none_when_it_never_settles() -> None:
    t = np.arange(0.0, 10.0, 0.5)
    measured = np.full_like(t, 2.0)
    measured[-1] = 3.0
    assert settle_time(t, measured, 2.0, 0.0) is None


def test_no_milling_gives_empty_metrics() -> None:
    m = axis_metrics(np.array([]), np.array([]), np.array([]), 2.0, None)
    assert m["desired_n"] == 2.0 and m["rmse_n"] is None and m["settle_s"] is None


def test_initial_settle_time_is_the_first_entry_that_holds() -> None:
    t = np.arange(0.0, 10.0, 0.5)
    measured = np.full_like(t, 2.0)
    measured[t <= 1.0] = 1.0  # the start-up transient
    measured[t == 2.5] = 2.5  # in band for 1.5..2.0 only (0.5 s < the hold)
    measured[t == 7.0] = 2.5  # a late excursion after a long stay in the band
    assert initial_settle_time(t, measured, 2.0, 0.0) == pytest.approx(3.0)
    assert settle_time(t, measured, 2.0, 0.0) == pytest.approx(7.5)


def test_initial_settle_time_none_without_a_long_enough_stay() -> None:
    t = np.arange(0.0, 3.0, 0.5)
    measured = np.where(np.arange(t.size) % 2 == 0, 2.0, 3.0)
    assert initial_settle_time(t, measured, 2.0, 0.0) is None


def test_in_band_share_counts_window_samples() -> None:
    t = np.arange(0.0, 13.0, 1.0)  # window t >= 3: 10 samples
    measured = np.full_like(t, 2.0)
    measured[[5, 9]] = 2.5
    m = axis_metrics(t, measured, measured, 2.0, 0.0)
    assert m["in_band_pct"] == pytest.approx(80.0)


def test_milling_that_started_with_no_rows_gives_empty_metrics() -> None:
    """A fault in milling's first tick: a start time but no rows. No figure, not a settle time of 0."""
    m = axis_metrics(np.array([]), np.array([]), np.array([]), 2.0, 5.0)
    assert m["rmse_n"] is None and m["settle_s"] is None and m["settle_initial_s"] is None


def test_milling_shorter_than_the_skip_has_settling_but_no_rmse() -> None:
    t = np.arange(0.0, METRIC_SKIP_S - 1.0, 0.005)
    measured = np.where(t < 0.5, 1.0, 2.0)
    m = axis_metrics(t, measured, measured, 2.0, 0.0)
    assert m["rmse_n"] is None and m["in_band_pct"] is None and m["min_n"] is None
    assert m["settle_s"] == pytest.approx(0.5) and m["settle_initial_s"] == pytest.approx(0.5)


def test_settle_time_is_zero_when_always_in_band() -> None:
    t = np.arange(0.0, 2.0, 0.5)
    assert settle_time(t, np.full_like(t, 2.05), 2.0, 0.0) == 0.0
