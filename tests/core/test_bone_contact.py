"""The approach's contact test (``cranifsm.procedure.bone_contact``) worked by hand: the sheath's sliding
drag is not contact, a rise above it is, the absolute bound holds from the first sample."""

from __future__ import annotations

import math

import pytest

from cranifsm.procedure.bone_contact import (
    BASELINE_DELAY_S,
    BASELINE_TRACK_S,
    BASELINE_WINDOW_S,
    CONTACT_NOISE_Z,
    ONSET_NOISE_Z,
    RELEASE_NOISE_Z,
    SHEATH_FRICTION_MAX,
    BoneContact,
)

TICK_S = 0.005
NOISE_N = 0.03
VERTICAL_N = 2.0


def fresh() -> BoneContact:
    c = BoneContact()
    c.reset(0.0, NOISE_N)
    return c


def slide(c: BoneContact, drag_n: float, until_s: float, from_s: float = 0.0) -> float:
    """Feed a constant drag from ``from_s`` to ``until_s``; returns the next sample's time."""
    t = from_s
    while t < until_s:
        assert not c.update(t, drag_n, VERTICAL_N), t
        t += TICK_S
    return t


def test_the_absolute_threshold_is_the_most_drag_plus_five_sigma() -> None:
    c = fresh()
    assert not c.update(0.0, 0.5, VERTICAL_N)
    assert c.threshold_n == pytest.approx(SHEATH_FRICTION_MAX * VERTICAL_N + CONTACT_NOISE_Z * NOISE_N)
    assert c.threshold_n == pytest.approx(0.95)
    assert c.update(TICK_S, 0.96, VERTICAL_N)  # over it, even inside the baseline window: contact
    assert c.contact


def test_a_steady_drag_is_not_contact_and_sets_the_baseline() -> None:
    c = fresh()
    t = slide(c, 0.4, BASELINE_DELAY_S + BASELINE_WINDOW_S + 2.0)
    assert c.baseline_n == pytest.approx(0.4)
    # Relative threshold: the drag plus 5 σ (σ the tare's: the window's samples are all equal).
    assert c.threshold_n == pytest.approx(0.4 + CONTACT_NOISE_Z * NOISE_N)
    assert not c.update(t, 0.4 + CONTACT_NOISE_Z * NOISE_N - 1e-9, VERTICAL_N)
    assert c.update(t + TICK_S, 0.4 + CONTACT_NOISE_Z * NOISE_N + 0.01, VERTICAL_N)


def test_a_small_cut_above_a_low_drag_is_seen_that_the_absolute_bound_would_miss() -> None:
    c = fresh()
    t = slide(c, 0.2, BASELINE_DELAY_S + BASELINE_WINDOW_S + 0.5)
    assert c.update(t, 0.2 + 0.5, VERTICAL_N)  # 0.7 N: below the absolute 0.95 N
    assert SHEATH_FRICTION_MAX * VERTICAL_N + CONTACT_NOISE_Z * NOISE_N > 0.7


def test_a_harder_pressed_sheath_drags_more_without_reading_as_contact() -> None:
    c = fresh()
    t = slide(c, 0.4, BASELINE_DELAY_S + BASELINE_WINDOW_S + 0.5)
    # The vertical force rises by 0.5 N: the drag may rise by up to 0.4 × 0.5 N.
    assert not c.update(t, 0.4 + 0.15, VERTICAL_N + 0.5)
    assert c.threshold_n == pytest.approx(0.4 + SHEATH_FRICTION_MAX * 0.5 + CONTACT_NOISE_Z * NOISE_N)


def test_a_noisy_window_widens_the_threshold() -> None:
    c = fresh()
    t = 0.0
    n = 0
    while t < BASELINE_DELAY_S + BASELINE_WINDOW_S:
        c.update(t, 0.4 + (0.1 if n % 2 else -0.1), VERTICAL_N)  # ±0.1 N: σ ≈ 0.1 N > the tare's
        t += TICK_S
        n += 1
    assert not c.update(t, 0.4 + 4.0 * 0.1, VERTICAL_N)
    assert c.threshold_n > 0.4 + CONTACT_NOISE_Z * 0.1


