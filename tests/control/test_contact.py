"""The cut's vertical component and the sheath's contact (``cranifsm.control.contact``): identified from
the two readings at the start of milling, bounded, and failing toward the bone, never the dura."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cranifsm.control.base import ForceSetpoints
from cranifsm.control.baseline import PidMillingController, PidSettings
from cranifsm.control.contact import (
    CONFIDENCE_SIGMAS,
    FALLBACK_FRACTION,
    MAX_STANDARD_ERROR,
    MAX_WINDOW_S,
    MIN_WINDOW_S,
    ContactState,
    CutComponentEstimator,
)
from cranifsm.control.hybrid import HybridController, HybridSettings
from safety.limits import CUT_VERTICAL_FRACTION_MAX

PERIOD_S = 0.005
FEED_N = 15.0
CONTACT_N = 2.0


def feed_build_up(t_s: float, ramp_s: float = 1.5) -> float:
    """|F_feed| building up from 0 to 15 N over ``ramp_s``, then held (N)."""
    return FEED_N * min(t_s / ramp_s, 1.0)


def run(
    fraction: float,
    *,
    noise_n: float = 0.03,
    seconds: float = 6.0,
    feed: object = feed_build_up,
    seed: int = 1,
) -> tuple[CutComponentEstimator, list[bool]]:
    """An estimator fed the readings of a sheath held at 2 N (vertical axis still) under a cut of
    ``fraction``, with the sensor's noise and 1/16 N resolution on both axes."""
    rng = np.random.default_rng(seed)
    estimator = CutComponentEstimator(FEED_N)
    estimator.start(0.0)
    holding = []
    for n in range(round(seconds / PERIOD_S)):
        t = n * PERIOD_S
        magnitude = feed(t)  # type: ignore[operator]
        feed_n = -magnitude + noise_n * rng.standard_normal()
        vertical_n = CONTACT_N + fraction * magnitude + noise_n * rng.standard_normal()
        feed_n, vertical_n = round(feed_n * 16) / 16, round(vertical_n * 16) / 16
        holding.append(estimator.update(t, feed_n, vertical_n))
    return estimator, holding


@pytest.mark.parametrize("fraction", [0.0, 0.1, 0.1685, 0.25, -0.2])
def test_a_known_fraction_is_identified_once_the_feed_has_built_up(fraction: float) -> None:
    estimator, holding = run(fraction)
    assert estimator.state is ContactState.IDENTIFIED
    assert estimator.fraction == pytest.approx(fraction, abs=0.005)
    # The axis is held from the first milling tick until the window closes, then released for good.
    closed = holding.index(False)
    assert all(holding[:closed]) and not any(holding[closed:])
    assert estimator.closed_s is not None and MIN_WINDOW_S <= estimator.closed_s < MAX_WINDOW_S
    assert estimator.closed_s == pytest.approx(closed * PERIOD_S)
    # The contact it implies is the sheath's, whatever the feed.
    assert estimator.contact_n(-FEED_N, CONTACT_N + fraction * FEED_N) == pytest.approx(CONTACT_N, abs=0.1)


def test_nothing_is_estimated_before_the_window_opens() -> None:
    estimator = CutComponentEstimator(FEED_N)
    assert estimator.state is ContactState.WAITING and estimator.fraction == 0.0
    assert estimator.update(0.0, -10.0, 4.0) is False
    assert estimator.contact_n(-10.0, 4.0) == 4.0


def test_no_feed_force_at_all_falls_back_to_the_bound_toward_the_bone() -> None:
    """No spread in |F_feed| (the cutter never met bone): nothing to fit; at the window's end +bound."""
    estimator, holding = run(0.1, noise_n=0.0, feed=lambda t: 0.0, seconds=MAX_WINDOW_S + 1.0)
    assert estimator.state is ContactState.FALLBACK
    assert estimator.fraction == FALLBACK_FRACTION == CUT_VERTICAL_FRACTION_MAX
    assert holding.index(False) * PERIOD_S == pytest.approx(MAX_WINDOW_S, abs=PERIOD_S)
    # Held at +bound, the contact the controller holds is at least the set-point for any cut within it.
    for k in (-CUT_VERTICAL_FRACTION_MAX, 0.0, CUT_VERTICAL_FRACTION_MAX):
        reading = 2.0 + FALLBACK_FRACTION * FEED_N  # what the loop holds the reading at
        assert reading - k * FEED_N >= 2.0 - 1e-12


