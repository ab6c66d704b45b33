"""The F/T drift read in free air (``cranifsm.control.drift_fit`` eq. 3, ``DriftObserver.free_air``).

The arm's channel tells the drift through 0.5 N of noise per pair, so the line's slope is shrunk toward
0 for tens of seconds after the tare (eq. 2): a sensor drifting at the rated 0.2 N/min is 0.02–0.04 N
under-corrected when milling starts (envelope goat 0.1 mm/s seed 1177: the correction 0.035–0.045 N
under the drift through milling, true vertical RMSE 2.84 %; 0.88 % on the same world without drift).
The insertion's descent in the burr hole touches nothing: its tared readings are the drift itself,
with the F/T's own noise (0.02–0.08 N) instead of the arm's. Here on synthetic readings whose
statistics are the ones the fit assumes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cranifsm.control.drift import DriftObserver, DriftSettings
from cranifsm.control.drift_fit import DriftLine, line_error_n, quantiser_bias_n

RATE_HZ = 200.0
ARM_NOISE_N = 0.5
ARM_BIAS_N = -1.1
FT_NOISE_N = 0.03
TARE_ERROR_N = 0.004
"""The tare's own error in these draws: a 40-sample mean of 0.03 N noise has a std of 0.005 N."""
DESCENT_S = (0.25, 10.0)
"""Free air from 0.25 s after the tare to 10 s: a descent through the burr hole (envelope: 7–14 s)."""
MILLING_S = 20.0
SEEDS = 60


def offset_errors(elapsed_s: float, free_air: bool, seeds: int = SEEDS) -> np.ndarray:
    """ê + ρ̂·T − (e + ρ·T) on the vertical axis over ``seeds`` runs, ρ uniform within the rating: arm
    pairs from the tare on, and (``free_air``) the F/T's own readings over ``DESCENT_S``."""
    s = DriftSettings(ft_noise_n=FT_NOISE_N)
    rho_max = s.drift_rate_n_s
    rng = np.random.default_rng(20261218)
    n = int(elapsed_s * RATE_HZ)
    u = (np.arange(n) + 1) / RATE_HZ
    errors = np.empty(seeds)
    for k in range(seeds):
        rho = rng.uniform(-rho_max, rho_max)
        e = TARE_ERROR_N * rng.standard_normal()
        ft = e + rho * u + FT_NOISE_N * rng.standard_normal(n)
        arm = -ARM_BIAS_N + ARM_NOISE_N * rng.standard_normal(n)  # the arm sees no drift
        line = DriftLine(
            s.difference_noise_n, s.prior_rate_n_s, s.air_noise_n, s.ft_resolution_n, s.ft_noise_n
        )
        for uk, fk, ak in zip(u.tolist(), ft.tolist(), arm.tolist(), strict=True):
            line.add(uk, 0.0, fk - ak)
            if free_air and DESCENT_S[0] <= uk <= DESCENT_S[1]:
                line.add_free_air(uk, fk)
        errors[k] = line.offset_n(elapsed_s) - (e + rho * elapsed_s)
    return errors


def rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2)))


def test_a_descent_in_free_air_pins_the_drift_when_milling_starts() -> None:
    s = DriftSettings(ft_noise_n=FT_NOISE_N)
    arm_bound_n = line_error_n(MILLING_S, s.difference_noise_n, RATE_HZ, s.prior_rate_n_s)
    with_air = rms(offset_errors(MILLING_S, free_air=True))
    without = rms(offset_errors(MILLING_S, free_air=False))
    # Without the descent the arm's pairs alone are at their bound (0.019 N at 20 s; the tare's error
    # on top), with it the F/T's noise over the descent sets the error: the slope over 9.75 s of
    # 0.03 N readings at 200 Hz carried 10 s on, about 0.004 N.
    assert without > 0.9 * arm_bound_n
    assert with_air < 0.35 * arm_bound_n
    assert with_air < 0.008


