"""The force sensor's plausibility checks (``safety.plausibility``), as a spec: an honest pair of
channels never disagrees beyond the tolerance, a lie does, a failing arm channel is set aside in free
air instead of being believed, and the dura floor is where the arithmetic of the module puts it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from safety_unit_rig import healthy, sample

from safety.codes import FaultCode
from safety.cross_check import ChannelCheck
from safety.limits import MAX_DURA_STIFFNESS_N_PER_MM, VERTICAL_FORCE_LIMIT_N
from safety.monitor import MonitorConfig, SafetyMonitor
from safety.plausibility import (
    DURA_ALLOWANCE_MM,
    STEP_LATENCY_SAMPLES_MIN,
    ArmChannel,
    ChannelAccuracy,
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
    assert acc.tolerance_n == pytest.approx(acc.qualification_n + 3 * 6.0 / 100 + 0.30)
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
    widens the step check's tolerance by the arm's own range, and the window check's by n_L/N of it
    (3 · (10 + 3 + 6) / 100 = 0.57 N over the 10 N step and the arm's noise): it still sees the lie
    within (5.67 / 15) · 0.5 s = 0.19 s."""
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


COLLISION_N = 819.25
"""Envelope seed 1060's collision in insertion: the cutter's true position crossed the burr hole's edge
zone at 1.2 mm above the lower surface, and the world's collision law pushed back with
200 N/mm · (top − height) = 819 N from one tick to the next; the arm saw it at once, the F/T (2 ticks of
latency) two samples later."""


@pytest.mark.parametrize("latency_samples", [1, 2, 3])
@pytest.mark.parametrize("axis", ["feed", "vertical"])
def test_an_honest_collision_seen_late_by_the_sensor_does_not_trip(latency_samples: int, axis: str) -> None:
    """A true step far beyond any cutting force's rate (819 N within a sample) in free air, as in the
    insertion of envelope seed 1060: the difference is the whole step for the latency's samples, so the
    window mean moves by n_L · 819 / N = 8.2 N per sample of latency, beyond the 5.35 N the former
    fixed-rate term allowed (50 N/s · 5 ms). The arm's own range widens check 1's timing term by it
    (n_L · (819 + 6) / 100 ≥ 8.25 N), as it does check 1b's, and neither trips."""
    rng = np.random.default_rng(11)
    check = qualified(rng, true_feed_n=0.0, true_vertical_n=0.0)
    history: list[float] = []
    for k in range(round(3.0 / PERIOD_S)):
        true_n = 0.0 if k < 200 else COLLISION_N
        history.append(true_n)
        ft_n = history[max(0, len(history) - 1 - latency_samples)] + 0.02 * rng.standard_normal()
        arm_n = true_n + 0.5 * rng.standard_normal()
        quiet_ft, quiet_arm = 0.02 * rng.standard_normal(), 0.5 * rng.standard_normal()
        if axis == "feed":
            seen = check.check(True, True, ft_n, quiet_ft, arm_n, quiet_arm)
        else:
            seen = check.check(True, True, quiet_ft, ft_n, quiet_arm, arm_n)
        assert seen is None, (k, seen)


def test_the_window_tolerance_grows_with_the_arms_range_only() -> None:
    """T = T_q + n_L · (R_arm + 2 · Z_NOISE · σ_arm) / N + D: 5.28 N at R_arm = 0, 5.37 N over the arm's
    noise range in steady cutting (~3 N), 30 N more for a 1000 N range."""
    acc = ChannelAccuracy()
    assert acc.tolerance_n == pytest.approx(acc.qualification_n + 3 * 6.0 / 100 + 0.30)
    assert acc.tolerance_n == pytest.approx(5.28, abs=0.01)
    assert acc.window_tolerance_n(3.0) == pytest.approx(5.37, abs=0.01)
    assert acc.window_tolerance_n(1000.0) - acc.tolerance_n == pytest.approx(30.0)


def test_a_lie_is_seen_by_the_window_check_whatever_the_true_force_does_meanwhile() -> None:
    """A +15 N vertical lie that appears with a true 100 N step of the vertical force (the arm sees the
    step at once, the F/T 3 samples late, plus the lie). The step widens both checks: check 1b's by
    3 · 106 · 0.06 = 19 N, beyond the lie; check 1's by 3 · 106 / 100 = 3.2 N, to T = 8.4 N. The lie
    is still seen by check 1: the first 3 samples add −85 N each to the window's sum (the step not yet
    in the F/T), then +15 N each, so the mean crosses T after m = 3 + (100 · T + 255) / 15 = 76 samples
    (0.38 s; with the former fixed T of 5.35 N: 56)."""
    rng = np.random.default_rng(12)
    check = qualified(rng, true_feed_n=0.0, true_vertical_n=0.0)
    history: list[float] = []
    for k in range(round(2.0 / PERIOD_S)):
        true_n = 0.0 if k < 200 else 100.0
        history.append(true_n)
        lie_n = 15.0 if k >= 200 else 0.0
        ft_n = history[max(0, len(history) - 4)] + lie_n + 0.02 * rng.standard_normal()
        arm_n = true_n + 0.5 * rng.standard_normal()
        seen = check.check(True, True, 0.02 * rng.standard_normal(), ft_n, 0.5 * rng.standard_normal(), arm_n)
        if seen is not None:
            break
    assert seen is not None and seen.axis == "vertical" and seen.mean_n > 0.0 and not seen.step
    assert seen.tolerance_n == pytest.approx(8.4, abs=0.1)
    expected = 3 + (100 * seen.tolerance_n + 3 * 85) / 15
    assert abs((k - 200 + 1) - expected) <= 2, (k - 200 + 1, expected)


def test_a_drift_is_seen_when_it_reaches_the_tolerance() -> None:
    rng = np.random.default_rng(3)
    check = qualified(rng)
    seen, t = feed(check, 30.0, rng=rng, ft_drift_n_s=(0.0, 0.5), start_s=FREE_AIR_S)
    # The window mean lags the drift by half a window: 5.37 N / 0.5 N/s + 0.25 s = 10.99 s.
    assert seen is not None and seen.axis == "vertical"
    assert 10.3 <= t <= 11.6


def test_a_lie_under_the_tolerance_is_not_seen() -> None:
    """A 4.5 N lie (under T = 5.28–5.37 N) that builds up over 2 s: its short-window step is r·(k + N)/2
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