def test_a_feed_force_that_never_builds_up_closes_on_its_upper_confidence_limit() -> None:
    """3 N of the 15 N set-point: the window ends on time, on k̂ + 2σ_k (toward the bone), not on the
    bound's 0.3 (which would press a 0.1 burr's sheath on with 2 + 0.2·15 = 5 N)."""
    estimator, _ = run(0.1, feed=lambda t: 3.0 * min(t, 1.0), seconds=MAX_WINDOW_S + 1.0)
    assert estimator.state is ContactState.CONSERVATIVE
    fitted = estimator.fit()
    assert fitted is not None
    assert estimator.fraction == pytest.approx(fitted[0] + CONFIDENCE_SIGMAS * fitted[1])
    assert 0.1 <= estimator.fraction < 0.2


@pytest.mark.parametrize("fraction", [0.5, -0.45, 1.0])
def test_a_fraction_beyond_the_physical_bound_is_not_believed(fraction: float) -> None:
    """A slope no burr can have (a lying sensor, a contact that moved) falls back to +bound; it is not
    clamped to the bound's nearer end, which for −0.45 would push the sheath toward the dura."""
    estimator, _ = run(fraction)
    assert estimator.state is ContactState.FALLBACK
    assert estimator.fraction == CUT_VERTICAL_FRACTION_MAX


def test_a_noisier_sensor_holds_the_axis_longer_and_a_too_noisy_one_falls_back() -> None:
    """The window closes on the fit's standard error, not on time: 0.2 N of noise (10× the default
    sensor's) closes later than 0.03 N, still right; 0.5 N never gets σ_k down to the bound within the
    longest window and closes on its upper confidence limit (toward the bone)."""
    quiet, quiet_holding = run(0.15, noise_n=0.03)
    noisier, noisier_holding = run(0.15, noise_n=0.2, seconds=MAX_WINDOW_S + 1.0)
    too_noisy, _ = run(0.15, noise_n=0.5, seconds=MAX_WINDOW_S + 1.0)
    assert quiet.state is noisier.state is ContactState.IDENTIFIED
    assert noisier.fraction == pytest.approx(0.15, abs=0.005)
    assert noisier_holding.index(False) > quiet_holding.index(False)
    assert noisier.standard_error is not None and noisier.standard_error <= MAX_STANDARD_ERROR
    assert too_noisy.state is ContactState.CONSERVATIVE
    assert 0.15 <= too_noisy.fraction <= CUT_VERTICAL_FRACTION_MAX


def test_the_travel_term_keeps_a_sloped_surface_out_of_the_estimate() -> None:
    """A lower surface rising under the cutter: the contact falls by 0.5 N per mm of path (a 0.1 slope
    on the sheath's 5 N/mm) while the feed builds up and the cutter travels at 0.1 mm/s. Without the
    travel the fit reads it as a negative k; with it, k̂ is the cut's (0.1)."""

    def readings(with_travel: bool) -> CutComponentEstimator:
        estimator = CutComponentEstimator(FEED_N)
        estimator.start(0.0)
        travel = 0.0
        for n in range(round(4.0 / PERIOD_S)):
            t = n * PERIOD_S
            velocity = 0.1 * min(t / 1.5, 1.0) + 0.01  # the feed accelerating from slow, as it starts
            magnitude = feed_build_up(t)
            vertical = CONTACT_N - 0.5 * travel + 0.1 * magnitude
            estimator.update(t, -magnitude, vertical, velocity if with_travel else 0.0)
            travel += velocity * PERIOD_S
        return estimator

    with_travel, without = readings(True).fraction, readings(False).fraction
    assert without < 0.1 - 0.002  # the rising surface read as part of the cut's component
    assert abs(with_travel - 0.1) < 0.2 * abs(without - 0.1)


def test_non_finite_readings_are_skipped() -> None:
    estimator = CutComponentEstimator(FEED_N)
    estimator.start(0.0)
    for n in range(round(3.0 / PERIOD_S)):
        t = n * PERIOD_S
        f = feed_build_up(t)
        feed_n, vertical_n = (-f, 2.0 + 0.1 * f) if n % 7 else (math.nan, math.nan)
        estimator.update(t, feed_n, vertical_n)
    assert estimator.state is ContactState.IDENTIFIED
    assert estimator.fraction == pytest.approx(0.1, abs=1e-9)


SETPOINTS = ForceSetpoints(vertical_n=2.0, feed_magnitude_n=FEED_N, vref_mm_s=0.2)


