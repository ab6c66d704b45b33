"""The monitor's stopping margin (``safety.margins``): a force limit trips on the force predicted over
the stopping horizon, and honest signals do not."""

from __future__ import annotations

import numpy as np
from safety_unit_rig import codes, healthy, sample

from safety.codes import FaultCode
from safety.limits import CUT_VERTICAL_FRACTION_MAX, FEED_FORCE_LIMIT_N, VERTICAL_FORCE_LIMIT_N
from safety.margins import MAX_VERTICAL_RATE_N_S
from safety.monitor import MonitorConfig, SafetyMonitor
from safety.plausibility import ChannelAccuracy

PERIOD_S = 0.005


def feed_run(forces: list[float], vertical: list[float] | None = None) -> list[list[str]]:
    monitor = SafetyMonitor(MonitorConfig())
    out = []
    for n, feed in enumerate(forces):
        # Default: a sheath on its 2 N set-point under a burr that pushes up by the bound (limits.py), so
        # that the contact floor stays at 2 N and only the feed axis is under test.
        v = 2.0 + CUT_VERTICAL_FRACTION_MAX * abs(feed) if vertical is None else vertical[n]
        verdict = monitor.check(
            healthy(n * PERIOD_S, sample_values=sample(n), feed_force_n=feed, vertical_force_n=v)
        )
        out.append(codes(verdict))
    return out


def test_a_fast_rise_trips_on_the_prediction_before_the_sample_crosses() -> None:
    h = SafetyMonitor(MonitorConfig()).horizons.feed_s
    rate = 500.0  # N/s: the prediction reaches 30 N when the sample is 30 − 500·0.04 = 10 N
    forces = [-10.0 - rate * PERIOD_S * n for n in range(8)]
    seen = feed_run([-10.0, *forces])
    first = next(n for n, c in enumerate(seen) if c)
    assert seen[first] == [FaultCode.FEED_FORCE_LIMIT]
    assert abs(([-10.0, *forces])[first]) + rate * h > FEED_FORCE_LIMIT_N
    assert abs(([-10.0, *forces])[first]) < FEED_FORCE_LIMIT_N  # the sample alone was within


def test_a_slow_rise_to_near_the_limit_does_not_trip() -> None:
    forces = list(np.linspace(-10.0, -29.5, 400))  # 9.75 N/s
    assert not any(feed_run(forces))


def test_a_force_falling_to_zero_is_not_extrapolated_past_it() -> None:
    # The cutter running into the hole at the path's end: −10 N to 0 in one sample.
    assert not any(feed_run([-10.0] * 5 + [0.0] * 5))


def test_a_vertical_step_is_not_the_arms_doing_and_does_not_trip_the_prediction() -> None:
    # The sheath's foot coming free: +2 N to 0 in one sample (−400 N/s, clamped to the arm's 10 N/s).
    vertical = [2.0] * 5 + [0.0] * 5
    assert not any(feed_run([-10.0] * 10, vertical))
    # A descent at the arm's fastest (10 N/s) trips within the margin it adds above the limit.
    h = SafetyMonitor(MonitorConfig()).horizons.vertical_s
    ramp = [-5.0 - MAX_VERTICAL_RATE_N_S * PERIOD_S * n for n in range(40)]
    seen = feed_run([0.0] * 40, ramp)  # no cut: the reading is the contact
    first = next(n for n, c in enumerate(seen) if c)
    assert seen[first] == [FaultCode.VERTICAL_FORCE_LIMIT]
    assert VERTICAL_FORCE_LIMIT_N <= ramp[first] < VERTICAL_FORCE_LIMIT_N + MAX_VERTICAL_RATE_N_S * h


def test_honest_noise_at_the_stated_accuracy_never_trips() -> None:
    """The sensor's stated noise and resolution at a 15 N feed and the 2 N vertical set-point, 50 s."""
    acc = ChannelAccuracy()
    rng = np.random.default_rng(3)
    n = 10_000
    q = acc.ft_resolution_n

    def noisy(level: float) -> list[float]:
        return list(np.round((level + acc.ft_noise_n * rng.standard_normal(n)) / q) * q)

    assert not any(feed_run(noisy(-15.0), noisy(2.0)))
