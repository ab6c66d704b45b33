"""The vertical force limit holds for the sheath's contact, whatever the cut's vertical component
(issue 17): the sensor reads the contact plus k·|F_feed|, so the monitor trips on the contact floor
``sensed − CUT_VERTICAL_FRACTION_MAX·|feed|`` (``safety.limits``), with no help from the controller."""

from __future__ import annotations

import math

import pytest
from safety_unit_rig import codes, healthy, sample

from safety import limits
from safety.codes import FaultCode
from safety.limits import CUT_VERTICAL_FRACTION_MAX, VERTICAL_FORCE_LIMIT_N, contact_floor_n
from safety.monitor import MonitorConfig, SafetyMonitor


def verdict(config: MonitorConfig | None = None, **changes: object):  # type: ignore[no-untyped-def]
    return SafetyMonitor(config or MonitorConfig()).check(healthy(**changes))


def test_a_sensor_reading_minus_5_1_n_while_the_contact_is_minus_6_1_n_trips_the_vertical_limit() -> None:
    """A burr pushing up by 1 N (k = 0.067 at a 15 N feed) hides the dura's load: the old check on the
    reading (−5.1 N > −6 N) let it pass."""
    feed_n, k = -15.0, 1.0 / 15.0
    contact_n = -6.1
    sensed_n = contact_n + k * abs(feed_n)
    assert sensed_n == pytest.approx(-5.1) and sensed_n > VERTICAL_FORCE_LIMIT_N
    v = verdict(feed_force_n=feed_n, vertical_force_n=sensed_n)
    assert v.latched == FaultCode.VERTICAL_FORCE_LIMIT and v.stop
    trip = next(t for t in v.trips if t.code == FaultCode.VERTICAL_FORCE_LIMIT)
    assert trip.values["contact_floor_n"] == pytest.approx(sensed_n - CUT_VERTICAL_FRACTION_MAX * 15.0)
    assert trip.values["contact_floor_n"] <= contact_n  # the floor is below the true contact: sound


@pytest.mark.parametrize("k", [0.0, 0.1, 0.2, CUT_VERTICAL_FRACTION_MAX])
@pytest.mark.parametrize("feed_n", [-5.0, -10.0, -15.0, -20.0])
def test_a_contact_on_its_set_point_never_trips_within_the_physical_window(k: float, feed_n: float) -> None:
    """The contact at 2 N under any burr within the bound, at feeds up to 20 N (hard spots on the
    paper's 5–15 N set-points): the floor 2 − (bound − k)·|F| ≥ 2 − 0.3·20 = −4 N stays within."""
    sensed_n = 2.0 + k * abs(feed_n)
    assert not verdict(feed_force_n=feed_n, vertical_force_n=sensed_n).trips


def test_the_window_where_a_burr_without_a_cut_component_trips_is_the_documented_one() -> None:
    """k = 0 at the 2 N set-point: the floor reaches −6 N at |F| = 8/0.3 = 26.7 N (limits.py)."""
    edge_n = (2.0 - VERTICAL_FORCE_LIMIT_N) / CUT_VERTICAL_FRACTION_MAX
    assert edge_n == pytest.approx(26.667, abs=1e-3)
    assert not verdict(feed_force_n=-(edge_n - 0.01), vertical_force_n=2.0).trips
    assert FaultCode.VERTICAL_FORCE_LIMIT in codes(
        verdict(feed_force_n=-(edge_n + 0.01), vertical_force_n=2.0)
    )


def test_a_burr_at_rest_has_no_cut_component() -> None:
    """The spindle stopped (insertion, or after a fault): a feed reading is no cut, the limit holds for
    the reading itself. An unknown speed counts as turning."""
    resting = {"spindle_speed_rpm": 0.0, "spindle_required": False, "pedal_required": False}
    assert not verdict(feed_force_n=-25.0, vertical_force_n=-5.9, **resting).trips
    assert FaultCode.VERTICAL_FORCE_LIMIT in codes(
        verdict(feed_force_n=-25.0, vertical_force_n=-6.01, **resting)
    )
    unknown = {**resting, "spindle_speed_rpm": math.nan}
    assert FaultCode.VERTICAL_FORCE_LIMIT in codes(
        verdict(feed_force_n=-25.0, vertical_force_n=-5.9, **unknown)
    )