def test_non_finite_samples_are_ignored_and_contact_latches() -> None:
    c = fresh()
    assert not c.update(0.0, math.nan, VERTICAL_N)
    assert not c.update(0.0, 1.0, math.inf)
    assert c.update(TICK_S, 5.0, VERTICAL_N)
    assert c.update(2 * TICK_S, 0.0, VERTICAL_N)  # latched
    c.reset(1.0, NOISE_N)
    assert not c.contact and c.baseline_n is None


def test_a_cut_that_starts_at_once_is_found_though_it_builds_during_the_window() -> None:
    # Measured on the envelope's dog seed 1007 at 0.1 mm/s (a 4.5 mm skull, the cutter already in bone):
    # the drag and the cut building through its 0.15 s lag from the first ticks settled at 1.29 N. Its
    # rise during the baseline window once read as noise and lifted the threshold to the force's own
    # level: the approach ran out of travel (engagement_failed). Here: 0.27 N drag, a 0.75 N cut.
    c = BoneContact()
    c.reset(0.0, 0.012)
    t = 0.0
    found = None
    while t < 2.0 and found is None:
        force = 0.27 + 0.75 * (1.0 - math.exp(-max(t - 0.01, 0.0) / 0.15))
        if c.update(t, force, VERTICAL_N):
            found = t
        t += TICK_S
    assert found is not None and found <= BASELINE_DELAY_S + BASELINE_WINDOW_S + 0.01
    assert c.threshold_n < 0.27 + 0.75 / 2.0  # far below the settled 1.02 N


def test_the_drag_handed_on_is_the_flat_baseline_bounded_by_the_most_the_sheath_can_drag() -> None:
    """``drag_n`` (the contact estimate's D̂, ``control.contact``): the baseline when it is a flat
    slide below 0.4 × the window's vertical force; 0 before a baseline, 0 when the baseline reaches
    that bound (no drag does: a cut that began in the window, envelope dog seed 1039's 0.84 N against
    0.40 N) and 0 when the feed rose through the window (a cut that began in it)."""
    c = fresh()
    assert c.drag_n == 0.0
    slide(c, 0.5, BASELINE_DELAY_S + BASELINE_WINDOW_S + 0.5)
    assert c.drag_n == pytest.approx(0.5)
    c = fresh()
    slide(c, 0.79, BASELINE_DELAY_S + BASELINE_WINDOW_S + 0.5)  # just under 0.4 × 2 N: a drag
    assert c.drag_n == pytest.approx(0.79)
    c = fresh()
    slide(c, 0.9, BASELINE_DELAY_S + BASELINE_WINDOW_S + 0.5)  # at or above 0.4 × 2 N: a cut in it
    assert c.baseline_n == pytest.approx(0.9) and c.drag_n == 0.0
    c = fresh()  # a feed rising 0.3 N across the window, each step within the threshold
    t = 0.0
    while t < BASELINE_DELAY_S + BASELINE_WINDOW_S + 0.02:
        force = 0.4 + 0.3 * min(max(t - BASELINE_DELAY_S, 0.0) / BASELINE_WINDOW_S, 1.0)
        assert not c.update(t, force, VERTICAL_N)
        t += TICK_S
    assert c.baseline_n is not None and c.drag_n == 0.0


STEP_N = 0.0625
"""The simulated sensor's resolution (1/16 N)."""


def quantised(force_n: float) -> float:
    return round(force_n / STEP_N) * STEP_N