@pytest.mark.parametrize(
    "make",
    [
        lambda: HybridController(HybridSettings(), SETPOINTS, PERIOD_S),
        lambda: PidMillingController(PidSettings(), SETPOINTS, PERIOD_S),
    ],
    ids=["hybrid", "pid"],
)
def test_both_controllers_hold_the_axis_then_act_on_the_contact(make: object) -> None:
    """A feed building up under a 0.2 cut with the contact at 2 N: both controllers command no vertical
    velocity while identifying, then report k̂ and act on the contact (≈ 0 mm/s: it is on its
    set-point), where a loop on the reading (4.8 N) would drive the sheath down hard."""
    controller = make()  # type: ignore[operator]
    controller.reset(0.0)
    controller.engage(0.0, 2.0)
    vertical = []
    fractions = []
    for n in range(1, round(4.0 / PERIOD_S)):
        t = n * PERIOD_S
        f = feed_build_up(t)
        out = controller.mill(t, -f, 2.0 + 0.2 * f)
        vertical.append(out.vertical_velocity_mm_s)
        fractions.append(out.cut_vertical_fraction)
    closed = next(i for i, k in enumerate(fractions) if k != 0.0)
    assert all(v == 0.0 for v in vertical[:closed])
    assert fractions[-1] == pytest.approx(0.2, abs=1e-6)
    assert max(abs(v) for v in vertical[closed:]) < 0.01


DRAG_N = 0.8
"""The sheath's sliding drag at 2 N on the envelope's roughest bone (μ 0.4): no cut, no vertical part."""


def test_the_sheath_drag_is_taken_off_the_feed_before_the_cut_component() -> None:
    """|F_feed| = cut + D: the estimate is vertical − k̂·(|F_feed| − D̂); without D̂ it was k·D low (the
    loop then held the true contact 0.135 N above its set-point for this burr)."""
    fraction = 0.1685
    estimator, _ = run(fraction, feed=lambda t: DRAG_N + feed_build_up(t))
    assert estimator.fraction == pytest.approx(fraction, abs=0.005)  # a constant offset: into c
    vertical_n = CONTACT_N + fraction * FEED_N
    assert estimator.contact_n(-(FEED_N + DRAG_N), vertical_n) == pytest.approx(
        CONTACT_N - estimator.fraction * DRAG_N + (fraction - estimator.fraction) * FEED_N
    )
    estimator.sheath_drag(DRAG_N)
    assert estimator.drag_n == DRAG_N
    assert estimator.contact_n(-(FEED_N + DRAG_N), vertical_n) == pytest.approx(CONTACT_N, abs=0.005 * FEED_N)
    estimator.sheath_drag(math.nan)  # no drag known: 0, the estimate low, the contact toward the bone
    assert estimator.drag_n == 0.0


@pytest.mark.parametrize(
    "make",
    [
        lambda: HybridController(HybridSettings(), SETPOINTS, PERIOD_S),
        lambda: PidMillingController(PidSettings(), SETPOINTS, PERIOD_S),
    ],
    ids=["hybrid", "pid"],
)
def test_both_controllers_take_the_drag_they_are_told_off_the_feed(make: object) -> None:
    """Told the drag (``control.base.sheath_drag``), both act on the contact on its set-point (≈ 0 mm/s),
    where without it they would read it k·D low and push the sheath up onto the bone."""
    from cranifsm.control.base import sheath_drag

    def run_one(tell: bool) -> tuple[float, float]:
        controller = make()  # type: ignore[operator]
        controller.reset(0.0)
        controller.engage(0.0, 2.0)
        if tell:
            sheath_drag(controller, DRAG_N)
        out = None
        for n in range(1, round(6.0 / PERIOD_S)):
            t = n * PERIOD_S
            f = feed_build_up(t)
            out = controller.mill(t, -(f + DRAG_N), 2.0 + 0.2 * f)
        assert out is not None
        return out.vertical_velocity_mm_s, controller.contact.drag_n  # type: ignore[attr-defined]

    told_mm_s, told_drag_n = run_one(True)
    assert abs(told_mm_s) < 0.01 and told_drag_n == DRAG_N
    # Untold, the drag comes from the window's intercept against the contact held when it opened (2 N):
    # without it the estimate would be 0.16 N low and the loop would press the sheath up.
    untold_mm_s, untold_drag_n = run_one(False)
    assert abs(untold_mm_s) < 0.01
    assert untold_drag_n == pytest.approx(DRAG_N, abs=0.01)


