"""The safety monitor, specified PX4-failsafe style: set a condition, check or advance time, expect an
action. Pure logic with time passed in; these tests import only ``safety``.

A "trip" is a fault that shows in a tick (``Verdict.trips``); the first, most severe trip latches
(``Verdict.latched``) until ``acknowledge()``.
"""

from __future__ import annotations

import itertools
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from safety_unit_rig import DOF, HOME_RAD, SETPOINT_RPM, MonitorRig, codes, healthy

from safety import limits
from safety.codes import SEVERITY, FaultCode
from safety.monitor import (
    CLEAR,
    FROZEN_SAMPLES,
    MonitorConfig,
    SafetyMonitor,
    Verdict,
)
from safety.tracking import (
    ARM_TRACKING_LIMIT_MM,
    ARM_TRACKING_PERSIST_S,
    FALLBACK_LEVER_MM,
    time_constant_range_s,
)

INF = math.inf
NAN = math.nan
PERIOD_S = MonitorConfig().loop_period_s


def above(x: float) -> float:
    """The next float above ``x``."""
    return math.nextafter(x, INF)


def below(x: float) -> float:
    """The next float below ``x``."""
    return math.nextafter(x, -INF)


def expect_clear(verdict: Verdict) -> None:
    assert verdict == CLEAR, verdict


def expect_latched(verdict: Verdict, code: str, *, tripped_now: bool = True) -> None:
    assert verdict.latched == code, verdict
    assert verdict.stop
    if tripped_now:
        assert code in codes(verdict), verdict


CONTACT_AT_FEED_LIMIT_N = 2.0 + limits.CUT_VERTICAL_FRACTION_MAX * limits.FEED_FORCE_LIMIT_N
"""The reading of a sheath on its 2 N set-point under a burr that pushes up by the bound at the feed
limit (11 N): its contact floor is 2 N, so a feed-limit test trips the feed limit alone."""


def check_once(config: MonitorConfig | None = None, **changes: Any) -> Verdict:
    """A fresh monitor's verdict on one healthy tick with ``changes``."""
    return SafetyMonitor(config if config is not None else MonitorConfig()).check(healthy(**changes))


# ---------------------------------------------------------------------- healthy
def test_healthy_inputs_never_trip_over_ten_seconds() -> None:
    rig = MonitorRig()
    expect_clear(rig.check())
    rig.advance(10.0)
    assert all(v == CLEAR for v in rig.verdicts)


def test_healthy_helper_builds_a_clear_tick() -> None:
    expect_clear(check_once())


# ---------------------------------------------------------------------- force limits
@pytest.mark.parametrize("feed_n", [limits.FEED_FORCE_LIMIT_N, -limits.FEED_FORCE_LIMIT_N, 0.0, -29.99])
def test_feed_force_exactly_at_the_limit_does_not_trip(feed_n: float) -> None:
    expect_clear(check_once(feed_force_n=feed_n, vertical_force_n=CONTACT_AT_FEED_LIMIT_N))


@pytest.mark.parametrize(
    "feed_n", [above(limits.FEED_FORCE_LIMIT_N), below(-limits.FEED_FORCE_LIMIT_N), 31.0, -1e9, INF, -INF]
)
def test_feed_force_just_beyond_the_limit_latches_in_the_same_tick(feed_n: float) -> None:
    verdict = check_once(feed_force_n=feed_n, vertical_force_n=CONTACT_AT_FEED_LIMIT_N)
    expect_latched(verdict, FaultCode.FEED_FORCE_LIMIT)
    trip = next(t for t in verdict.trips if t.code == FaultCode.FEED_FORCE_LIMIT)
    assert trip.values == {"feed_force_n": feed_n}


@pytest.mark.parametrize("vertical_n", [limits.VERTICAL_FORCE_LIMIT_N, -5.99, 0.0, 25.0])
def test_vertical_force_exactly_at_the_limit_does_not_trip(vertical_n: float) -> None:
    expect_clear(
        check_once(vertical_force_n=vertical_n, feed_force_n=0.0)
    )  # no cut: the reading is the contact


@pytest.mark.parametrize("vertical_n", [below(limits.VERTICAL_FORCE_LIMIT_N), -6.24, -1e9, -INF])
def test_vertical_force_just_below_the_limit_latches_in_the_same_tick(vertical_n: float) -> None:
    verdict = check_once(vertical_force_n=vertical_n, feed_force_n=0.0)
    expect_latched(verdict, FaultCode.VERTICAL_FORCE_LIMIT)
    trip = next(t for t in verdict.trips if t.code == FaultCode.VERTICAL_FORCE_LIMIT)
    assert trip.values == {"vertical_force_n": vertical_n, "contact_floor_n": vertical_n}


TIGHT = MonitorConfig(feed_force_limit_n=20.0, vertical_force_limit_n=-3.0, vertical_travel_limit_mm=1.0)


@pytest.mark.parametrize("feed_n", [20.0, -20.0])
def test_tightened_feed_limit_at_the_limit_does_not_trip(feed_n: float) -> None:
    expect_clear(check_once(TIGHT, feed_force_n=feed_n, vertical_force_n=CONTACT_AT_FEED_LIMIT_N))


@pytest.mark.parametrize("feed_n", [above(20.0), below(-20.0), 25.0])
def test_tightened_feed_limit_trips_beyond_it_though_within_the_hard_limit(feed_n: float) -> None:
    expect_latched(
        check_once(TIGHT, feed_force_n=feed_n, vertical_force_n=CONTACT_AT_FEED_LIMIT_N),
        FaultCode.FEED_FORCE_LIMIT,
    )


def test_tightened_vertical_limit_at_and_beyond() -> None:
    expect_clear(check_once(TIGHT, vertical_force_n=-3.0, feed_force_n=0.0))
    expect_latched(
        check_once(TIGHT, vertical_force_n=below(-3.0), feed_force_n=0.0), FaultCode.VERTICAL_FORCE_LIMIT
    )
    expect_latched(check_once(TIGHT, vertical_force_n=-5.0, feed_force_n=0.0), FaultCode.VERTICAL_FORCE_LIMIT)


