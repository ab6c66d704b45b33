"""The arm tracking observer on its own: its argument checks and joint-count guard.

The monitor's tests cover what it decides from the observer (``test_safety_monitor.py``); these cover
what the observer refuses, so that a malformed joint state is a trip, never an exception in the loop.
"""

from __future__ import annotations

import math

import pytest

from safety.tracking import ARM_TRACKING_LIMIT_RAD, TrackingObserver

TAU_S = 0.02
SEVEN = (0.0,) * 7
SIX = (0.0,) * 6


@pytest.mark.parametrize("time_constant_s", [0.0, -0.02, math.nan])
def test_a_time_constant_that_is_not_positive_is_refused(time_constant_s: float) -> None:
    with pytest.raises(ValueError, match="time_constant_s must be positive"):
        TrackingObserver(time_constant_s)


def test_positions_and_velocities_of_different_lengths_are_refused() -> None:
    observer = TrackingObserver(TAU_S)
    assert observer.accepts(SEVEN, SEVEN)
    assert not observer.accepts(SEVEN, SIX)
    assert not observer.accepts(SIX, SEVEN)


def test_a_state_with_fewer_joints_than_the_expectation_is_refused() -> None:
    """Seven joints expected and moving, then a command and a state of six: refused, not compared."""
    observer = TrackingObserver(TAU_S)
    observer.commanded((0.1,) * 7)
    observer.error_rad(0.0, SEVEN, SEVEN)  # the expectation now holds seven joints
    observer.commanded((0.1,) * 6)
    assert not observer.accepts(SIX, SIX)


def test_a_state_that_does_not_match_the_command_is_refused() -> None:
    observer = TrackingObserver(TAU_S)
    observer.commanded((0.1,) * 7)
    assert not observer.accepts(SIX, SIX)
    observer.commanded(None)  # holding: any count is accepted (the expectation restarts)
    assert observer.accepts(SIX, SIX)


def test_an_arm_that_follows_stays_within_the_limit_and_one_that_stops_does_not() -> None:
    follows, stuck = TrackingObserver(TAU_S), TrackingObserver(TAU_S)
    speed_rad_s, dt_s = 0.2, 0.005
    for observer in (follows, stuck):
        observer.commanded((speed_rad_s,) * 7)
        observer.error_rad(0.0, SEVEN, (speed_rad_s,) * 7)  # already at speed
    for k in range(1, 41):
        t_s = k * dt_s
        assert follows.error_rad(t_s, (speed_rad_s * t_s,) * 7, (speed_rad_s,) * 7) < 1e-12
    assert stuck.error_rad(40 * dt_s, SEVEN, SEVEN) > ARM_TRACKING_LIMIT_RAD