def feed_cut_window(
    estimators: tuple[CutComponentEstimator, ...],
    rng: np.random.Generator,
    drag_n: float,
    contact_n: float,
    fraction: float,
) -> None:
    """4 s of a cut building (``feed_build_up``) over a sheath drag ``drag_n``, the contact at
    ``contact_n`` plus ``fraction`` of the cut, into every estimator (noise 0.03 N, 1/16 N steps)."""
    for n in range(round(4.0 / PERIOD_S)):
        t = n * PERIOD_S
        cut = feed_build_up(t)
        feed_n = round((-(cut + drag_n) + 0.03 * rng.standard_normal()) * 16) / 16
        vertical_n = round((contact_n + fraction * cut + 0.03 * rng.standard_normal()) * 16) / 16
        for estimator in estimators:
            estimator.update(t, feed_n, vertical_n)


def hold_before_window(estimator: CutComponentEstimator, rng: np.random.Generator, held_n: float) -> None:
    """The loop's last 40 engage ticks: the sheath held at ``held_n``, no cut (``held``)."""
    for n in range(40):
        estimator.held(-0.2 + n * PERIOD_S, round((held_n + 0.03 * rng.standard_normal()) * 16) / 16)


@pytest.mark.parametrize("fraction", [0.05, 0.1, 0.2])
@pytest.mark.parametrize("drag_n", [0.2, 0.8])
def test_an_unmeasured_drag_comes_from_the_windows_intercept(fraction: float, drag_n: float) -> None:
    """The approach measured no drag (the cutter met bone at once): the sheath drags ``drag_n`` in the
    feed reading from the first tick, with no vertical part. With the contact held when the window
    opened (2 N) the intercept tells D̂, and the contact estimate at the set-point's feed is off by
    far less than the k·D of D̂ = 0 (0.01–0.16 N); without it D̂ stays 0. Noise 0.03 N, 1/16 N steps,
    eight seeds."""
    errors, untold = [], []
    for seed in range(8):
        rng = np.random.default_rng(seed)
        estimators = (CutComponentEstimator(FEED_N, CONTACT_N), CutComponentEstimator(FEED_N))
        for estimator in estimators:
            estimator.start(0.0)
        feed_cut_window(estimators, rng, drag_n, CONTACT_N, fraction)
        told, blind = estimators
        assert told.state is blind.state is ContactState.IDENTIFIED
        assert 0.0 <= told.drag_n <= 0.4 * CONTACT_N and blind.drag_n == 0.0
        at_setpoint = (-(FEED_N + drag_n), CONTACT_N + fraction * FEED_N)
        errors.append(told.contact_n(*at_setpoint) - CONTACT_N)
        untold.append(blind.contact_n(*at_setpoint) - CONTACT_N)
    rms_n = float(np.sqrt(np.mean(np.square(errors))))
    assert float(np.mean(untold)) == pytest.approx(-fraction * drag_n, abs=0.02)
    assert rms_n < max(0.5 * fraction * drag_n, 0.01)


@pytest.mark.parametrize("offset_n", [-0.05, 0.05])
def test_the_intercept_drag_is_against_the_contact_the_loop_held_not_its_set_point(offset_n: float) -> None:
    """The loop held the sheath ``offset_n`` off its set-point when the window opened (its own wander;
    the default goat world at 0.1 mm/s, seed 1000: +0.025 N). Against the set-point the intercept reads
    that offset as drag, D̂ off by offset/k (0.5 N here; clamped at 0) and the contact estimate off
    by the whole offset; against the mean of the readings the loop held (``held``) D̂ is the drag.
    Noise 0.03 N, 1/16 N steps, eight seeds."""
    fraction, drag_n, held_n = 0.1, 0.4, CONTACT_N + offset_n
    measured, assumed = [], []
    for seed in range(8):
        rng = np.random.default_rng(seed)
        estimators = (CutComponentEstimator(FEED_N, CONTACT_N), CutComponentEstimator(FEED_N, CONTACT_N))
        told, _ = estimators
        hold_before_window(told, rng, held_n)
        assert told.held_contact_n == pytest.approx(held_n, abs=0.03)
        for estimator in estimators:
            estimator.start(0.0)
        feed_cut_window(estimators, rng, drag_n, held_n, fraction)
        told.held(10.0, 5.0)  # ignored once the window has opened
        assert told.held_contact_n == pytest.approx(held_n, abs=0.03)
        at_setpoint = (-(FEED_N + drag_n), held_n + fraction * FEED_N)  # the contact still held_n
        measured.append(told.contact_n(*at_setpoint) - held_n)
        assumed.append(estimators[1].contact_n(*at_setpoint) - held_n)
    # From the held readings: k̂'s and F_0's noise only (each ~0.01 N here).
    assert float(np.sqrt(np.mean(np.square(measured)))) < 0.02
    # Against the set-point the estimate is off by the offset (toward the set-point), or by k·D where
    # D̂ is clamped at 0: the loop would then hold the contact there.
    assert float(np.mean(assumed)) * np.sign(-offset_n) > 0.035