def test_force_limits_are_ignored_before_the_sensor_is_tared() -> None:
    """Untared, the raw values carry the tool's weight: no force limit applies, the rest still does."""
    rig = MonitorRig().set(forces_tared=False, feed_force_n=-100.0, vertical_force_n=-100.0)
    expect_clear(rig.check())
    expect_clear(rig.advance(0.1))
    rig.set(forces_tared=True)
    verdict = rig.advance(PERIOD_S)
    expect_latched(verdict, FaultCode.VERTICAL_FORCE_LIMIT)
    assert codes(verdict) == [FaultCode.VERTICAL_FORCE_LIMIT, FaultCode.FEED_FORCE_LIMIT]


def test_untared_sample_checks_still_apply() -> None:
    expect_latched(check_once(forces_tared=False, sample_overrange=True), FaultCode.SENSOR_INVALID)
    expect_latched(check_once(forces_tared=False, sample_age_s=1.0), FaultCode.SENSOR_STALE)


def test_breach_is_acted_on_in_the_tick_whose_sample_shows_it() -> None:
    """Healthy for 1 s, then one sample at -30.5 N: that very tick stops the motion."""
    rig = MonitorRig()
    rig.check()
    expect_clear(rig.advance(1.0))
    rig.set(feed_force_n=-30.5, vertical_force_n=CONTACT_AT_FEED_LIMIT_N)
    expect_latched(rig.advance(PERIOD_S), FaultCode.FEED_FORCE_LIMIT)


# ---------------------------------------------------------------------- invalid samples
@pytest.mark.parametrize("value", [NAN, INF, -INF])
@pytest.mark.parametrize("channel", range(6))
def test_non_finite_sample_channel_latches_sensor_invalid(channel: int, value: float) -> None:
    values = list(healthy().sample_values)
    values[channel] = value
    for tared in (True, False):
        verdict = check_once(sample_values=tuple(values), forces_tared=tared)
        expect_latched(verdict, FaultCode.SENSOR_INVALID)
        assert "non-finite" in verdict.trips[0].detail


@pytest.mark.parametrize("field", ["feed_force_n", "vertical_force_n"])
def test_non_finite_tared_force_latches_sensor_invalid(field: str) -> None:
    verdict = check_once(**{field: NAN})
    expect_latched(verdict, FaultCode.SENSOR_INVALID)


def test_overrange_sample_latches_sensor_invalid() -> None:
    verdict = check_once(sample_overrange=True)
    expect_latched(verdict, FaultCode.SENSOR_INVALID)
    assert "overrange" in verdict.trips[0].detail


# ---------------------------------------------------------------------- staleness
# The bound is a time (safety.stale): the gap limit less the sensor's latency and the loop's period,
# 30 − 5 − 5 = 20 ms with the defaults (no profile: the 30 ms gap limit).
STALE_LIMIT_S = 0.020


def test_sample_exactly_as_old_as_the_staleness_bound_does_not_trip() -> None:
    assert SafetyMonitor(MonitorConfig()).stale_limit_s == pytest.approx(STALE_LIMIT_S)
    expect_clear(check_once(sample_age_s=STALE_LIMIT_S))


def test_sample_just_beyond_the_staleness_bound_trips_sensor_stale() -> None:
    age = above(STALE_LIMIT_S)
    verdict = check_once(sample_age_s=age)
    expect_latched(verdict, FaultCode.SENSOR_STALE)
    assert verdict.trips[0].values == {"sample_age_s": age}
    assert "limit 20.0 ms" in verdict.trips[0].detail


def test_staleness_is_a_time_not_a_count_of_sensor_periods() -> None:
    """A 1 kHz sensor and loop keep the time (30 − 5 − 1 = 24 ms), not 3 of their periods."""
    fast = MonitorConfig(sensor_period_s=0.001, loop_period_s=0.001)
    expect_clear(check_once(fast, sample_age_s=0.024))
    expect_latched(check_once(fast, sample_age_s=above(0.024)), FaultCode.SENSOR_STALE)


def test_staleness_follows_a_tightened_gap_limit() -> None:
    tight = MonitorConfig(loop_gap_limit_s=0.020)  # 20 − 5 − 5 = 10 ms
    expect_clear(check_once(tight, sample_age_s=0.010))
    expect_latched(check_once(tight, sample_age_s=0.015), FaultCode.SENSOR_STALE)
    expect_clear(check_once(sample_age_s=0.015))  # within the default 20 ms


def test_a_sensor_too_slow_for_the_gap_limit_is_refused() -> None:
    with pytest.raises(ValueError, match="too slow for the gap limit"):
        SafetyMonitor(MonitorConfig(sensor_period_s=0.020, loop_period_s=0.020, loop_gap_limit_s=0.040))


def test_sensor_dropout_spec() -> None:
    """Samples stop: after 20 ms (the bound) still fine; 5 ms later SENSOR_STALE, latched."""
    rig = MonitorRig()
    expect_clear(rig.check())
    rig.sensor = "dropout"
    expect_clear(rig.advance(STALE_LIMIT_S))
    expect_latched(rig.advance(PERIOD_S), FaultCode.SENSOR_STALE)
    rig.sensor = "live"
    expect_latched(rig.advance(PERIOD_S), FaultCode.SENSOR_STALE, tripped_now=False)


def test_no_sample_at_all_is_stale() -> None:
    expect_latched(check_once(sample_values=(), sample_new=False, sample_age_s=0.0), FaultCode.SENSOR_STALE)


