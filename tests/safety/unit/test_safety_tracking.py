"""The arm tracking observer on its own: its argument checks, joint-count guard, the healthy-lag band
and the persistence of a deviation.

The monitor's tests cover what it decides from the observer (``test_safety_monitor.py``); these cover
what the observer refuses, so that a malformed joint state is a trip, never an exception in the loop,
and what the band accepts: any first-order arm lag in the healthy range.
"""

from __future__ import annotations

import math

import pytest

from safety.tracking import (
    ARM_TIME_CONSTANT_RANGE_FACTORS,
    ARM_TRACKING_LIMIT_MM,
    ARM_TRACKING_PERSIST_S,
    FALLBACK_LEVER_MM,
    REVERSAL_BLIND_SPOT_S,
    TrackingObserver,
    time_constant_range_s,
)

TAU_S = 0.02
BAND = time_constant_range_s(TAU_S)
SEVEN = (0.0,) * 7
SIX = (0.0,) * 6
DT_S = 0.005


def test_the_default_band_is_0_01_to_0_05_s_for_the_nominal_arm() -> None:
    assert ARM_TIME_CONSTANT_RANGE_FACTORS == (0.5, 2.5)
    assert time_constant_range_s(0.02) == pytest.approx((0.01, 0.05))


@pytest.mark.parametrize("band", [(0.0, 0.05), (-0.02, 0.05), (math.nan, 0.05), (0.05, 0.01)])
def test_a_time_constant_range_that_is_not_positive_is_refused(band: tuple[float, float]) -> None:
    with pytest.raises(ValueError, match="time_constant_s must be positive"):
        TrackingObserver(band)


def test_positions_and_velocities_of_different_lengths_are_refused() -> None:
    observer = TrackingObserver(BAND)
    assert observer.accepts(SEVEN, SEVEN)
    assert not observer.accepts(SEVEN, SIX)
    assert not observer.accepts(SIX, SEVEN)


def test_a_state_with_fewer_joints_than_the_expectation_is_refused() -> None:
    """Seven joints expected and moving, then a command and a state of six: refused, not compared."""
    observer = TrackingObserver(BAND)
    observer.commanded((0.1,) * 7)
    observer.check(0.0, SEVEN, SEVEN)  # the expectation now holds seven joints
    observer.commanded((0.1,) * 6)
    assert not observer.accepts(SIX, SIX)


def test_a_state_that_does_not_match_the_command_is_refused() -> None:
    observer = TrackingObserver(BAND)
    observer.commanded((0.1,) * 7)
    assert not observer.accepts(SIX, SIX)
    observer.commanded(None)  # holding: any count is accepted (the expectation restarts)
    assert observer.accepts(SIX, SIX)


def _lagged_arm(tau_s: float, commands: list[float]) -> list[tuple[float, float]]:
    """(position, velocity) of one joint with a first-order lag ``tau_s`` after each command tick."""
    q = v = 0.0
    out = []
    decay = math.exp(-DT_S / tau_s)
    for c in commands:
        q, v = q + c * DT_S - (c - v) * tau_s * (1.0 - decay), c + (v - c) * decay
        out.append((q, v))
    return out


@pytest.mark.parametrize("tau_s", [0.01, 0.015, 0.02, 0.035, 0.05])
def test_every_healthy_lag_lies_inside_the_band_for_a_one_signed_command(tau_s: float) -> None:
    """A command that speeds up and slows down without reversing: the joint of any lag in the band
    stays between the two expectations (deviation 0 but for rounding at the band's ends, 1e-15 rad).
    For a command c ≥ 0 the position's derivative in τ, −∫ c(s)·(u/τ²)·e^(−u/τ) ds, is ≤ 0: monotone."""
    commands = [0.5 * (1.0 + math.sin(0.02 * k)) for k in range(400)]
    observer = TrackingObserver(BAND)
    observer.commanded((commands[0],))
    observer.deviation_rad(0.0, (0.0,), (0.0,))
    for k, (q, v) in enumerate(_lagged_arm(tau_s, commands), start=1):
        assert abs(observer.deviation_rad(k * DT_S, (q,), (v,))[0]) < 1e-15
        if k < len(commands):
            observer.commanded((commands[k],))