def test_the_floor_counts_the_feed_up_to_the_feed_limit_only() -> None:
    assert contact_floor_n(2.0, -1e9, 0.3) == pytest.approx(2.0 - 0.3 * limits.FEED_FORCE_LIMIT_N)
    assert contact_floor_n(2.0, math.inf, 0.3) == pytest.approx(2.0 - 0.3 * limits.FEED_FORCE_LIMIT_N)
    assert contact_floor_n(2.0, 10.0, 0.3) == pytest.approx(-1.0)  # |feed|: either sign


def test_a_profile_may_raise_the_bound_and_never_lower_it() -> None:
    tighter = MonitorConfig(cut_vertical_fraction_max=0.4)
    # 2 − 0.4·15 = −4 N: clear. −0.5 N at 15 N: −6.5 N at 0.4 trips, −5.0 N at 0.3 does not.
    assert not verdict(tighter, feed_force_n=-15.0, vertical_force_n=2.0).trips
    assert FaultCode.VERTICAL_FORCE_LIMIT in codes(
        verdict(tighter, feed_force_n=-15.0, vertical_force_n=-0.5)
    )
    assert not verdict(feed_force_n=-15.0, vertical_force_n=-0.5).trips
    for looser in (0.2, 0.0, -0.1, math.nan):
        with pytest.raises(ValueError, match="loosens"):
            MonitorConfig(cut_vertical_fraction_max=looser)
    with pytest.raises(ValueError, match="finite"):
        MonitorConfig(cut_vertical_fraction_max=math.inf)


def test_a_feed_over_its_limit_latches_the_feed_code_when_only_the_margin_puts_the_floor_low() -> None:
    """A −40 N feed reading with the vertical on its set-point: the floor is 2 − 0.3·30 = −7 N, but the
    feed is the cause and its reaction (stop, back off) removes the cut's component: feed_force_limit."""
    v = verdict(feed_force_n=-40.0, vertical_force_n=2.0)
    assert v.latched == FaultCode.FEED_FORCE_LIMIT and v.stop
    assert FaultCode.VERTICAL_FORCE_LIMIT not in codes(v)


def test_a_reading_itself_below_the_limit_trips_vertical_even_with_the_feed_over_its_limit() -> None:
    v = verdict(feed_force_n=-40.0, vertical_force_n=-6.5)
    assert FaultCode.VERTICAL_FORCE_LIMIT in codes(v) and FaultCode.FEED_FORCE_LIMIT in codes(v)
    assert v.latched == FaultCode.VERTICAL_FORCE_LIMIT


def test_a_feed_spike_latches_the_feed_code_when_only_the_margin_puts_the_predicted_floor_low() -> None:
    """The matrix's −40 N spike in milling (a −10 N cut): the vertical reads +3.07 N, so the floor is
    3.07 − 0.3·30 = −5.93 N, within the limit, but it fell by 0.3·(30 − 10) = 6 N in one sample and the
    stopping margin extrapolates the clamped −10 N/s over its 35 ms to −6.28 N. Its cause is the feed
    over its limit, as for the sampled floor: feed_force_limit, and no vertical trip."""
    monitor = SafetyMonitor(MonitorConfig())
    assert not monitor.check(healthy(0.0, feed_force_n=-10.0, vertical_force_n=3.07)).trips
    v = monitor.check(healthy(0.005, feed_force_n=-50.0, vertical_force_n=3.07, sample_values=sample(1)))
    assert v.latched == FaultCode.FEED_FORCE_LIMIT and v.stop
    assert FaultCode.VERTICAL_FORCE_LIMIT not in codes(v)
