"""The F/T drift observer (``cranifsm.control.drift``), as a spec.

A sensor drifting at the fastest rated rate is followed within the error its derivation states; a
biased, drifting or failed arm channel moves the correction by at most the clamp (what the sensor's
rating can have drifted since the tare); without an arm estimate the observer is off and says why.

The readings are synthetic and seeded: a milling-like true force (the vertical held near 2 N with a
slow wander, the feed building up to 15 N and varying with hard spots), the F/T drifting, the arm's
estimate biased by ~1 N with 0.5 N of white noise per 200 Hz sample, as the simulated arm's.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from cranifsm.control.drift import RATED_DRIFT_N_PER_MIN, DriftObserver, DriftSettings, DriftState

RATE_HZ = 200.0
PERIOD_S = 1.0 / RATE_HZ
TARE_S = 2.0
DRIFT_FEED_N_S = RATED_DRIFT_N_PER_MIN / 60.0
DRIFT_VERTICAL_N_S = -RATED_DRIFT_N_PER_MIN / 60.0
ARM_BIAS_N = (0.9, -1.1)

Channel = Callable[[float, float, float], tuple[float, float]]
"""(t_s, true feed, true vertical) → one channel's (feed, vertical) reading."""


def true_forces(t_s: float) -> tuple[float, float]:
    """A milling-like true force: the feed builds up from 0 to −15 N over 2 s from 10 s on and
    varies by ±3 N (hard spots); the vertical wanders about 2 N."""
    feed = -15.0 * min(max((t_s - 10.0) / 2.0, 0.0), 1.0) * (1.0 + 0.2 * math.sin(t_s / 7.0))
    vertical = 2.0 + 0.3 * math.sin(t_s / 3.0) if t_s > 8.0 else 0.0
    return feed, vertical


def drifting_ft(t_s: float, feed: float, vertical: float) -> tuple[float, float]:
    """The F/T, tared at ``TARE_S``: the true force plus its drift since the tare."""
    since = t_s - TARE_S
    return feed + DRIFT_FEED_N_S * since, vertical + DRIFT_VERTICAL_N_S * since


def honest_arm(t_s: float, feed: float, vertical: float) -> tuple[float, float]:
    return feed + ARM_BIAS_N[0], vertical + ARM_BIAS_N[1]


def run(
    duration_s: float,
    ft: Channel = drifting_ft,
    arm: Channel = honest_arm,
    seed: int = 7,
    settings: DriftSettings | None = None,
) -> tuple[DriftObserver, np.ndarray, np.ndarray]:
    """Feed the observer from the tare to ``duration_s``; returns it, the times and the corrections."""
    rng = np.random.default_rng(seed)
    observer = DriftObserver(settings)
    observer.tared(TARE_S)
    ticks = int((duration_s - TARE_S) * RATE_HZ)
    times = TARE_S + PERIOD_S * np.arange(1, ticks + 1)
    corrections = np.empty((ticks, 2))
    noise = rng.normal(0.0, 1.0, (ticks, 4))
    for k, t_s in enumerate(times):
        feed, vertical = true_forces(t_s)
        ft_feed, ft_vertical = ft(t_s, feed, vertical)
        arm_feed, arm_vertical = arm(t_s, feed, vertical)
        observer.update(
            t_s,
            ft_feed + 0.02 * noise[k, 0],
            ft_vertical + 0.02 * noise[k, 1],
            arm_feed + 0.5 * noise[k, 2],
            arm_vertical + 0.5 * noise[k, 3],
        )
        corrections[k] = observer.correction(t_s)
    return observer, times, corrections


def test_the_time_constant_balances_the_arm_noise_against_the_rated_drift() -> None:
    s = DriftSettings()
    # Eq. (3) with σ_d ≈ 0.5 N, 200 pairs/s and 0.2 N/min; the reference window is 2τ.
    assert s.time_constant_s == pytest.approx(2.42, abs=0.01)
    assert s.reference_s == pytest.approx(2.0 * s.time_constant_s)
    assert s.expected_error_n() == pytest.approx(0.028, abs=0.001)

    # It is the least mean square error: a shorter or a longer τ (with T = 2τ) does worse.
    def mse(tau: float) -> float:
        rho, r, sd = s.drift_rate_n_s, s.pair_rate_hz, s.difference_noise_n
        return rho**2 * (2.0 * tau) ** 2 + sd**2 / (2 * r * tau) + sd**2 / (r * 2.0 * tau)

    tau = s.time_constant_s
    assert mse(tau) < mse(0.7 * tau) and mse(tau) < mse(1.4 * tau)
    # A faster loop averages more pairs per second: a shorter τ follows the drift closer.
    assert DriftSettings(pair_rate_hz=1000.0).time_constant_s == pytest.approx(1.41, abs=0.01)