def test_a_quiet_quantised_drag_that_reads_one_step_up_now_and_then_is_not_contact() -> None:
    # Measured on envelope goat seed 1092 (σ 0.0155 N): the drag read 0.2859 N and now and then the
    # next level, 0.3484 N, one step above the baseline and above its 5σ; taken for contact, the ramp
    # ran in air and the feed met the face at the 0.5 mm/s cap (204 % of |F_d|).
    c = BoneContact()
    c.reset(0.0, 0.0098, STEP_N)
    t = slide(c, quantised(0.27), BASELINE_DELAY_S + BASELINE_WINDOW_S + 0.5)
    baseline_n = c.baseline_n
    assert baseline_n == pytest.approx(quantised(0.27))
    assert not c.update(t, quantised(0.27) + STEP_N, VERTICAL_N)  # one step up: noise and rounding
    assert c.threshold_n == pytest.approx(baseline_n + CONTACT_NOISE_Z * 0.0098 + STEP_N)
    assert c.update(t + TICK_S, quantised(0.27) + 2 * STEP_N, VERTICAL_N)  # two steps: a cut


def test_without_a_stated_resolution_the_same_step_reads_as_contact() -> None:
    c = BoneContact()
    c.reset(0.0, 0.0098)
    t = slide(c, quantised(0.27), BASELINE_DELAY_S + BASELINE_WINDOW_S + 0.5)
    assert c.update(t, quantised(0.27) + STEP_N, VERTICAL_N)


def test_a_drifting_bias_over_a_long_approach_is_tracked_not_taken_for_contact() -> None:
    # Measured on envelope goat seed 1038: an 11 s approach on a sensor drifting 0.19 N/min moved the
    # quantised drag up a whole step past the window's baseline, and the next step read as contact.
    c = BoneContact()
    c.reset(0.0, 0.0126, STEP_N)
    drift_n_per_s = 0.2 / 60.0
    t = 0.0
    while t < 55.0:  # the longest approach: 1 mm at 0.018 mm/s
        flip = 0.03 if int(t / TICK_S) % 37 == 0 else 0.0  # now and then a noise peak rounds up
        assert not c.update(t, quantised(0.48 + drift_n_per_s * t + flip), VERTICAL_N), t
        t += TICK_S
    assert c.baseline_n is not None
    assert c.baseline_n == pytest.approx(0.48 + drift_n_per_s * t, abs=STEP_N)

    # ... and a cut building at the approach speed is found within a cut lag of its start.
    def cut_n(elapsed_s: float) -> float:  # a 4 mm dog skull at the approach speed: 0.9 N
        return 0.9 * (1.0 - math.exp(-elapsed_s / 0.15))

    start_s = t
    before_n = c.baseline_n
    while not c.update(t, quantised(0.48 + drift_n_per_s * t + cut_n(t - start_s)), VERTICAL_N):
        t += TICK_S
        assert t - start_s < 0.15
    # The tracking absorbed a tenth of the rise at most (module docstring: t/T).
    assert c.baseline_n - before_n <= 0.1 * cut_n(t - start_s) + STEP_N * (t - start_s) / BASELINE_TRACK_S


def test_the_vertical_axis_is_held_until_the_baseline_is_known() -> None:
    # A cutter that met bone at once builds up to the drag's whole bound before the absolute test
    # counts it: until the baseline window is over, a cut may be building unseen.
    c = fresh()
    assert c.rising
    t = 0.0
    while t < BASELINE_DELAY_S + BASELINE_WINDOW_S - TICK_S / 2:
        c.update(t, 0.3, VERTICAL_N)
        assert c.rising, t
        t += TICK_S
    c.update(t, 0.3, VERTICAL_N)
    assert c.baseline_n is not None
    assert not c.rising  # a flat drag after the window: the loop holds the contact again


def test_a_rise_above_the_onset_level_holds_the_axis_before_it_counts_as_contact() -> None:
    c = fresh()
    t = slide(c, 0.4, BASELINE_DELAY_S + BASELINE_WINDOW_S + 1.0)
    assert not c.rising
    onset_n = 0.4 + ONSET_NOISE_Z * NOISE_N
    assert not c.update(t, onset_n - 1e-6, VERTICAL_N)
    assert not c.rising
    assert not c.update(t + TICK_S, onset_n + 0.01, VERTICAL_N)  # above the onset, below contact
    assert c.rising and not c.contact
    assert not c.update(t + 2 * TICK_S, 0.4, VERTICAL_N)  # back to the drag: noise, the loop resumes
    assert not c.rising


