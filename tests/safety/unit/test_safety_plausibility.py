"""The force sensor's plausibility checks (``safety.plausibility``), as a spec: an honest pair of
channels never disagrees beyond the tolerance, a lie does, a failing arm channel is set aside in free
air instead of being believed, and the dura floor is where the arithmetic of the module puts it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from safety_unit_rig import healthy, sample

from safety.codes import FaultCode
from safety.limits import MAX_DURA_STIFFNESS_N_PER_MM, VERTICAL_FORCE_LIMIT_N
from safety.monitor import MonitorConfig, SafetyMonitor
from safety.plausibility import (
    DURA_ALLOWANCE_MM,
    STEP_LATENCY_SAMPLES_MIN,
    ArmChannel,
    ChannelAccuracy,
    ChannelCheck,
    Disagreement,
    dura_floor_mm,
)

PERIOD_S = 0.005
FREE_AIR_S = 1.0
"""The test's free-air stretch after the tare, before the forces come up (the qualification window
is the first 0.5 s of it)."""


def feed(
    check: ChannelCheck,
    seconds: float,
    *,
    rng: np.random.Generator,
    true_feed_n: float = -10.0,
    true_vertical_n: float = 2.0,
    arm_bias_n: tuple[float, float] = (0.0, 0.0),
    arm_noise_n: float = 0.5,
    ft_lie: tuple[float, float] = (0.0, 0.0),
    ft_drift_n_s: tuple[float, float] = (0.0, 0.0),
    start_s: float = 0.0,
) -> tuple[Disagreement | None, float]:
    """Feed ``seconds`` of samples; the first disagreement and its time (None, end time if none)."""
    for k in range(round(seconds / PERIOD_S)):
        t = k * PERIOD_S
        in_air = start_s + t < FREE_AIR_S
        tf, tv = (0.0, 0.0) if in_air else (true_feed_n, true_vertical_n)
        ft_f = tf + 0.02 * rng.standard_normal() + ft_lie[0] + ft_drift_n_s[0] * t
        ft_v = tv + 0.02 * rng.standard_normal() + ft_lie[1] + ft_drift_n_s[1] * t
        arm_f = tf + arm_bias_n[0] + arm_noise_n * rng.standard_normal()
        arm_v = tv + arm_bias_n[1] + arm_noise_n * rng.standard_normal()
        seen = check.check(True, True, ft_f, ft_v, arm_f, arm_v)
        if seen is not None:
            return seen, t
    return None, seconds


def qualified(rng: np.random.Generator, **kwargs: float | tuple[float, float]) -> ChannelCheck:
    check = ChannelCheck(ChannelAccuracy())
    seen, _ = feed(check, FREE_AIR_S, rng=rng, **kwargs)  # type: ignore[arg-type]
    assert seen is None and check.channel is ArmChannel.QUALIFIED
    return check


def test_the_tolerances_are_the_docstrings_arithmetic() -> None:
    acc = ChannelAccuracy()
    assert acc.window_samples == 100
    assert acc.sample_std_n == pytest.approx(math.sqrt(0.5**2 + 0.02**2 + 0.0625**2 / 12))
    assert acc.qualification_n == pytest.approx(4.5 + 6 * acc.sample_std_n / 10, abs=1e-9)
    assert acc.qualification_n == pytest.approx(4.80, abs=0.01)
    assert acc.tolerance_n == pytest.approx(acc.qualification_n + 0.25 + 0.30)
    assert DURA_ALLOWANCE_MM == pytest.approx(-VERTICAL_FORCE_LIMIT_N / MAX_DURA_STIFFNESS_N_PER_MM) == 1.5
    assert dura_floor_mm(0.37, 0.5) == pytest.approx(-0.63)


@pytest.mark.parametrize("bias", [(4.0, -4.0), (-4.0, 4.0), (0.0, 0.0)])
def test_honest_channels_never_disagree(bias: tuple[float, float]) -> None:
    """A 4σ arm bias and both channels' noise over ten minutes: no disagreement."""
    rng = np.random.default_rng(1)
    check = qualified(rng, arm_bias_n=bias)
    seen, _ = feed(check, 600.0, rng=rng, arm_bias_n=bias, start_s=FREE_AIR_S)
    assert seen is None