def test_the_tares_own_error_is_estimated_from_free_air() -> None:
    # Right after the descent the error is that of the descent's mean, not the tare's 0.004 N.
    assert rms(offset_errors(DESCENT_S[1], free_air=True)) < 0.5 * TARE_ERROR_N


@pytest.mark.parametrize(("noise_n", "expected_n"), [(0.01, 0.0120), (0.02, 0.0026), (0.05, 0.0)])
def test_the_quantisers_bias_bound_falls_with_the_noise_that_dithers_it(
    noise_n: float, expected_n: float
) -> None:
    assert quantiser_bias_n(noise_n, 0.0625) == pytest.approx(expected_n, abs=5e-5)


def test_a_quiet_sensors_free_air_mean_is_trusted_no_further_than_its_quantiser() -> None:
    """A quiet sensor on one quantisation level reads the same value for the whole descent: the mean of
    thousands of readings is then no better than the quantiser's bias, and the fit weighs it so. With
    the weight of σ_a² alone, 2,000 identical readings would outweigh the arm's pairs 1,000-fold."""
    s = DriftSettings()  # stated 0.02 N: b_q 0.0026 N by the statement
    line = DriftLine(s.difference_noise_n, s.prior_rate_n_s, s.air_noise_n, s.ft_resolution_n, s.ft_noise_n)
    for k in range(2000):
        line.add_free_air(0.25 + k / RATE_HZ, 0.0)
    # No scatter at all: the bound is the quantiser's whole first harmonic, q/π, not the statement's.
    assert line.air_bias_n() == pytest.approx(s.ft_resolution_n / math.pi)
    weight = line._air_weight() * line.air_count  # the rows' total weight, in arm pairs
    # (σ_a²/N + b_q²) is the mean's variance: at most σ_d²/b_q² pairs, whatever N.
    ceiling = (s.difference_noise_n / line.air_bias_n()) ** 2
    assert 0.5 * ceiling < weight <= ceiling


def test_a_sensor_quieter_than_its_statement_is_judged_by_its_own_scatter() -> None:
    """Envelope goat seed 1016's sensor: 0.010 N against the stated 0.02 N. Its rows' scatter sets b_q."""
    s = DriftSettings()
    rng = np.random.default_rng(1016)
    line = DriftLine(s.difference_noise_n, s.prior_rate_n_s, s.air_noise_n, s.ft_resolution_n, s.ft_noise_n)
    assert line.air_bias_n() == pytest.approx(quantiser_bias_n(0.02, 0.0625))  # the statement, no rows
    for k in range(2000):
        u = 0.25 + k / RATE_HZ
        line.add_free_air(
            u, 0.0625 * round((0.01 + 0.001 * u + 0.010 * float(rng.standard_normal())) / 0.0625)
        )
    assert line.air_scatter_n() < 0.02
    assert line.air_bias_n() > 2.0 * quantiser_bias_n(0.02, 0.0625)


def test_free_air_readings_before_the_tare_or_with_the_observer_off_are_ignored() -> None:
    observer = DriftObserver()
    observer.free_air(1.0, 0.1, 0.1)
    assert observer.free_air_count == 0
    observer.tared(2.0)
    observer.free_air(2.5, math.nan, 0.1)
    assert observer.free_air_count == 0
    observer.free_air(2.5, 0.0, 0.01)
    assert observer.free_air_count == 1
    observer.disable("test", 3.0)
    observer.free_air(3.5, 0.0, 0.01)
    assert observer.free_air_count == 1


def test_the_clamp_allows_the_tares_error_once_free_air_estimates_it() -> None:
    s = DriftSettings()
    observer = DriftObserver(s)
    observer.tared(0.0)
    assert observer.clamp_n(10.0) == pytest.approx(s.drift_rate_n_s * 10.0)
    for k in range(400):
        observer.free_air(0.25 + k / RATE_HZ, 0.0, 0.0)
    assert observer.clamp_n(10.0) == pytest.approx(s.drift_rate_n_s * 10.0 + s.tare_error_n)
    # Three readings' σ_a and the quantiser's bias: 0.08 N for the stated 0.02 N on a 1/16 N step.
    assert s.tare_error_n == pytest.approx(
        3.0 * math.hypot(0.02, 0.0625 / math.sqrt(12.0)) + 0.0026, abs=1e-4
    )