def test_a_rise_across_the_window_of_four_sigma_is_a_cut_not_drag() -> None:
    # Envelope dog seed 1111 (σ 0.0755 N): the cut began in the window and rose 0.44 N across it, under
    # the 5σ·√2 = 0.53 N once used, and read as 0.81 N of drag against 0.33 N. 4σ·√2 is over 3σ·√2.
    c = fresh()
    rise_n = 4.0 * NOISE_N * math.sqrt(2.0)
    t = 0.0
    while t < BASELINE_DELAY_S + BASELINE_WINDOW_S + 0.02:
        force = 0.4 + rise_n * min(max(t - BASELINE_DELAY_S, 0.0) / BASELINE_WINDOW_S, 1.0)
        assert not c.update(t, force, VERTICAL_N)
        t += TICK_S
    assert c.baseline_n is not None and c.drag_n == 0.0


def test_a_flat_quantised_drag_one_step_up_at_the_window_end_is_still_drag() -> None:
    # A quiet sensor (σ 0.012 N, 1/16 N steps): a flat drag's last window sample one step above its
    # first is over 3σ·√2 = 0.05 N alone; the step is allowed for.
    c = BoneContact()
    c.reset(0.0, 0.012, STEP_N)
    t = 0.0
    while t < BASELINE_DELAY_S + BASELINE_WINDOW_S + 0.02:
        last = t + TICK_S >= BASELINE_DELAY_S + BASELINE_WINDOW_S - 1e-9
        force = quantised(0.26) + (STEP_N if last else 0.0)
        assert not c.update(t, force, VERTICAL_N)
        t += TICK_S
    assert c.drag_n == pytest.approx(quantised(0.26), abs=STEP_N)


def test_a_building_cut_that_reads_one_step_flat_under_the_onset_keeps_the_axis_held() -> None:
    """Envelope dog 0.1 mm/s seed 1039: a cut building at once read one quantisation level for two
    samples, under the onset level, and the loop, let go, drove down on its push. Held until a sample
    is back at the drag (baseline + 1σ); a single sample of noise over the onset is let go at once."""
    c = fresh()
    t = slide(c, 0.4, BASELINE_DELAY_S + BASELINE_WINDOW_S + 1.0)
    onset_n = 0.4 + ONSET_NOISE_Z * NOISE_N
    release_n = 0.4 + RELEASE_NOISE_Z * NOISE_N
    assert not c.update(t, onset_n + 0.01, VERTICAL_N)
    assert c.rising
    for i in range(1, 4):  # under the onset, above the drag: still a cut building
        assert not c.update(t + i * TICK_S, onset_n - 0.03, VERTICAL_N)
        assert c.rising, i
    assert not c.update(t + 4 * TICK_S, release_n - 1e-3, VERTICAL_N)  # back at the drag
    assert not c.rising


def test_a_quiet_quantised_drag_hides_its_noise_from_the_tare_and_the_window_not_from_the_slide() -> None:
    """Envelope goat 0.1 mm/s seed 1048: a quiet sensor read the tare flat (σ 0) and the window too, so
    the threshold was the baseline plus one step. The drag read 0.4406 N and, one sample in 35, the level
    below; the baseline, their mean, sat 0.0014 N under the level, and the first reading one level up
    (0.5031 N) cleared it by that much: contact 2.9 s before the cut, the ramp then ran in air (true feed
    RMSE 4.02 %, the envelope's worst). The slide's downward residuals show the noise the tare missed."""
    level_n = 0.4406
    c = BoneContact()
    c.reset(0.0, 0.0, STEP_N)
    t = 0.0
    n = 0
    while t < 1.75:
        reading_n = level_n - (STEP_N if n % 35 == 17 else 0.0)
        assert not c.update(t, reading_n, VERTICAL_N), t
        t += TICK_S
        n += 1
    assert c.baseline_n is not None and c.baseline_n < level_n
    assert c.sigma_n > 0.01  # two levels in 35 samples: the slide's noise, where the tare saw none
    assert not c.update(t, level_n + STEP_N, VERTICAL_N)  # one level up: noise and rounding
    assert not c.contact
    # ... and the cut, when it comes, is found as it builds (a 4 mm skull at the approach speed: 0.9 N).
    start_s = t = t + TICK_S
    while not c.update(t, quantised(level_n + 0.9 * (1.0 - math.exp(-(t - start_s) / 0.15))), VERTICAL_N):
        t += TICK_S
        assert t - start_s < 0.1