def test_a_sensor_drifting_0_2_n_per_min_is_followed_within_its_stated_error() -> None:
    settings = DriftSettings()
    observer, times, corrections = run(300.0)
    assert observer.state is DriftState.TRACKING and observer.note == ""
    since = times - TARE_S
    truth = np.column_stack([DRIFT_FEED_N_S * since, DRIFT_VERTICAL_N_S * since])
    error = corrections - truth
    # Until the reference window closes the correction is 0: the drift is then still < 0.02 N.
    before = times < TARE_S + settings.reference_s
    assert np.all(corrections[before] == 0.0)
    assert np.max(np.abs(truth[before])) < 0.02
    # After a settling of a few τ: every sample within the lag plus 4 σ of the two noise terms,
    # and the root mean square within the derivation's error (0.028 N at this rate).
    settled = times > TARE_S + settings.reference_s + 3.0 * settings.time_constant_s
    lag_n = settings.drift_rate_n_s * (settings.time_constant_s + settings.reference_s / 2.0)
    noise_n = math.hypot(
        settings.difference_noise_n / math.sqrt(2.0 * RATE_HZ * settings.time_constant_s),
        settings.difference_noise_n / math.sqrt(RATE_HZ * settings.reference_s),
    )
    assert np.max(np.abs(error[settled])) < lag_n + 4.0 * noise_n  # 0.107 N
    for axis in (0, 1):
        rms = float(np.sqrt(np.mean(error[settled, axis] ** 2)))
        assert rms < settings.expected_error_n() * 1.5
    # Against the 1 N the sensor drifted in those 5 minutes: the held force is the true one within
    # 2 % of the 2 N vertical set-point (0.04 N) on average.
    assert abs(truth[-1, 1]) > 0.95
    assert abs(float(np.mean(error[settled, 1]))) < 0.04


def test_a_drifting_arm_channel_moves_the_correction_by_at_most_the_clamp() -> None:
    # The F/T honest, the arm's estimate drifting at 2 N/min (ten times the rated F/T drift).
    def drifting_arm(t_s: float, feed: float, vertical: float) -> tuple[float, float]:
        return feed + 2.0 / 60.0 * t_s, vertical - 2.0 / 60.0 * t_s

    def honest_ft(t_s: float, feed: float, vertical: float) -> tuple[float, float]:
        return feed, vertical

    observer, times, corrections = run(120.0, ft=honest_ft, arm=drifting_arm)
    clamp = np.array([observer.clamp_n(t) for t in times])
    assert np.all(np.abs(corrections) <= clamp[:, None] + 1e-12)
    # And it is the clamp that holds it there: the correction rides on it.
    assert abs(corrections[-1, 0]) == pytest.approx(clamp[-1])
    assert clamp[-1] == pytest.approx(RATED_DRIFT_N_PER_MIN / 60.0 * (times[-1] - TARE_S))


def test_an_arm_bias_that_steps_mid_run_moves_the_correction_by_at_most_the_clamp() -> None:
    # The arm's payload model changes by 5 N a minute into the run (a bias the tare did not see).
    def stepping_arm(t_s: float, feed: float, vertical: float) -> tuple[float, float]:
        step = 5.0 if t_s > 60.0 else 0.0
        return feed + ARM_BIAS_N[0] + step, vertical + ARM_BIAS_N[1] + step

    observer, times, corrections = run(90.0, arm=stepping_arm)
    clamp = np.array([observer.clamp_n(t) for t in times])
    assert np.all(np.abs(corrections) <= clamp[:, None] + 1e-12)
    assert float(np.max(np.abs(corrections))) <= RATED_DRIFT_N_PER_MIN / 60.0 * (90.0 - TARE_S) + 1e-12


def test_without_an_arm_estimate_the_observer_is_off_and_says_so() -> None:
    def no_arm(t_s: float, feed: float, vertical: float) -> tuple[float, float]:
        return math.nan, math.nan

    observer, _, corrections = run(30.0, arm=no_arm)
    assert observer.state is DriftState.OFF
    assert "no force estimate" in observer.note
    assert np.all(corrections == 0.0)


def test_an_arm_estimate_that_fails_mid_run_freezes_the_correction() -> None:
    def failing_arm(t_s: float, feed: float, vertical: float) -> tuple[float, float]:
        return (math.nan, math.nan) if t_s > 60.0 else honest_arm(t_s, feed, vertical)

    observer, times, corrections = run(120.0, arm=failing_arm)
    assert observer.state is DriftState.OFF
    assert "failed" in observer.note and "last value" in observer.note
    frozen = corrections[times > 60.0]
    assert np.all(frozen == frozen[0])  # no step in the held force, and no more following
    assert abs(frozen[0, 1] - DRIFT_VERTICAL_N_S * (60.0 - TARE_S)) < 0.1


def test_an_arm_channel_set_aside_by_the_safety_check_leaves_the_correction_at_zero() -> None:
    observer = DriftObserver()
    observer.tared(0.0)
    observer.disable("the arm's force estimate is not used: feed estimate +6.00 N in free air", 0.5)
    for k in range(2000):
        t_s = 0.5 + k * PERIOD_S
        observer.update(t_s, 0.01 * k, 0.0, 0.0, 0.0)
    assert observer.state is DriftState.OFF and "free air" in observer.note
    assert observer.correction(10.0) == (0.0, 0.0)


def test_a_new_tare_restarts_the_reference() -> None:
    observer, _, corrections = run(60.0)
    assert observer.active and abs(corrections[-1, 1]) > 0.1
    observer.tared(60.0)
    assert observer.state is DriftState.REFERENCING
    assert observer.correction(61.0) == (0.0, 0.0)