# ---------------------------------------------------------------------- frozen samples
def test_frozen_sensor_trips_after_exactly_frozen_samples_repeats() -> None:
    """One live sample, then the same sample again: FROZEN_SAMPLES - 1 repeats are fine, the
    FROZEN_SAMPLES-th repeat trips SENSOR_STALE."""
    rig = MonitorRig()
    expect_clear(rig.check())
    rig.sensor = "frozen"
    expect_clear(rig.advance((FROZEN_SAMPLES - 1) * PERIOD_S))
    verdict = rig.advance(PERIOD_S)
    expect_latched(verdict, FaultCode.SENSOR_STALE)
    assert "frozen" in verdict.trips[0].detail


@pytest.mark.parametrize("channel", range(6))
def test_one_changing_channel_resets_the_frozen_count(channel: int) -> None:
    rig = MonitorRig()
    rig.check()
    rig.sensor = "frozen"
    expect_clear(rig.advance((FROZEN_SAMPLES - 1) * PERIOD_S))
    changed = list(rig.last_values)
    changed[channel] += 1.0 / 16.0
    rig.set(sample_values=tuple(changed))  # one new value on one channel, then frozen at it
    expect_clear(rig.advance(PERIOD_S))
    expect_clear(rig.advance((FROZEN_SAMPLES - 1) * PERIOD_S))
    expect_latched(rig.advance(PERIOD_S), FaultCode.SENSOR_STALE)


def test_only_new_samples_count_as_repeats() -> None:
    """Ticks without a new sample (the newest one still shown) neither count nor reset."""
    rig = MonitorRig()
    rig.check()
    rig.sensor = "frozen"
    rig.advance(5 * PERIOD_S)
    rig.sensor = "dropout"
    expect_clear(rig.advance(2 * PERIOD_S))
    rig.sensor = "frozen"
    expect_clear(rig.advance((FROZEN_SAMPLES - 6) * PERIOD_S))
    expect_latched(rig.advance(PERIOD_S), FaultCode.SENSOR_STALE)


def test_a_frozen_count_of_one_trips_on_the_first_repeat() -> None:
    rig = MonitorRig(MonitorConfig(frozen_samples=1))
    expect_clear(rig.check())
    rig.sensor = "frozen"
    expect_latched(rig.advance(PERIOD_S), FaultCode.SENSOR_STALE)


def test_frozen_count_is_configurable() -> None:
    rig = MonitorRig(MonitorConfig(frozen_samples=3))
    rig.check()
    rig.sensor = "frozen"
    expect_clear(rig.advance(2 * PERIOD_S))
    expect_latched(rig.advance(PERIOD_S), FaultCode.SENSOR_STALE)


# ---------------------------------------------------------------------- arm
def test_arm_comm_loss_latches_arm_comm_lost() -> None:
    expect_latched(check_once(arm_comm_ok=False), FaultCode.ARM_COMM_LOST)


def test_arm_fault_latches_arm_fault() -> None:
    expect_latched(check_once(arm_fault=True), FaultCode.ARM_FAULT)


def test_arm_that_follows_its_commands_never_trips_tracking() -> None:
    rig = MonitorRig()
    rig.check()
    for k in range(200):  # 1 s of a changing command on every joint, up to the joint cap
        rig.command([math.sin(0.05 * k + j) * limits.JOINT_VELOCITY_LIMIT_RAD_S for j in range(DOF)])
        expect_clear(rig.advance(PERIOD_S))
    rig.command(None)
    expect_clear(rig.advance(0.1))


@pytest.mark.parametrize("time_constant_s", [0.01, 0.02, 0.035, 0.05])
def test_an_arm_with_any_healthy_lag_never_trips_tracking(time_constant_s: float) -> None:
    """Issue 15: a slower (or faster) arm than the nominal 0.02 s, anywhere in 0.01–0.05 s, follows a
    changing command at the joint cap for 2 s (sign reversals included) and is never blamed."""
    rig = MonitorRig()
    rig.arm_time_constant_s = time_constant_s
    rig.check()
    for k in range(400):
        rig.command([math.sin(0.03 * k + j) * limits.JOINT_VELOCITY_LIMIT_RAD_S for j in range(DOF)])
        expect_clear(rig.advance(PERIOD_S))


def test_an_arm_far_slower_than_the_band_does_trip() -> None:
    """The band is a real bound: an arm with a 0.2 s lag (4× the slowest healthy one) commanded at
    0.5 rad/s on one joint falls 0.5 rad/s × (0.2 − 0.05) s = 75 mrad behind the band, far beyond X."""
    rig = MonitorRig()
    rig.arm_time_constant_s = 0.2
    rig.command([0.5] + [0.0] * (DOF - 1))
    rig.check()
    while rig.advance(PERIOD_S).latched is None:
        assert rig.t_s < 0.5
    assert rig.verdicts[-1].latched == FaultCode.ARM_TRACKING


