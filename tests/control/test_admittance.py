"""The admittance law with its threshold stop (cranifsm.control.admittance), eq. (16), by hand."""

from __future__ import annotations

import math

import pytest

from cranifsm.control.admittance import AdmittanceGains, admittance_velocity, threshold_exceeded

EXACT = 1e-12
GAINS = AdmittanceGains(kf_mm_s_per_n=0.02, kd=0.25, threshold_n=30.0)


def test_admittance_branch_solved_explicitly() -> None:
    # v = (V_ref + K_f·(F_d − F_t))/(1 + K_d) = (0.1 + 0.02·(5 − 4))/1.25 = 0.12/1.25 = 0.096 mm/s
    out = admittance_velocity(GAINS, vref_mm_s=0.1, desired_n=5.0, force_n=4.0)
    assert not out.stopped
    assert out.velocity_mm_s == pytest.approx(0.096, abs=EXACT)
    # It is the fixed point of (16): v = V_ref + K_f·(F_d − F_t) − K_d·v.
    v = out.velocity_mm_s
    assert v == pytest.approx(0.1 + 0.02 * 1.0 - 0.25 * v, abs=EXACT)


def test_too_much_force_slows_the_feed() -> None:
    # Magnitudes: |F_t| = 6 > |F_d| = 5 → (0.1 − 0.02)/1.25 = 0.064 mm/s < V_ref/(1 + K_d) = 0.08.
    out = admittance_velocity(GAINS, 0.1, 5.0, 6.0)
    assert out.velocity_mm_s == pytest.approx(0.064, abs=EXACT)


def test_no_damping_gives_vref_at_zero_error() -> None:
    gains = AdmittanceGains(kf_mm_s_per_n=0.02, kd=0.0, threshold_n=30.0)
    assert admittance_velocity(gains, 0.2, 10.0, 10.0).velocity_mm_s == pytest.approx(0.2, abs=EXACT)


def test_force_exactly_at_the_threshold_still_feeds() -> None:
    # |F_t| = |F_th| is not "> |F_th|": the admittance branch, (0.1 + 0.02·(5 − 30))/1.25 = −0.4/1.25.
    out = admittance_velocity(GAINS, 0.1, 5.0, 30.0)
    assert not out.stopped
    assert out.velocity_mm_s == pytest.approx(-0.32, abs=EXACT)


def test_force_just_above_the_threshold_stops_the_feed() -> None:
    out = admittance_velocity(GAINS, 0.1, 5.0, 30.0 + 1e-9)
    assert out.stopped
    assert out.velocity_mm_s == 0.0


def test_threshold_compares_magnitudes() -> None:
    assert threshold_exceeded(-30.5, 30.0)
    assert threshold_exceeded(30.5, -30.0)
    assert not threshold_exceeded(-29.9, 30.0)
    assert admittance_velocity(GAINS, 0.1, 5.0, -31.0).stopped


@pytest.mark.parametrize(
    ("kf", "kd", "threshold"), [(-0.1, 0.0, 30.0), (0.1, -0.5, 30.0), (0.1, 0.0, 0.0), (math.nan, 0.0, 30.0)]
)
def test_invalid_gains_are_rejected(kf: float, kd: float, threshold: float) -> None:
    with pytest.raises(ValueError):
        AdmittanceGains(kf_mm_s_per_n=kf, kd=kd, threshold_n=threshold)


def test_non_finite_force_is_rejected() -> None:
    with pytest.raises(ValueError):
        admittance_velocity(GAINS, 0.1, 5.0, math.inf)