@pytest.mark.parametrize("tau_s", [0.01, 0.015, 0.025, 0.035, 0.045, 0.05])
@pytest.mark.parametrize("period_s", [0.1, 0.5])
def test_a_reversing_command_strays_by_at_most_the_blind_spot(tau_s: float, period_s: float) -> None:
    """Square-wave reversals (±ω, Δv = 2ω): a healthy arm strays outside the expectations by at most
    REVERSAL_BLIND_SPOT_S × Δv. At positioning's 20 mm/s on the fallback 1 m lever (ω = 0.02 rad/s)
    that is 0.05 mm, a tenth of X: never a trip."""
    omega = 0.02
    commands = [math.copysign(omega, math.sin(2.0 * math.pi * k * DT_S / period_s)) for k in range(400)]
    observer = TrackingObserver(BAND)
    observer.commanded((commands[0],))
    observer.check(0.0, (0.0,), (0.0,))
    worst_mm = 0.0
    for k, (q, v) in enumerate(_lagged_arm(tau_s, commands), start=1):
        verdict = observer.check(k * DT_S, (q,), (v,))
        assert not verdict.tripped
        worst_mm = max(worst_mm, verdict.deviation_mm)
        if k < len(commands):
            observer.commanded((commands[k],))
    assert worst_mm <= FALLBACK_LEVER_MM * REVERSAL_BLIND_SPOT_S * 2.0 * omega
    assert worst_mm < ARM_TRACKING_LIMIT_MM / 5


def test_an_arm_that_follows_stays_within_and_one_that_stops_trips_after_the_persistence() -> None:
    follows, stuck = TrackingObserver(BAND), TrackingObserver(BAND)
    speed_rad_s = 0.2
    for observer in (follows, stuck):
        observer.commanded((speed_rad_s,) * 7)
        observer.check(0.0, SEVEN, (speed_rad_s,) * 7)  # already at speed
    beyond_from_s = None
    for k in range(1, 61):
        t_s = k * DT_S
        assert follows.check(t_s, (speed_rad_s * t_s,) * 7, (speed_rad_s,) * 7).deviation_mm < 1e-9
        verdict = stuck.check(t_s, SEVEN, SEVEN)
        if verdict.deviation_mm > ARM_TRACKING_LIMIT_MM and beyond_from_s is None:
            beyond_from_s = t_s
        assert verdict.tripped is (
            beyond_from_s is not None and t_s - beyond_from_s >= ARM_TRACKING_PERSIST_S - 1e-9
        )
    assert beyond_from_s is not None and beyond_from_s + ARM_TRACKING_PERSIST_S <= 60 * DT_S


def test_without_a_jacobian_each_joint_counts_at_the_fallback_lever() -> None:
    observer = TrackingObserver(BAND)
    observer.commanded((0.0,) * 7)
    observer.check(0.0, SEVEN, SEVEN)
    verdict = observer.check(DT_S, (1e-4, -2e-4, 0.0, 0.0, 0.0, 0.0, 0.0), SEVEN)
    assert verdict.deviation_mm == pytest.approx(FALLBACK_LEVER_MM * 3e-4)


def test_with_a_jacobian_the_deviation_is_the_tools_in_mm() -> None:
    """Two joints 1 mrad off whose columns move the tool in opposite directions cancel at the tool."""
    jacobian = ((0.4, -0.4, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0,) * 7, (0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0))
    observer = TrackingObserver(BAND)
    observer.commanded((0.0,) * 7)
    observer.check(0.0, SEVEN, SEVEN)
    cancel = observer.check(DT_S, (1e-3, 1e-3, 0.0, 0.0, 0.0, 0.0, 0.0), SEVEN, jacobian)
    assert cancel.deviation_mm == pytest.approx(0.0, abs=1e-12)
    both = observer.check(2 * DT_S, (1e-3, 1e-3, 2e-3, 0.0, 0.0, 0.0, 0.0), SEVEN, jacobian)
    assert both.deviation_mm == pytest.approx(0.6)


def test_the_band_follows_ticks_of_changing_length() -> None:
    """Late ticks (one, two or three periods between ticks): each step's decay is that step's, so an arm
    with the nominal lag stays inside the band however the ticks are spaced."""
    c, tau_s = 0.4, TAU_S
    observer = TrackingObserver(BAND)
    observer.deviation_rad(0.0, (0.0,), (0.0,))
    observer.commanded((c,))
    q = v = t_s = 0.0
    for periods in [1, 1, 3, 1, 2, 1, 1, 3, 3, 1] * 5:
        dt_s = periods * DT_S
        decay = math.exp(-dt_s / tau_s)
        q, v = q + c * dt_s - (c - v) * tau_s * (1.0 - decay), c + (v - c) * decay
        t_s += dt_s
        assert abs(observer.deviation_rad(t_s, (q,), (v,))[0]) < 1e-15
        observer.commanded((c,))


def test_a_command_for_another_joint_count_is_an_error_not_a_partial_update() -> None:
    observer = TrackingObserver(BAND)
    observer.deviation_rad(0.0, SEVEN, SEVEN)
    observer.commanded(SIX)
    with pytest.raises(ValueError, match="6 commanded joints for 7"):
        observer.deviation_rad(DT_S, SEVEN, SEVEN)