def test_stuck_arm_trips_tracking_spec() -> None:
    """Command 0.5 rad/s on joint 3 and the arm does not move. The slowest healthy expectation (0.05 s
    lag) is at 0.5·(t − 0.05·(1 − e^(−t/0.05))) rad: 0.47 mrad at 10 ms (0.47 mm at the fallback lever,
    within X = 0.5 mm), 1.02 mrad at 15 ms (beyond); the trip comes Y = 50 ms later, at 65 ms."""
    rig = MonitorRig()
    rig.arm_follows = False
    rig.command([0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    expect_clear(rig.check())  # t = 0: the gate lets the command through
    tau_slow = time_constant_range_s(rig.config.arm_time_constant_s)[1]

    def band_edge_mm(t_s: float) -> float:
        return FALLBACK_LEVER_MM * 0.5 * (t_s - tau_slow * (1.0 - math.exp(-t_s / tau_slow)))

    assert band_edge_mm(0.010) < ARM_TRACKING_LIMIT_MM < band_edge_mm(0.015)
    trip_s = 0.015 + ARM_TRACKING_PERSIST_S
    while rig.t_s < trip_s - 1.5 * PERIOD_S:
        expect_clear(rig.advance(PERIOD_S))
    verdict = rig.advance(PERIOD_S)
    assert rig.t_s == pytest.approx(trip_s)
    expect_latched(verdict, FaultCode.ARM_TRACKING)
    error = verdict.trips[0].values["tracking_error_mm"]
    assert error == pytest.approx(band_edge_mm(rig.t_s), rel=1e-9)


def test_tracking_detection_bound() -> None:
    """A stuck arm commanded at ω trips within X/(L·ω) + τ_max + Y (+ a tick), and not before
    X/(L·ω) + Y (L the fallback lever, τ_max the slowest healthy lag)."""
    omega = 0.1
    rig = MonitorRig()
    rig.arm_follows = False
    rig.command([omega] + [0.0] * (DOF - 1))
    rig.check()
    while rig.advance(PERIOD_S).latched is None:
        assert rig.t_s < 1.0
    reach_s = ARM_TRACKING_LIMIT_MM / (FALLBACK_LEVER_MM * omega)
    tau_slow = time_constant_range_s(rig.config.arm_time_constant_s)[1]
    assert (
        reach_s + ARM_TRACKING_PERSIST_S < rig.t_s <= reach_s + tau_slow + ARM_TRACKING_PERSIST_S + PERIOD_S
    )
    assert rig.verdicts[-1].latched == FaultCode.ARM_TRACKING


def test_tracking_judges_the_tool_through_the_jacobian() -> None:
    """With the tool's Jacobian the deviation is mm at the tool: a joint whose column moves the tool
    0.1 m per rad deviates 3 mrad (0.3 mm at the tool: within X, never a trip); the same joint with a
    0.5 m column is 1.5 mm off: a trip after Y."""
    for lever_m, trips in ((0.1, False), (0.5, True)):
        jacobian = ((lever_m,) + (0.0,) * (DOF - 1), (0.0,) * DOF, (0.0,) * DOF)
        rig = MonitorRig().command([0.0] * DOF).set(tool_jacobian_m_per_rad=jacobian)
        rig.check()
        rig.set(joint_positions_rad=(HOME_RAD[0] + 0.003, *HOME_RAD[1:]))
        rig.advance(ARM_TRACKING_PERSIST_S + PERIOD_S)
        assert (rig.monitor.latched == FaultCode.ARM_TRACKING) is trips, lever_m
        if trips:
            tripped = next(v for v in rig.verdicts if v.trips)
            assert tripped.trips[0].values["tracking_error_mm"] == pytest.approx(1.5)


def test_arm_that_moves_by_itself_while_commanded_still_trips() -> None:
    """Commanded zero velocity (not a hold) and a joint jumps 10 mrad (10 mm at the fallback lever):
    clear for Y, then ARM_TRACKING."""
    rig = MonitorRig().command([0.0] * DOF)
    rig.check()
    rig.set(joint_positions_rad=(HOME_RAD[0] + 0.01, *HOME_RAD[1:]))
    expect_clear(rig.advance(ARM_TRACKING_PERSIST_S))
    expect_latched(rig.advance(PERIOD_S), FaultCode.ARM_TRACKING)


def test_a_deviation_shorter_than_the_persistence_does_not_trip() -> None:
    """A joint state 10 mrad off for one tick shorter than Y, then back: never a trip."""
    rig = MonitorRig().command([0.0] * DOF)
    rig.check()
    rig.set(joint_positions_rad=(HOME_RAD[0] + 0.01, *HOME_RAD[1:]))
    expect_clear(rig.advance(ARM_TRACKING_PERSIST_S - PERIOD_S))
    rig.unset("joint_positions_rad")
    expect_clear(rig.advance(0.5))


def test_hold_resets_tracking() -> None:
    """Commanded, stuck for 5 ms, then told to hold: the observer expects the arm where it is, so a
    stopped arm is never blamed, however long it holds; commanded again and following, it stays
    clear."""
    rig = MonitorRig()
    rig.arm_follows = False
    rig.command([0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    rig.check()  # t = 0: commanded
    rig.command(None)
    expect_clear(rig.advance(PERIOD_S))  # t = 5 ms: 0.29 mrad behind; the gate now holds
    expect_clear(rig.advance(1.0))  # would be ARM_TRACKING had the command continued
    rig.arm_follows = True
    rig.command([0.0, 0.0, 0.0, -0.5, 0.0, 0.0, 0.0])
    expect_clear(rig.advance(0.5))


def test_tracking_is_not_checked_without_a_joint_state() -> None:
    rig = MonitorRig()
    rig.check()
    rig.arm_follows = False
    rig.command([0.5] * DOF)
    rig.set(joint_positions_rad=None, joint_velocities_rad_s=None)
    expect_clear(rig.advance(0.1))


# ---------------------------------------------------------------------- cutter
def test_cutter_comm_loss_latches_spindle_fault() -> None:
    verdict = check_once(cutter_comm_ok=False)
    expect_latched(verdict, FaultCode.SPINDLE_FAULT)
    assert "does not answer" in verdict.trips[0].detail


def test_cutter_fault_latches_spindle_fault() -> None:
    verdict = check_once(cutter_fault=True)
    expect_latched(verdict, FaultCode.SPINDLE_FAULT)
    assert "drive fault" in verdict.trips[0].detail


def test_spindle_exactly_at_the_at_speed_fraction_does_not_trip() -> None:
    fraction = MonitorConfig().spindle_at_speed_fraction
    expect_clear(check_once(spindle_speed_rpm=fraction * SETPOINT_RPM))


@pytest.mark.parametrize("speed", [below(0.95 * SETPOINT_RPM), 0.0, NAN])
def test_spindle_below_the_at_speed_fraction_trips_only_when_required(speed: float) -> None:
    verdict = check_once(spindle_speed_rpm=speed)
    expect_latched(verdict, FaultCode.SPINDLE_FAULT)
    assert "spindle_speed_rpm" in verdict.trips[0].values
    expect_clear(check_once(spindle_speed_rpm=speed, spindle_required=False, pedal_required=False))


def test_spindle_at_speed_fraction_is_configurable() -> None:
    config = MonitorConfig(spindle_at_speed_fraction=0.9)
    expect_clear(check_once(config, spindle_speed_rpm=0.9 * SETPOINT_RPM))
    expect_latched(check_once(config, spindle_speed_rpm=0.89 * SETPOINT_RPM), FaultCode.SPINDLE_FAULT)


def test_stopped_spindle_with_a_zero_set_point_trips_when_required() -> None:
    expect_latched(check_once(spindle_speed_rpm=0.0, spindle_setpoint_rpm=0.0), FaultCode.SPINDLE_FAULT)


def test_pedal_release_trips_only_when_required() -> None:
    expect_latched(check_once(pedal_held=False), FaultCode.PEDAL_RELEASED)
    expect_clear(check_once(pedal_held=False, pedal_required=False))


# ---------------------------------------------------------------------- operator, controller, loop
def test_estop_spec() -> None:
    """Set e-stop, check at t: ESTOP latched. Release it, advance 10 ms: still ESTOP (nothing tripping
    now). Acknowledge: clear."""
    rig = MonitorRig()
    expect_clear(rig.check())
    expect_clear(rig.advance(0.5))
    rig.set(estop_pressed=True)
    expect_latched(rig.advance(PERIOD_S), FaultCode.ESTOP)
    rig.set(estop_pressed=False)
    verdict = rig.advance(0.010)
    assert verdict == Verdict((), FaultCode.ESTOP)
    rig.acknowledge()
    expect_clear(rig.advance(PERIOD_S))


def test_console_loss_is_an_estop() -> None:
    verdict = check_once(console_ok=False)
    expect_latched(verdict, FaultCode.ESTOP)
    assert "console" in verdict.trips[0].detail


def test_operator_abort() -> None:
    expect_latched(check_once(abort_requested=True), FaultCode.OPERATOR_ABORT)


def test_a_reported_fault_is_latched_when_the_monitor_is_clear() -> None:
    rig = provoke_rig()
    verdict = rig.monitor.report(FaultCode.CONTROLLER_ERROR, "the controller raised", 0.005)
    assert verdict.latched == FaultCode.CONTROLLER_ERROR
    assert [(t.code, t.detail) for t in verdict.trips] == [
        (FaultCode.CONTROLLER_ERROR, "the controller raised")
    ]
    # The latch holds through clear checks until acknowledged.
    assert rig.advance(PERIOD_S) == Verdict((), FaultCode.CONTROLLER_ERROR)


def test_a_fault_reported_while_latched_is_a_further_fault() -> None:
    rig = provoke_rig()
    rig.monitor.report(FaultCode.INTERNAL_ERROR, "AssertionError: ", 0.005)
    verdict = rig.monitor.report(FaultCode.ESTOP, "pressed", 0.005)  # more severe, but later
    assert verdict.latched == FaultCode.INTERNAL_ERROR
    assert [t.code for t in verdict.trips] == [FaultCode.ESTOP]


def test_a_reported_fault_carries_its_values() -> None:
    rig = provoke_rig()
    verdict = rig.monitor.report(FaultCode.LOOP_OVERRUN, "watchdog", 0.005, {"silent_s": 0.3})
    assert verdict.trips[0].values == {"silent_s": 0.3}


def test_internal_error_ranks_above_controller_error_and_below_every_hardware_fault() -> None:
    assert SEVERITY[FaultCode.INTERNAL_ERROR] == SEVERITY[FaultCode.CONTROLLER_ERROR] + 1
    assert SEVERITY[FaultCode.INTERNAL_ERROR] < SEVERITY[FaultCode.PEDAL_RELEASED]


@pytest.mark.parametrize("t_s", [NAN, INF])
def test_non_finite_loop_time_is_a_controller_error(t_s: float) -> None:
    verdict = SafetyMonitor(MonitorConfig()).check(healthy(t_s))
    assert FaultCode.CONTROLLER_ERROR in codes(verdict)
    assert verdict.stop


def test_a_late_tick_within_the_gap_limit_does_not_trip() -> None:
    # Late by several periods, but the arm ran on one command for less than the gap limit.
    limit_s = MonitorConfig().loop_gap_limit_s
    expect_clear(check_once(overrun_s=4 * PERIOD_S))
    expect_clear(check_once(overrun_s=limit_s - PERIOD_S - 1e-6))


@pytest.mark.parametrize("overrun_s", ["beyond", 0.05, NAN, INF])
def test_a_gap_beyond_the_limit_trips_loop_overrun(overrun_s: float | str) -> None:
    late_s = above(MonitorConfig().loop_gap_limit_s - PERIOD_S) if overrun_s == "beyond" else overrun_s
    expect_latched(check_once(overrun_s=late_s), FaultCode.LOOP_OVERRUN)


def test_the_gap_limit_is_a_time_whatever_the_period() -> None:
    fast = MonitorConfig(loop_period_s=0.001)
    limit_s = fast.loop_gap_limit_s
    expect_clear(check_once(fast, overrun_s=limit_s - 0.001 - 1e-6))
    expect_latched(check_once(fast, overrun_s=above(limit_s - 0.001)), FaultCode.LOOP_OVERRUN)


def test_a_gap_limit_not_longer_than_a_period_is_refused() -> None:
    with pytest.raises(ValueError, match="loop_gap_limit_s"):
        MonitorConfig(loop_gap_limit_s=PERIOD_S)


# ---------------------------------------------------------------------- vertical travel
def travel_rig(config: MonitorConfig | None = None) -> MonitorRig:
    return MonitorRig(config).set(travel_check_active=False, cutter_height_mm=-20.0)


def test_travel_reference_is_the_height_at_the_first_active_tick() -> None:
    rig = travel_rig()
    rig.check()
    expect_clear(rig.advance(0.1))  # before milling, far from anything: not checked
    rig.set(travel_check_active=True, cutter_height_mm=10.0)
    expect_clear(rig.advance(PERIOD_S))  # reference: 10 mm
    descent = limits.VERTICAL_DESCENT_LIMIT_MM
    for height in (13.0, 10.0 - descent, 10.0):  # exactly at the travel limit above, the descent limit below
        rig.set(cutter_height_mm=height)
        expect_clear(rig.advance(PERIOD_S))
    rig.set(cutter_height_mm=above(13.0))
    verdict = rig.advance(PERIOD_S)
    expect_latched(verdict, FaultCode.VERTICAL_TRAVEL_LIMIT)
    assert verdict.trips[0].values["vertical_travel_mm"] == pytest.approx(3.0)


def test_travel_below_the_reference_trips() -> None:
    rig = travel_rig().set(travel_check_active=True, cutter_height_mm=10.0)
    rig.check()
    rig.set(cutter_height_mm=below(10.0 - limits.VERTICAL_DESCENT_LIMIT_MM))
    expect_latched(rig.advance(PERIOD_S), FaultCode.VERTICAL_TRAVEL_LIMIT)


def test_nan_height_is_skipped_and_does_not_become_the_reference() -> None:
    rig = travel_rig().set(travel_check_active=True, cutter_height_mm=NAN)
    expect_clear(rig.check())
    expect_clear(rig.advance(0.05))
    rig.set(cutter_height_mm=5.0)  # the first finite height: the reference
    expect_clear(rig.advance(PERIOD_S))
    rig.set(cutter_height_mm=NAN)
    expect_clear(rig.advance(PERIOD_S))
    rig.set(cutter_height_mm=8.0)
    expect_clear(rig.advance(PERIOD_S))
    rig.set(cutter_height_mm=8.01)
    expect_latched(rig.advance(PERIOD_S), FaultCode.VERTICAL_TRAVEL_LIMIT)


def test_leaving_milling_forgets_the_reference() -> None:
    rig = travel_rig().set(travel_check_active=True, cutter_height_mm=0.0)
    rig.check()
    rig.set(travel_check_active=False, cutter_height_mm=10.0)
    expect_clear(rig.advance(PERIOD_S))
    rig.set(travel_check_active=True)
    expect_clear(rig.advance(PERIOD_S))  # new reference 10 mm
    rig.set(cutter_height_mm=12.5)
    expect_clear(rig.advance(PERIOD_S))


def test_tightened_travel_limit() -> None:
    rig = travel_rig(TIGHT).set(travel_check_active=True, cutter_height_mm=0.0)
    rig.check()
    rig.set(cutter_height_mm=1.0)
    expect_clear(rig.advance(PERIOD_S))
    rig.set(cutter_height_mm=-1.5)
    expect_latched(rig.advance(PERIOD_S), FaultCode.VERTICAL_TRAVEL_LIMIT)


# ---------------------------------------------------------------------- severity ordering
PROVOKE: dict[str, dict[str, Any]] = {
    FaultCode.ESTOP: {"estop_pressed": True},
    FaultCode.VERTICAL_FORCE_LIMIT: {"vertical_force_n": -7.0},
    FaultCode.FEED_FORCE_LIMIT: {"feed_force_n": -31.0, "vertical_force_n": CONTACT_AT_FEED_LIMIT_N},
    FaultCode.SENSOR_INVALID: {"vertical_force_n": NAN},
    FaultCode.SENSOR_STALE: {"sample_age_s": 1.0},
    FaultCode.ARM_COMM_LOST: {"arm_comm_ok": False},
    FaultCode.ARM_FAULT: {"arm_fault": True},
    FaultCode.VERTICAL_TRAVEL_LIMIT: {"cutter_height_mm": 5.0},
    FaultCode.ARM_TRACKING: {"joint_positions_rad": (HOME_RAD[0] + 0.01, *HOME_RAD[1:])},
    FaultCode.SPINDLE_FAULT: {"cutter_fault": True},
    FaultCode.PEDAL_RELEASED: {"pedal_held": False},
    FaultCode.LOOP_OVERRUN: {"overrun_s": 0.05},
    FaultCode.OPERATOR_ABORT: {"abort_requested": True},
}
"""One way to provoke each fault the monitor finds itself, in the second tick of a ``provoke_rig``."""

MASKS = {
    FaultCode.ARM_COMM_LOST: {FaultCode.ARM_FAULT, FaultCode.ARM_TRACKING},
    FaultCode.LOOP_OVERRUN: {FaultCode.ARM_TRACKING},
}
"""An arm that does not answer reports neither its faults nor its joints; across an overrun gap the
arm held by itself, so tracking gives no verdict there."""


def provoke_rig() -> MonitorRig:
    """One healthy tick (travel reference 0 mm; the gate commanded zero joint velocity). Tracking trips
    on the first tick beyond its limit here (persistence 0), so that one tick provokes it as well."""
    rig = MonitorRig(MonitorConfig(arm_tracking_persist_s=0.0)).command([0.0] * DOF)
    expect_clear(rig.check())
    return rig


@pytest.mark.parametrize("code", list(PROVOKE))
def test_each_provocation_trips_its_code_alone(code: str) -> None:
    rig = provoke_rig().set(**PROVOKE[code])
    verdict = rig.advance(PERIOD_S)
    assert set(codes(verdict)) == {code}
    assert verdict.latched == code


PAIRS = [
    (a, b)
    for a, b in itertools.combinations(PROVOKE, 2)
    if not PROVOKE[a].keys() & PROVOKE[b].keys() and b not in MASKS.get(a, ()) and a not in MASKS.get(b, ())
]


@pytest.mark.parametrize(("a", "b"), PAIRS)
def test_two_faults_in_one_tick_latch_the_more_severe(a: str, b: str) -> None:
    rig = provoke_rig().set(**PROVOKE[a], **PROVOKE[b])
    verdict = rig.advance(PERIOD_S)
    most_severe = max((a, b), key=lambda c: SEVERITY[c])
    assert verdict.latched == most_severe
    assert set(codes(verdict)) == {a, b}  # the other is still listed
    assert codes(verdict)[0] == most_severe


def test_many_faults_in_one_tick_are_listed_most_severe_first() -> None:
    together = {
        k: v for code, fields in PROVOKE.items() if code != FaultCode.ARM_COMM_LOST for k, v in fields.items()
    }
    together["vertical_force_n"] = -7.0  # rather than NaN: the force limits need finite forces
    rig = provoke_rig().set(**together)
    verdict = rig.advance(PERIOD_S)
    # Not expected: comm loss (left out), sensor_invalid (finite forces), arm_tracking (masked by the
    # overrun in the same tick).
    left_out = {FaultCode.ARM_COMM_LOST, FaultCode.SENSOR_INVALID, FaultCode.ARM_TRACKING}
    expected = sorted(set(PROVOKE) - left_out, key=SEVERITY.get)
    assert set(codes(verdict)) == set(expected)
    severities = [SEVERITY[c] for c in codes(verdict)]
    assert severities == sorted(severities, reverse=True)
    assert verdict.latched == FaultCode.ESTOP


def test_severity_order_is_the_documented_one() -> None:
    """codes.py: ordered by severity, most severe first; higher SEVERITY is more severe."""
    order = sorted(SEVERITY, key=SEVERITY.__getitem__, reverse=True)
    assert order == [code.value for code in FaultCode]
    assert order[:3] == ["estop", "vertical_force_limit", "feed_force_limit"]


def test_a_later_more_severe_fault_does_not_replace_the_latched_one() -> None:
    rig = provoke_rig().set(pedal_held=False)
    expect_latched(rig.advance(PERIOD_S), FaultCode.PEDAL_RELEASED)
    rig.set(estop_pressed=True)
    verdict = rig.advance(PERIOD_S)
    assert verdict.latched == FaultCode.PEDAL_RELEASED
    assert codes(verdict) == [FaultCode.ESTOP, FaultCode.PEDAL_RELEASED]


# ---------------------------------------------------------------------- latching
def test_a_trip_that_clears_stays_latched_until_acknowledged() -> None:
    """Feed force 31 N for one tick, then back to normal for 1 s: still latched, no trip listed.
    Acknowledge: the next tick is clear."""
    rig = provoke_rig().set(feed_force_n=-31.0, vertical_force_n=CONTACT_AT_FEED_LIMIT_N)
    expect_latched(rig.advance(PERIOD_S), FaultCode.FEED_FORCE_LIMIT)
    rig.unset("feed_force_n", "vertical_force_n")
    rig.advance(1.0)
    assert all(v == Verdict((), FaultCode.FEED_FORCE_LIMIT) for v in rig.verdicts[2:])
    assert rig.monitor.latched == FaultCode.FEED_FORCE_LIMIT
    rig.acknowledge()
    assert rig.monitor.latched is None
    expect_clear(rig.advance(PERIOD_S))
    expect_clear(rig.advance(0.5))


def test_acknowledge_while_the_fault_persists_latches_it_again() -> None:
    rig = provoke_rig().set(pedal_held=False)
    expect_latched(rig.advance(PERIOD_S), FaultCode.PEDAL_RELEASED)
    rig.acknowledge()
    expect_latched(rig.advance(PERIOD_S), FaultCode.PEDAL_RELEASED)


def test_latch_from_outside_holds_until_acknowledged() -> None:
    rig = provoke_rig()
    rig.monitor.report(FaultCode.INSERTION_CONTACT, "contact", 0.005)
    assert rig.advance(PERIOD_S) == Verdict((), FaultCode.INSERTION_CONTACT)
    rig.set(estop_pressed=True)
    assert rig.advance(PERIOD_S).latched == FaultCode.INSERTION_CONTACT
    rig.monitor.report(FaultCode.LOOP_OVERRUN, "watchdog", 0.01)  # a second report does not replace it
    assert rig.monitor.latched == FaultCode.INSERTION_CONTACT
    rig.unset("estop_pressed")
    rig.acknowledge()
    expect_clear(rig.advance(PERIOD_S))


def test_acknowledge_restarts_tracking_supervision() -> None:
    rig = MonitorRig().command([0.0] * DOF)
    expect_clear(rig.check())
    rig.arm_follows = False
    rig.command([0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    rig.monitor.report(FaultCode.OPERATOR_ABORT, "abort", 0.005)
    rig.advance(0.1)  # commanded and stuck for 0.1 s: far beyond the band
    rig.acknowledge()
    # Without the restart the deviation would have been beyond X for Y already: ARM_TRACKING at once.
    expect_clear(rig.advance(PERIOD_S))  # expectation restarted at the measured joints
    expect_clear(rig.advance(0.015 + ARM_TRACKING_PERSIST_S - PERIOD_S))
    expect_latched(rig.advance(PERIOD_S), FaultCode.ARM_TRACKING)


# ---------------------------------------------------------------------- configuration
@pytest.mark.parametrize(
    "changes",
    [
        {"feed_force_limit_n": above(limits.FEED_FORCE_LIMIT_N)},
        {"feed_force_limit_n": 100.0},
        {"feed_force_limit_n": INF},
        {"vertical_force_limit_n": below(limits.VERTICAL_FORCE_LIMIT_N)},
        {"vertical_force_limit_n": -6.24},
        {"vertical_force_limit_n": -INF},
        {"vertical_travel_limit_mm": above(limits.VERTICAL_TRAVEL_LIMIT_MM)},
        {"vertical_travel_limit_mm": INF},
    ],
)
def test_config_refuses_looser_limits(changes: dict[str, float]) -> None:
    with pytest.raises(ValueError, match="loosen"):
        MonitorConfig(**changes)


def test_config_refuses_a_looser_descent_limit() -> None:
    with pytest.raises(ValueError, match="descent limit loosens"):
        MonitorConfig(vertical_descent_limit_mm=above(limits.VERTICAL_DESCENT_LIMIT_MM))
    with pytest.raises(ValueError, match="descent limit loosens"):
        MonitorConfig(vertical_descent_limit_mm=INF)
    assert MonitorConfig(vertical_descent_limit_mm=0.5).vertical_descent_limit_mm == 0.5


FINITE_FIELDS = (
    "feed_force_limit_n",
    "vertical_force_limit_n",
    "vertical_travel_limit_mm",
    "vertical_descent_limit_mm",
    "sensor_period_s",
    "loop_period_s",
    "spindle_at_speed_fraction",
    "arm_time_constant_s",
    "arm_tracking_limit_mm",
    "arm_tracking_persist_s",
)


@pytest.mark.parametrize("field", FINITE_FIELDS)
def test_config_refuses_nan_in_every_field(field: str) -> None:
    with pytest.raises(ValueError, match=f"{field} must be finite"):
        MonitorConfig(**{field: NAN})


@pytest.mark.parametrize(
    "field",
    [
        "feed_force_limit_n",
        "vertical_travel_limit_mm",
        "sensor_period_s",
        "loop_period_s",
        "arm_time_constant_s",
        "arm_tracking_limit_mm",
    ],
)
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_config_refuses_a_zero_or_negative_positive_field(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=f"{field} must be positive"):
        MonitorConfig(**{field: value})


@pytest.mark.parametrize("fraction", [0.0, -0.5, above(1.0)])
def test_config_refuses_an_at_speed_fraction_outside_0_1(fraction: float) -> None:
    with pytest.raises(ValueError, match="spindle_at_speed_fraction"):
        MonitorConfig(spindle_at_speed_fraction=fraction)


def test_config_accepts_an_at_speed_fraction_of_1() -> None:
    assert MonitorConfig(spindle_at_speed_fraction=1.0).spindle_at_speed_fraction == 1.0


def test_config_refuses_a_vertical_limit_of_zero() -> None:
    with pytest.raises(ValueError, match="must be negative"):
        MonitorConfig(vertical_force_limit_n=0.0)


@pytest.mark.parametrize("count", [0, -1, 2.5, True])
def test_config_refuses_a_frozen_count_that_is_not_a_positive_integer(count: object) -> None:
    """No value switches the frozen-sensor check off."""
    with pytest.raises(ValueError, match="frozen_samples"):
        MonitorConfig(frozen_samples=count)  # type: ignore[arg-type]


def test_config_accepts_the_hard_limits_and_tighter_ones() -> None:
    assert MonitorConfig().feed_force_limit_n == limits.FEED_FORCE_LIMIT_N
    assert MonitorConfig().vertical_force_limit_n == limits.VERTICAL_FORCE_LIMIT_N
    assert MonitorConfig().vertical_travel_limit_mm == limits.VERTICAL_TRAVEL_LIMIT_MM
    MonitorConfig(feed_force_limit_n=10.0, vertical_force_limit_n=-1.0, vertical_travel_limit_mm=0.5)


@pytest.mark.parametrize("field", ["feed_force_limit_n", "vertical_force_limit_n"])
def test_config_refuses_a_nan_force_limit(field: str) -> None:
    with pytest.raises(ValueError):
        MonitorConfig(**{field: NAN})


# ---------------------------------------------------------------------- non-finite or malformed arm data
def test_non_finite_joint_state_stops_motion() -> None:
    rig = provoke_rig()
    rig.set(joint_positions_rad=(NAN,) * DOF)
    assert rig.advance(PERIOD_S).stop


@pytest.mark.parametrize("field", ["joint_positions_rad", "joint_velocities_rad_s"])
@pytest.mark.parametrize("bad", [NAN, INF, -INF])
def test_one_non_finite_joint_value_is_an_arm_fault(field: str, bad: float) -> None:
    """One bad value among seven, in the positions or in the velocities, is enough."""
    values = list(HOME_RAD) if field == "joint_positions_rad" else [0.0] * DOF
    values[3] = bad
    verdict = check_once(**{field: tuple(values)})
    expect_latched(verdict, FaultCode.ARM_FAULT)
    assert any("non-finite joint state" in trip.detail for trip in verdict.trips)


def test_one_nan_joint_reading_does_not_disable_tracking_supervision() -> None:
    rig = MonitorRig()
    rig.arm_follows = False  # the arm is stuck
    rig.command([0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    rig.set(joint_positions_rad=(NAN,) * DOF)
    rig.check()  # first tick of the motion: a glitched reading
    rig.unset("joint_positions_rad")
    rig.advance(0.5)
    assert any(v.stop for v in rig.verdicts)


def test_joint_state_of_the_wrong_length_trips_instead_of_raising() -> None:
    rig = provoke_rig()  # commanded seven joint velocities
    rig.set(joint_positions_rad=HOME_RAD[:6], joint_velocities_rad_s=(0.0,) * 6)
    assert rig.advance(PERIOD_S).stop


def test_nan_sample_age_is_stale() -> None:
    expect_latched(check_once(sample_age_s=NAN), FaultCode.SENSOR_STALE)


def test_commanded_accepts_none_and_sequences() -> None:
    monitor = SafetyMonitor(MonitorConfig())
    monitor.commanded(None)
    monitor.commanded([0.1] * DOF)
    monitor.commanded(tuple([0.1] * DOF))
    expect_clear(monitor.check(healthy()))


def test_these_tests_import_only_the_safety_layer() -> None:
    """The monitor, gate and property tests (and their rig) load nothing from cranifsm or drivers."""
    here = Path(__file__).resolve().parent
    probe = (
        "import sys; sys.path.insert(0, sys.argv[1]);"
        "import test_safety_monitor, test_safety_gate, test_safety_properties;"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('cranifsm', 'drivers'));"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe, str(here)], capture_output=True, text=True, timeout=60, check=False
    )
    assert done.returncode == 0, done.stdout + done.stderr