def test_a_sensor_that_lies_in_free_air_moves_the_correction_by_at_most_the_clamp() -> None:
    """A bias of 1 N that appears in the descent (a loose cable, a knock) is no drift the rating allows:
    the correction it produces is held to the clamp, and the safety layer never sees the correction."""
    s = DriftSettings()
    observer = DriftObserver(s)
    observer.tared(0.0)
    rng = np.random.default_rng(7)
    for k in range(int(30.0 * RATE_HZ)):
        t = (k + 1) / RATE_HZ
        ft = (1.0 if t > 5.0 else 0.0) + 0.02 * float(rng.standard_normal())
        arm = 0.5 * float(rng.standard_normal())
        observer.update(t, ft, ft, arm, arm)
        if 0.25 <= t <= 10.0:
            observer.free_air(t, ft, ft)
    feed, vertical = observer.correction(30.0)
    assert abs(vertical) <= observer.clamp_n(30.0) + 1e-12
    assert abs(feed) <= observer.clamp_n(30.0) + 1e-12


def test_a_touch_on_the_burr_holes_rim_is_no_reading_of_the_drift() -> None:
    """0.5 N for 0.5 s in the descent (the sheath brushing the rim, inside insertion's 1.5 N contact
    limit): those samples are set aside, and the correction is the one without the touch."""
    s = DriftSettings()

    def correction(touch: bool) -> tuple[float, int]:
        observer = DriftObserver(s)
        observer.tared(0.0)
        rng = np.random.default_rng(11)
        for k in range(int(20.0 * RATE_HZ)):
            t = (k + 1) / RATE_HZ
            ft = 0.003 * t + 0.02 * float(rng.standard_normal())
            touching = touch and 4.0 <= t < 4.5
            ft_touch = ft + (0.5 if touching else 0.0)
            arm = (0.5 if touching else 0.0) + 0.5 * float(rng.standard_normal())
            observer.update(t, ft_touch, ft, arm, arm)
            if 0.25 <= t <= 10.0:
                observer.free_air(t, ft_touch, ft)
        return observer.correction(20.0)[0], observer.free_air_rejected

    clean, none_rejected = correction(touch=False)
    touched, rejected = correction(touch=True)
    assert none_rejected == 0
    assert rejected == 100  # every sample of the touch
    assert touched == pytest.approx(clean, abs=0.002)


def test_a_sensor_noisier_than_its_statement_weighs_by_its_own_scatter() -> None:
    """The envelope's noisiest sensor (0.08 N) under the stated 0.02 N: weighed by the statement its
    descent would count nine times what it knows, and its slope over 10 s would override the arm's
    pairs for the rest of the run."""
    s = DriftSettings()
    rng = np.random.default_rng(1024)
    line = DriftLine(s.difference_noise_n, s.prior_rate_n_s, s.air_noise_n, s.ft_resolution_n, s.ft_noise_n)
    for k in range(2000):
        line.add_free_air(0.25 + k / RATE_HZ, 0.08 * float(rng.standard_normal()))
    assert line.air_scatter_n() == pytest.approx(0.08, rel=0.05)
    per_row = line._air_weight()  # in arm pairs
    assert per_row <= (s.difference_noise_n / line.air_scatter_n()) ** 2
    assert per_row < 0.15 * (s.difference_noise_n / s.air_noise_n) ** 2
    # b_q stays the statement's (the smaller noise): a scatter can be a staircase, not a dither.
    assert line.air_bias_n() == pytest.approx(quantiser_bias_n(0.02, 0.0625))
