"""The summary's figures against values worked by hand on a synthetic tick table."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cranifsm.summary import METRIC_SKIP_S, axis_metrics, settle_time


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
