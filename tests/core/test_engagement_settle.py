"""Engagement's settle test on a filtered vertical force, with its band judged against the sensor's
noise (issue 15: a 0.05 N sensor never settled on raw samples inside ±0.1 N).

The filter on its own (its noise reduction is the formula the band uses), then the procedure fed by
hand, tick by tick, as in test_procedure.py: a noisy force at the set-point settles, a ringing or an
offset force does not, whatever the noise.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_procedure import PROFILE, engaged_inputs, events, proc, to_engagement

from cranifsm.procedure import Procedure
from cranifsm.procedure.engagement_settle import (
    SETTLE_FILTER_TIME_CONSTANT_S,
    SETTLE_NOISE_Z,
    SettleFilter,
    filtered_noise_factor,
)

__all__ = ["events", "proc"]  # the fixtures test_procedure.py defines

PERIOD_S = 0.005
RESOLUTION_N = 1.0 / 16.0
SETPOINT_N = PROFILE.forces.vertical_desired_n
PROFILE_BAND_N = PROFILE.engagement.settle_band_pct / 100.0 * SETPOINT_N
ALPHA = 1.0 - math.exp(-PERIOD_S / SETTLE_FILTER_TIME_CONSTANT_S)


def quantised(x: np.ndarray) -> np.ndarray:
    return np.round(x / RESOLUTION_N) * RESOLUTION_N


def test_the_filtered_noise_is_what_the_band_assumes() -> None:
    """20,000 samples of 0.05 N white noise: the filter's output std is σ·√(α/(2 − α)) (0.22 σ at
    200 Hz) to within 5 %."""
    rng = np.random.default_rng(1)
    noise = rng.normal(0.0, 0.05, 20_000)
    f = SettleFilter()
    out = np.array([f.update(k * PERIOD_S, float(x)) for k, x in enumerate(noise)])
    assert filtered_noise_factor(ALPHA) == pytest.approx(0.2236, abs=1e-4)
    assert np.std(out[200:]) == pytest.approx(0.05 * filtered_noise_factor(ALPHA), rel=0.05)


def test_the_band_is_the_profiles_unless_the_noise_needs_more() -> None:
    f = SettleFilter()
    f.update(0.0, 2.0)
    f.update(PERIOD_S, 2.0)
    assert f.band_n(PROFILE_BAND_N, 0.05) == PROFILE_BAND_N  # 4 σ_y = 0.045 N < 0.1 N
    wide = f.band_n(PROFILE_BAND_N, 0.2)
    assert wide == pytest.approx(SETTLE_NOISE_Z * 0.2 * filtered_noise_factor(ALPHA))
    assert wide > PROFILE_BAND_N


def settle(p: Procedure, forces_n: np.ndarray) -> float | None:
    """Engage, then feed ``forces_n`` as the settling stage's samples, one per tick; the time milling
    started, counted from the first settling sample (None if it never did)."""
    to_engagement(p)
    p.step(engaged_inputs(12.005))  # spin_up → raising
    p.step(engaged_inputs(12.010))  # raising → settling (force above the contact fraction)
    start_s = 12.015
    for k, force in enumerate(forces_n):
        p.step(engaged_inputs(start_s + k * PERIOD_S, vertical_n=float(force)))
        if p.state == "milling":
            return k * PERIOD_S
    return None


def test_a_noisy_sensor_at_the_set_point_settles(proc: Procedure) -> None:
    """0.05 N noise and 1/16 N quantisation around the set-point: settled after the hold (0.5 s) and a
    little; raw samples leave ±0.1 N every few ticks, so a raw test would not settle at all."""
    proc.tare.noise_fz_n = 0.053  # what the tare measures on such a sensor
    rng = np.random.default_rng(7)
    forces = quantised(SETPOINT_N + rng.normal(0.0, 0.05, 4000))
    started = settle(proc, forces)
    assert started is not None and started <= PROFILE.engagement.settle_s + 0.2
    outside = np.abs(forces[: round(PROFILE.engagement.settle_s / PERIOD_S)] - SETPOINT_N) > PROFILE_BAND_N
    assert outside.mean() > 0.02  # the raw test would have restarted its hold again and again


def test_a_ringing_force_does_not_settle(proc: Procedure) -> None:
    """A vertical loop still ringing ±0.3 N at 2 Hz (12.6 rad/s, above the loop's crossover): the filter
    passes it at 85 %, far outside the band: never settled in 10 s."""
    proc.tare.noise_fz_n = 0.027
    t = np.arange(2000) * PERIOD_S
    assert settle(proc, SETPOINT_N + 0.3 * np.sin(2.0 * math.pi * 2.0 * t)) is None


@pytest.mark.parametrize("noise_n", [0.02, 0.05])
def test_a_force_off_its_set_point_does_not_settle_whatever_the_noise(
    proc: Procedure, noise_n: float
) -> None:
    """A mean 0.15 N above the set-point (outside the 0.1 N band) with the sensor's noise on top: the
    noise does not widen the band to let it through."""
    proc.tare.noise_fz_n = noise_n
    rng = np.random.default_rng(3)
    forces = quantised(SETPOINT_N + 0.15 + rng.normal(0.0, noise_n, 2000))
    assert settle(proc, forces) is None


def test_a_reading_that_never_changes_does_not_settle(proc: Procedure) -> None:
    """Exactly the set-point, bit for bit, for 10 s (a frozen sensor): never settled, however well it
    sits in the band."""
    proc.tare.noise_fz_n = 0.027
    assert settle(proc, np.full(2000, SETPOINT_N)) is None


def test_a_quiet_reading_that_changes_now_and_then_settles(proc: Procedure) -> None:
    proc.tare.noise_fz_n = 0.0
    forces = np.full(2000, SETPOINT_N)
    forces[::80] += RESOLUTION_N / 4  # one changed sample every 0.4 s, within the band
    started = settle(proc, forces)
    assert started is not None and started <= PROFILE.engagement.settle_s + 0.1


def test_float_rounding_of_a_frozen_reading_is_no_change() -> None:
    """The fault matrix's frozen sensor in engagement: the tared, weight-compensated reading of one
    frozen sample alternates between 1.9421875000000002 and …06 N. That is not a live sensor; a step of
    the quietest sensor's resolution is."""
    from cranifsm.procedure.engagement_settle import LIVE_CHANGE_N, SettleFilter

    f = SettleFilter()
    f.update(0.0, 1.9421875000000002)
    for k in range(1, 200):
        f.update(0.005 * k, 1.9421875000000002 if k % 2 else 1.9421875000000006)
    assert f.unchanged_s(1.0) == 1.0
    f.update(1.0, 1.9421875000000002 + 1.0 / 16.0)
    assert f.unchanged_s(1.0) == 0.0
    assert 100 * LIVE_CHANGE_N < 1.0 / 16.0