def identified(
    drag_n: float, told_n: float, held_n: float, seed: int, fraction: float = 0.1
) -> CutComponentEstimator:
    """An estimator told the approach's drag ``told_n`` and held readings at ``held_n`` before its
    window, fed a cut building over a true drag ``drag_n`` with the sheath at 2 N (noise 0.03 N,
    1/16 N steps)."""
    rng = np.random.default_rng(seed)
    estimator = CutComponentEstimator(FEED_N, CONTACT_N)
    hold_before_window(estimator, rng, held_n)
    estimator.sheath_drag(told_n)
    estimator.start(0.0)
    feed_cut_window((estimator,), rng, drag_n, CONTACT_N, fraction)
    assert estimator.state is ContactState.IDENTIFIED
    return estimator


def test_an_intercept_inside_the_physics_overrules_a_measured_drag_with_a_cut_in_it() -> None:
    """The approach measured 0.7 N (a cut that began in its baseline window, under the bound) against a
    drag of 0.4 N: told that, the estimate held the contact k·0.3 N = 0.03 N low. The window's intercept,
    against the contact the loop held (2 N), lies inside (0, 0.8 N) and is taken: the contact at the
    set-point's feed within a third of that. Eight seeds."""
    errors = []
    for seed in range(8):
        estimator = identified(0.4, 0.7, CONTACT_N, seed)
        errors.append(estimator.contact_n(-(FEED_N + 0.4), CONTACT_N + 0.1 * FEED_N) - CONTACT_N)
    assert float(np.sqrt(np.mean(np.square(errors)))) < 0.01


def test_an_intercept_at_the_bound_keeps_the_measured_drag() -> None:
    """The contact moved 0.1 N between the held readings and the window (the engagement loop still
    moving): the intercept reads it as 1.0 N more drag, beyond the 0.8 N the sheath can drag, which
    says F_0 is off; the approach's measured drag (0.4 N) is kept, and the contact estimate is right."""
    for seed in range(4):
        estimator = identified(0.4, 0.4, CONTACT_N + 0.1, seed)
        assert estimator.drag_n == 0.4
        assert estimator.contact_n(-(FEED_N + 0.4), CONTACT_N + 0.1 * FEED_N) == pytest.approx(
            CONTACT_N, abs=0.02
        )


def test_a_still_window_on_a_sloping_surface_raises_the_contact_past_110_percent() -> None:
    """The bound behind the envelope's vertical start peaks (docs/controller.md, *The vertical tail*):
    a window that holds the axis still over a travel s_w on a lower surface of slope σ under a sheath
    of tangent stiffness K_s raises the contact by K_s·|σ|·s_w. Envelope dog 0.2 mm/s seed 1055's start
    (σ = −0.40, K_s = 4.8 N/mm, the feed building to 10 N over 1.5 s while the cutter accelerates to
    0.25 mm/s): the window, which must wait for the feed to build up, travels past the 0.2/(K_s·|σ|)
    = 0.10 mm that 110 % of 2 N allows (here ~0.3 mm), and the contact ends above 110 %: a still
    window cannot keep the start within 110 % on such a slope, whatever k̂ is."""
    stiffness_n_per_mm, slope, fraction = 4.8, 0.4, 0.12
    rng = np.random.default_rng(3)
    estimator = CutComponentEstimator(10.0)
    estimator.start(0.0)
    travel_mm = feed_mm_s = 0.0
    contact = CONTACT_N
    for n in range(round(MAX_WINDOW_S / PERIOD_S)):
        t = n * PERIOD_S
        contact = CONTACT_N + stiffness_n_per_mm * slope * travel_mm
        magnitude = 10.0 * min(t / 1.5, 1.0)
        feed_n = round((-magnitude + 0.04 * rng.standard_normal()) * 16) / 16
        vertical_n = round((contact + fraction * magnitude + 0.04 * rng.standard_normal()) * 16) / 16
        if not estimator.update(t, feed_n, vertical_n, feed_mm_s):
            break
        feed_mm_s = 0.036 + 0.214 * min(t / 1.5, 1.0)
        travel_mm += feed_mm_s * PERIOD_S
    assert estimator.state is ContactState.IDENTIFIED
    assert estimator.fraction == pytest.approx(fraction, abs=0.01)  # the travel term keeps k̂ right
    allowed_mm = 0.1 * CONTACT_N / (stiffness_n_per_mm * slope)
    assert travel_mm > 2.0 * allowed_mm
    assert contact > 1.1 * CONTACT_N