@pytest.mark.parametrize("axis", [0, 1])
@pytest.mark.parametrize("lie_n", [15.0, -15.0])
def test_a_15_n_bias_is_seen_by_the_step_check_within_four_samples(axis: int, lie_n: float) -> None:
    """The lie appears while cutting (the forces up for a second): the difference's short-window mean
    departs from its baseline by 15·m/k after m samples, past T_step (2.5 N with the arm's noise range
    over the windows, ~3 N) at m = ceil(20 · 2.5 / 15) = 4: the fourth sample, 15 ms after the first."""
    rng = np.random.default_rng(2)
    check = qualified(rng)
    seen, _ = feed(check, 1.0, rng=rng, start_s=FREE_AIR_S)
    assert seen is None
    lie = (lie_n, 0.0) if axis == 0 else (0.0, lie_n)
    seen, t = feed(check, 5.0, rng=rng, ft_lie=lie, start_s=FREE_AIR_S + 1.0)
    assert seen is not None and seen.axis == ("feed", "vertical")[axis] and seen.step
    assert np.sign(seen.mean_n) == np.sign(lie_n) and abs(seen.mean_n) > seen.tolerance_n
    assert seen.tolerance_n == pytest.approx(2.5, abs=0.3)
    assert t <= 3 * PERIOD_S + 1e-9
    # Reported once: the sensor is known to lie, and the operator must be able to acknowledge.
    again, _ = feed(check, 2.0, rng=rng, ft_lie=lie, start_s=FREE_AIR_S)
    assert again is None and check.found == seen


@pytest.mark.parametrize("lie_n", [15.0, -15.0])
def test_a_15_n_bias_with_the_force_step_is_seen_within_a_fifth_of_the_window(lie_n: float) -> None:
    """A lie that comes with a true step of the force (here: the forces come up in the same sample)
    widens the step check's tolerance by the arm's own range; the window check still sees it within
    (5.35 / 15) · 0.5 s = 0.18 s."""
    rng = np.random.default_rng(2)
    check = qualified(rng)
    seen, t = feed(check, 5.0, rng=rng, ft_lie=(lie_n, 0.0), start_s=FREE_AIR_S)
    assert seen is not None and seen.axis == "feed"
    assert t <= 0.2


def test_the_step_tolerance_is_the_docstrings_arithmetic() -> None:
    acc = ChannelAccuracy()
    assert (acc.step_samples, acc.latency_samples) == (20, STEP_LATENCY_SAMPLES_MIN) == (20, 3)
    noise = 6 * acc.sample_std_n * math.sqrt(1 / 20 + 1 / 100)
    assert noise == pytest.approx(0.735, abs=0.005)
    drift = 0.03 * 120 * 0.005 / 60
    assert acc.step_tolerance_n(0.0) == pytest.approx(noise + 3 * 6.0 * 0.06 + drift)
    assert acc.step_tolerance_n(3.0) == pytest.approx(noise + 3 * 9.0 * 0.06 + drift)
    slow = ChannelAccuracy(ft_latency_s=0.03)  # a stated latency beyond the floor is used
    assert slow.latency_samples == 6


@pytest.mark.parametrize("latency_samples", [0, 1, 3])
@pytest.mark.parametrize("step_n", [30.0, -30.0])
def test_an_honest_force_step_seen_late_by_the_sensor_does_not_trip(
    latency_samples: int, step_n: float
) -> None:
    """The cutter runs into the hole (the feed falls from −30 N, the limit, to 0 within a sample) or
    the cut comes up at once: the arm sees it at once, the F/T up to STEP_LATENCY_SAMPLES_MIN samples
    later. The difference is then the whole step for those samples; the arm's own range widens the
    step tolerance by it, and neither check trips."""
    rng = np.random.default_rng(7)
    check = qualified(rng)
    before, after = (-30.0, 0.0) if step_n > 0 else (0.0, -30.0)
    history: list[float] = []
    for k in range(round(3.0 / PERIOD_S)):
        true_n = before if k < 200 else after
        history.append(true_n)
        ft_n = history[max(0, len(history) - 1 - latency_samples)] + 0.02 * rng.standard_normal()
        arm_n = true_n + 0.5 * rng.standard_normal()
        seen = check.check(True, True, ft_n, 2.0, arm_n, 2.0 + 0.5 * rng.standard_normal())
        assert seen is None, (k, seen)