def drifting_drag(c: BoneContact, until_s: float, tared_s: float) -> float:
    """Envelope dog 0.1 mm/s seed 1192 (with calibration-sized insertion): a 14.5 s slide on a 0.78 N
    drag that the sensor's bias, drifting since the tare ``tared_s`` before, reads 0.81-0.88 N, the two
    levels alternating (the upper one more and more often) and the vertical reading alternating between
    1.9859 and 1.9234 N (one step). Returns the next sample's time."""
    t = 0.0
    n = 0
    while t < until_s:
        upper = n % 4 != 0 if t > 3.0 else n % 2 == 0
        reading_n = 0.8766 if upper else 0.8141
        vertical_n = 1.9234 if n % 7 == 0 else 1.9859
        assert not c.update(t, reading_n, vertical_n, DRIFT_N_PER_S * (tared_s + t)), t
        t += TICK_S
        n += 1
    return t


DRIFT_N_PER_S = 0.2 / 60.0
"""The envelope's most sensor drift (0.2 N/min, ``control.drift.RATED_DRIFT_N_PER_MIN``)."""


def test_a_drag_read_through_a_drifted_bias_past_the_sheaths_bound_is_not_contact() -> None:
    # Seed 1192: the drag read 0.88 N, over the 0.4 × 1.92 N the sheath can drag: the feed reading
    # carries the bias drifted since the tare, 38 s before. One reading a level up (0.9391 N) with the
    # vertical reading a step down cleared the absolute threshold, 0.4 × 1.9234 + 5σ + Δ/2 = 0.933 N:
    # contact 9 s before the cut (true RMSE 11.4 % vertical, 21.2 % feed). The bound allows the drift.
    tared_s = 23.5
    c = BoneContact()
    c.reset(0.0, 0.0264, STEP_N)
    t = drifting_drag(c, 14.5, tared_s)
    assert not c.update(t, 0.9391, 1.9234, DRIFT_N_PER_S * (tared_s + t))
    assert c.threshold_n > 0.9391 + STEP_N
    # ... and the cut it then meets is found as it builds.
    start_s = t = t + TICK_S
    while not c.update(
        t,
        quantised(0.8766 + 0.9 * (1.0 - math.exp(-(t - start_s) / 0.15))),
        1.9859,
        DRIFT_N_PER_S * (tared_s + t),
    ):
        t += TICK_S
        assert t - start_s < 0.15


def test_a_flat_drag_read_past_the_sheaths_bound_by_the_drift_is_not_contact_one_level_up() -> None:
    """The same mechanism on a quiet sensor (σ 0.0098 N), where the slide's noise does not widen the
    threshold: the drag reads 0.8766 N flat, over 0.4 × 1.9859 N by the bias drifted over the 38 s
    since the tare. The relative test allows one level up (rounding); the absolute one allows it only
    with the drift, 0.2 N/min × 38 s on both axes, 0.18 N; read as the true force it is contact."""
    tared_s = 23.5
    for allowance, contact in ((True, False), (False, True)):
        c = BoneContact()
        c.reset(0.0, 0.0098, STEP_N)
        t = 0.0
        while t < 14.5:
            drift_n = DRIFT_N_PER_S * (tared_s + t) if allowance else 0.0
            assert not c.update(t, 0.8766, 1.9859, drift_n), t
            t += TICK_S
        drift_n = DRIFT_N_PER_S * (tared_s + t) if allowance else 0.0
        assert c.update(t, 0.8766 + STEP_N, 1.9859, drift_n) is contact


