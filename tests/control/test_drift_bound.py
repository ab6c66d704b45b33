"""The F/T drift's estimate against its bound (``cranifsm.control.drift_fit``, eq. 2).

With only the arm's channel to tell the drift (0.5 N of white noise per 200 Hz pair, a constant bias),
no estimate of the drift ρ·T since the tare does better, in mean square over rates drawn within the
sensor's rating, than the posterior mean of the line with its prior: its std is eq. (2),
T/√(1/σ_ρ0² + r·T³/(12σ_d²)). That is a floor on the true vertical force's error from the drift
(0.017 N at 10 s, 0.021 N at 30 s, 0.016 N at 60 s: 0.8–1.1 % of the 2 N set-point at the rated
drift), and the observer must reach it: here within 25 %, on synthetic pairs whose statistics are the
ones the derivation assumes, with the tilt's share (κ·|F_feed|, a step when the feed builds up) in
them. The exponential average against a reference at the tare, which the observer used before, stays
at 0.028 N for ever (``DriftSettings.expected_error_n``), and the least-squares line without its prior
is far worse early (its error at 10 s is 0.039 N).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cranifsm.control.drift import DriftSettings
from cranifsm.control.drift_fit import DriftLine, line_error_n

RATE_HZ = 200.0
NOISE_N = 0.5
ARM_BIAS_N = -1.1
TILT = 0.0035
"""sin 0.2°: the calibration's tilt, what the F/T's vertical axis reads of |F_feed| that the arm does not."""
SEEDS = 60


def fitted_errors(elapsed_s: float, prior_rate_n_s: float, seeds: int = SEEDS) -> np.ndarray:
    """ρ̂·T − ρ·T over ``seeds`` runs, ρ uniform within the rating, the feed building up to 15 N from
    8 s on (x = |F_feed| for the vertical axis)."""
    rho_max = math.sqrt(3.0) * DriftSettings().prior_rate_n_s
    rng = np.random.default_rng(20261217)
    n = int(elapsed_s * RATE_HZ)
    u = (np.arange(n) + 1) / RATE_HZ
    x = 15.0 * np.clip((u - 8.0) / 1.5, 0.0, 1.0)
    errors = np.empty(seeds)
    for k in range(seeds):
        rho = rng.uniform(-rho_max, rho_max)
        d = ARM_BIAS_N + rho * u + TILT * x + NOISE_N * rng.standard_normal(n)
        line = DriftLine(NOISE_N, prior_rate_n_s)
        for uk, xk, dk in zip(u.tolist(), x.tolist(), d.tolist(), strict=True):
            line.add(uk, xk, dk)
        errors[k] = (line.rate_n_s() - rho) * elapsed_s
    return errors


def test_the_bound_at_milling_times_is_a_percent_of_the_vertical_set_point() -> None:
    s = DriftSettings()
    assert s.difference_noise_n == pytest.approx(NOISE_N, abs=0.01)
    for elapsed_s, expected_n in ((10.0, 0.017), (30.0, 0.021), (60.0, 0.016), (90.0, 0.013)):
        assert s.fit_error_n(elapsed_s) == pytest.approx(expected_n, abs=0.001)
    # Below the exponential average's 0.028 N at every time a procedure mills.
    assert all(s.fit_error_n(t) < s.expected_error_n() for t in (5.0, 10.0, 30.0, 60.0, 120.0, 300.0))


@pytest.mark.parametrize("elapsed_s", [10.0, 30.0])
def test_the_fitted_drift_reaches_its_bound(elapsed_s: float) -> None:
    s = DriftSettings()
    bound_n = line_error_n(elapsed_s, s.difference_noise_n, RATE_HZ, s.prior_rate_n_s)
    rms_n = float(np.sqrt(np.mean(fitted_errors(elapsed_s, s.prior_rate_n_s) ** 2)))
    assert rms_n < 1.25 * bound_n
    # The bound is a floor, not a tolerance: the fit does not beat it by more than the sampling of
    # 60 runs allows (a χ² of 60 degrees of freedom is above 0.6 of its mean with 99.9 %).
    assert rms_n > math.sqrt(0.6) * bound_n


def test_without_its_prior_the_line_is_worse_early() -> None:
    s = DriftSettings()
    unshrunk = float(np.sqrt(np.mean(fitted_errors(10.0, math.inf) ** 2)))
    shrunk = float(np.sqrt(np.mean(fitted_errors(10.0, s.prior_rate_n_s) ** 2)))
    assert shrunk < 0.75 * unshrunk