def test_a_drift_is_seen_when_it_reaches_the_tolerance() -> None:
    rng = np.random.default_rng(3)
    check = qualified(rng)
    seen, t = feed(check, 30.0, rng=rng, ft_drift_n_s=(0.0, 0.5), start_s=FREE_AIR_S)
    # The window mean lags the drift by half a window: 5.35 N / 0.5 N/s + 0.25 s = 10.95 s.
    assert seen is not None and seen.axis == "vertical"
    assert 10.3 <= t <= 11.6


def test_a_lie_under_the_tolerance_is_not_seen() -> None:
    """A 4.5 N lie (under T = 5.35 N) that builds up over 2 s: its short-window step is r·(k + N)/2
    samples = 2.25 N/s · 0.3 s = 0.68 N, under T_step; the true force is then off by it."""
    rng = np.random.default_rng(4)
    check = qualified(rng)
    seen, _ = feed(check, 2.0, rng=rng, ft_drift_n_s=(2.25, -2.25), start_s=FREE_AIR_S)
    assert seen is None
    seen, _ = feed(check, 60.0, rng=rng, ft_lie=(4.5, -4.5), start_s=FREE_AIR_S + 2.0)
    assert seen is None


def test_a_4_5_n_lie_that_appears_at_once_is_seen_by_the_step_check() -> None:
    rng = np.random.default_rng(4)
    check = qualified(rng)
    seen, _ = feed(check, 1.0, rng=rng, start_s=FREE_AIR_S)
    assert seen is None
    seen, t = feed(check, 1.0, rng=rng, ft_lie=(4.5, 0.0), start_s=FREE_AIR_S + 1.0)
    assert seen is not None and seen.step and t <= 0.1


@pytest.mark.parametrize(
    ("kwargs", "why"),
    [({"arm_bias_n": (6.0, 0.0)}, "bias beyond"), ({"arm_noise_n": 3.0}, "noise")],
)
def test_an_arm_beyond_its_stated_accuracy_is_set_aside_in_free_air(
    kwargs: dict[str, float | tuple[float, float]], why: str
) -> None:
    rng = np.random.default_rng(5)
    check = ChannelCheck(ChannelAccuracy())
    seen, _ = feed(check, 60.0, rng=rng, **kwargs)  # type: ignore[arg-type]
    assert seen is None
    assert check.channel is ArmChannel.DISQUALIFIED and why in check.note
    # Once set aside it judges nothing, not even a real lie: the kinematic bound is then the only one.
    assert check.check(True, True, 20.0, 2.0, 0.0, 2.0) is None


def test_a_force_sensor_off_zero_in_free_air_does_not_blame_the_arm() -> None:
    """An F/T lie during the qualification window: the window is dropped, the arm stays in the running
    and qualifies as soon as the F/T reads zero; the lie is then seen."""
    rng = np.random.default_rng(6)
    check = ChannelCheck(ChannelAccuracy())
    for _ in range(200):
        assert check.check(True, True, 3.0, 0.0, 0.5 * rng.standard_normal(), 0.0) is None
    assert check.channel is ArmChannel.QUALIFYING
    for _ in range(100):
        assert check.check(True, True, 0.0, 0.0, 0.5 * rng.standard_normal(), 0.0) is None
    assert check.channel is ArmChannel.QUALIFIED
    seen = None
    for _ in range(100):
        seen = seen or check.check(True, True, 15.0, 0.0, 0.5 * rng.standard_normal(), 0.0)
    assert seen is not None and seen.axis == "feed"


