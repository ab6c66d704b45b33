"""The arm's lag, fitted from commanded and measured joint velocities (``cranifsm.control.arm_lag``)."""

from __future__ import annotations

import math

import pytest

from cranifsm.control.arm_lag import MIN_EXCITATION_RAD2_S2, ArmLagEstimator

TICK_S = 0.005


def positioning(tau_s: float, delay_ticks: int, ticks: int = 600) -> ArmLagEstimator:
    """A trapezoid of joint velocity commands (two joints, ramp up, cruise, ramp down) through a
    first-order lag ``tau_s`` after ``delay_ticks`` of pipeline (0: the command sent at a tick moves
    the arm over that tick, as the simulated arm does)."""
    estimator = ArmLagEstimator()
    alpha = 1.0 - math.exp(-TICK_S / tau_s)
    sent: list[tuple[float, float]] = [(0.0, 0.0)] * (delay_ticks + 1)
    measured = [0.0, 0.0]
    for k in range(ticks):
        t = k * TICK_S
        ramp = min(t / 0.5, 1.0, max((ticks * TICK_S - t) / 0.5, 0.0))
        command = (0.2 * ramp, -0.1 * ramp)
        estimator.update(t, command, measured)
        sent.append(command)
        applied = sent[-1 - delay_ticks]
        measured = [m + alpha * (c - m) for m, c in zip(measured, applied, strict=True)]
    return estimator


@pytest.mark.parametrize("tau_s", [0.01, 0.02, 0.047])
@pytest.mark.parametrize("delay_ticks", [0, 2])
def test_the_fit_recovers_the_lag_and_the_delay(tau_s: float, delay_ticks: int) -> None:
    lag = positioning(tau_s, delay_ticks).estimate()
    assert lag is not None
    assert lag.time_constant_s == pytest.approx(tau_s, rel=1e-6)
    assert lag.delay_ticks == delay_ticks


def test_no_motion_gives_no_estimate() -> None:
    estimator = ArmLagEstimator()
    for k in range(200):
        estimator.update(k * TICK_S, (0.0, 0.0), (0.0, 0.0))
    assert estimator.estimate() is None


def test_a_barely_moving_arm_gives_no_estimate() -> None:
    # A command whose total excitation stays below the bound says nothing about the lag.
    estimator = ArmLagEstimator()
    for k in range(20):
        estimator.update(k * TICK_S, (1e-4,), (0.0,))
    assert estimator._sxx[0] < MIN_EXCITATION_RAD2_S2  # the premise
    assert estimator.estimate() is None


def test_a_non_finite_sample_restarts_the_pairing() -> None:
    estimator = positioning(0.02, 0)
    before = estimator.estimate()
    estimator.update(10.0, (math.nan, 0.0), (0.0, 0.0))
    estimator.update(10.005, (0.0, 0.0), (0.5, 0.5))  # no pair with the NaN tick: no jump fitted
    assert estimator.estimate() == before