def test_a_real_slow_two_step_rise_on_a_quiet_sensor_still_counts() -> None:
    """A quiet sensor (σ 0.0098 N at rest, 1/16 N steps) whose drag reads the level below one sample
    in 100; a cut builds slowly, reads one level up for 50 ms, then two: contact at the first sample two
    levels up. (A σ floor of Δ/√12 = 0.018 N made the threshold the baseline + 0.153 N, over two steps,
    and this cut counted only at its third.)"""
    level_n = quantised(0.27)
    c = BoneContact()
    c.reset(0.0, 0.0098, STEP_N)
    t = 0.0
    n = 0
    while t < 5.0:
        assert not c.update(t, level_n - (STEP_N if n % 100 == 50 else 0.0), VERTICAL_N), t
        t += TICK_S
        n += 1
    for _ in range(10):
        assert not c.update(t, level_n + STEP_N, VERTICAL_N), t
        t += TICK_S
    assert c.update(t, level_n + 2 * STEP_N, VERTICAL_N)


def test_a_cut_that_began_in_the_window_and_levels_off_under_the_threshold_keeps_the_axis_held() -> None:
    """Envelope dog 0.1 mm/s seed 1039: the cutter met bone at once, the cut rose 0.63 → 0.94 N across
    the baseline window and levelled off near 1 N, between the release and the onset levels. The
    baseline, the window's mean (0.85 N), carried half the rise, so a sample a little under it read
    "back at the drag" and the axis was let go: the loop drove the sheath down on the cut's push for
    80 ms before the contact counted (true vertical RMSE 6.90 %; 3.52 % held). The release level lies
    under the window's start (the baseline less its least-squares lift), where the drag was."""
    c = fresh()
    rise_n = 0.3
    t = 0.0
    window_end_s = BASELINE_DELAY_S + BASELINE_WINDOW_S
    while t < window_end_s - TICK_S / 2:
        force = 0.6 + rise_n * min(max(t - BASELINE_DELAY_S, 0.0) / BASELINE_WINDOW_S, 1.0)
        assert not c.update(t, force, VERTICAL_N)
        t += TICK_S
    dip_n = 0.6 + rise_n / 2 + 0.5 * NOISE_N  # the window's mean plus half a σ: noise on the cut
    assert not c.update(t, dip_n, VERTICAL_N)
    baseline_n = c.baseline_n
    assert baseline_n is not None and dip_n < baseline_n + RELEASE_NOISE_Z * NOISE_N
    assert c.rising  # the dip is not the drag: that lies under the window's start
    onset_n = c.threshold_n - (CONTACT_NOISE_Z - ONSET_NOISE_Z) * NOISE_N
    levelled_n = onset_n - 0.01  # levelled off under the onset level, above the baseline + 1σ
    for _ in range(40):
        t += TICK_S
        assert not c.update(t, levelled_n, VERTICAL_N)
        assert c.rising, t
    assert not c.update(t + TICK_S, 0.6, VERTICAL_N)  # back at the window's start: the drag, let go
    assert not c.rising


def test_a_single_sample_over_the_onset_is_let_go_after_the_bias_drifted_up() -> None:
    """The release level follows the tracked drag (less the window's rise, a constant): a bias that drifted
    up by several noise σ over a long approach does not keep the axis held after a sample of noise."""
    c = fresh()
    t = slide(c, 0.4, BASELINE_DELAY_S + BASELINE_WINDOW_S)
    drift_n = 0.15  # 5σ in 45 s (0.2 N/min)
    end_s = t + 45.0
    while t < end_s:
        assert not c.update(t, 0.4 + drift_n * (t / end_s), VERTICAL_N)
        t += TICK_S
    assert not c.rising
    baseline_n = c.baseline_n
    assert baseline_n is not None and baseline_n > 0.4 + 4 * NOISE_N
    assert not c.update(t, baseline_n + ONSET_NOISE_Z * NOISE_N + 0.01, VERTICAL_N)
    assert c.rising and not c.contact
    assert not c.update(t + TICK_S, baseline_n, VERTICAL_N)
    assert not c.rising