def test_no_estimate_and_no_tare_judge_nothing() -> None:
    check = ChannelCheck(ChannelAccuracy())
    for _ in range(500):
        assert check.check(True, True, 20.0, -20.0, math.nan, math.nan) is None
        assert check.check(False, True, 20.0, -20.0, 0.0, 0.0) is None
    assert check.channel is ArmChannel.WAITING


@pytest.mark.parametrize("field", ["arm_noise_n", "arm_bias_n", "ft_noise_n", "window_s", "sample_period_s"])
@pytest.mark.parametrize("value", [-1.0, math.nan, math.inf])
def test_accuracies_must_be_finite_and_non_negative(field: str, value: float) -> None:
    with pytest.raises(ValueError):
        ChannelAccuracy(**{field: value})


# --------------------------------------------------------------------------------------------------
# In the monitor


def test_the_monitor_trips_force_implausible_below_the_dura_floor() -> None:
    monitor = SafetyMonitor(MonitorConfig(surface_rise_mm=0.5))
    contact = 0.37
    floor = dura_floor_mm(contact, 0.5)
    above = monitor.check(
        healthy(contact_height_mm=contact, floor_check_active=True, cutter_height_mm=floor + 0.01)
    )
    assert FaultCode.FORCE_IMPLAUSIBLE not in [t.code for t in above.trips]
    inactive = monitor.check(
        healthy(contact_height_mm=contact, floor_check_active=False, cutter_height_mm=floor - 0.5)
    )
    assert FaultCode.FORCE_IMPLAUSIBLE not in [t.code for t in inactive.trips]
    below = monitor.check(
        healthy(contact_height_mm=contact, floor_check_active=True, cutter_height_mm=floor - 0.01)
    )
    assert below.latched == FaultCode.FORCE_IMPLAUSIBLE
    assert "dura floor" in below.trips[0].detail


def test_the_monitor_trips_force_implausible_when_the_channels_disagree() -> None:
    monitor = SafetyMonitor(MonitorConfig())
    rng = np.random.default_rng(7)
    for k in range(100):  # free air: the arm qualifies
        verdict = monitor.check(
            healthy(
                k * PERIOD_S,
                sample_values=sample(k),
                feed_force_n=0.0,
                vertical_force_n=0.0,
                arm_feed_force_n=0.5 * rng.standard_normal(),
                arm_vertical_force_n=0.5 * rng.standard_normal(),
                travel_check_active=False,
            )
        )
        assert verdict.latched is None
    assert monitor.channel_check.channel is ArmChannel.QUALIFIED
    latched = None
    for k in range(100, 200):  # the sensor reads 15 N less feed force than the arm
        verdict = monitor.check(
            healthy(
                k * PERIOD_S,
                sample_values=sample(k),
                # Reached at 100 N/s, as a cut's force rises (a one-sample step to −10 N would trip the
                # stopping margin's predicted feed force first).
                feed_force_n=-min(10.0, 0.5 * (k - 99)),
                arm_feed_force_n=-25.0 + 0.5 * rng.standard_normal(),
                arm_vertical_force_n=2.0 + 0.5 * rng.standard_normal(),
                travel_check_active=False,
            )
        )
        latched = latched or verdict.latched
    assert latched == FaultCode.FORCE_IMPLAUSIBLE


def test_the_descent_limit_holds_while_the_cutter_lifts_out() -> None:
    """In the retraction's lift only the upward travel limit is off: a cutter rising out is meant to."""
    monitor = SafetyMonitor(MonitorConfig())
    monitor.check(healthy(cutter_height_mm=0.0))
    rising = monitor.check(
        healthy(cutter_height_mm=10.0, travel_check_active=False, descent_check_active=True)
    )
    assert rising.latched is None
    falling = monitor.check(
        healthy(cutter_height_mm=-2.0, travel_check_active=False, descent_check_active=True)
    )
    assert falling.latched == FaultCode.VERTICAL_TRAVEL_LIMIT
