"""The hybrid admittance controller (cranifsm.control.hybrid): settings, hand-worked ticks, and closed
loops on the test plant of ``millplant`` (first-order cutting force, spring sheath, quantised sensor)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from millplant import TICK_S, MillPlant
from pydantic import ValidationError

from cranifsm.control import registry
from cranifsm.control.base import ForceSetpoints
from cranifsm.control.contact import MAX_STANDARD_ERROR, ContactState
from cranifsm.control.hybrid import HybridController, HybridSettings
from safety.limits import FEED_FORCE_LIMIT_N, FEED_VELOCITY_LIMIT_MM_S, VERTICAL_VELOCITY_LIMIT_MM_S

EXACT = 1e-12
DOG_02 = ForceSetpoints(vertical_n=2.0, feed_magnitude_n=10.0, vref_mm_s=0.2)
DOG_01 = ForceSetpoints(vertical_n=2.0, feed_magnitude_n=5.0, vref_mm_s=0.1)


# --------------------------------------------------------------------------- settings
def test_settings_defaults_validate_and_are_frozen() -> None:
    s = HybridSettings()
    # The soft stop below the hard limit (cranifsm.control.admittance): 30 − 1.5 − 1.2 N.
    assert s.feed_force_threshold_n == pytest.approx(27.3) and s.feed_force_threshold_n < FEED_FORCE_LIMIT_N
    assert len(s.mfac_rho) == s.mfac_linearisation_length
    assert s.mfac_initial_pseudo_gradient_n_per_mm[0] < 0.0
    with pytest.raises(ValidationError):
        s.admittance_kf_mm_s_per_n = 1.0  # type: ignore[misc]


@pytest.mark.parametrize(
    "section",
    [
        {"feed_force_threshold_n": 30.5},  # above safety.limits.FEED_FORCE_LIMIT_N
        {"feed_force_threshold_n": 0.0},
        {"mfac_rho": [1.0]},  # L = 2 needs two
        {"mfac_linearisation_length": 3},  # rho and phi(1) still have two
        {"mfac_initial_pseudo_gradient_n_per_mm": [300.0, 0.0]},  # phi_1(1) must be negative
        {"mfac_eta": 2.5},
        {"mfac_rho": [1.0, 1.2]},
        {"total_error_range_n": [1.0, -1.0]},
        {"total_error_range_n": [1.0, 1.0]},  # an empty range
        {"total_error_change_range_n": [0.5, 0.5]},
        {"mfac_initial_pseudo_gradient_n_per_mm": [-300.0]},  # L = 2 needs two
        {"mfac_initial_pseudo_gradient_n_per_mm": [0.0, 0.0]},  # phi_1(1) = 0 is not negative
        {"admittance_kf_mm_s_per_n": float("nan")},
        {"no_such_key": 1.0},
    ],
)
def test_invalid_settings_are_rejected(section: dict[str, object]) -> None:
    with pytest.raises(ValidationError):
        HybridSettings.model_validate(section)


@pytest.mark.parametrize("period_s", [0.0, -0.005, float("nan")])
def test_the_loop_period_must_be_positive(period_s: float) -> None:
    with pytest.raises(ValueError, match="period_s must be positive"):
        HybridController(HybridSettings(), DOG_01, period_s)


def test_threshold_may_be_tightened() -> None:
    assert HybridSettings(feed_force_threshold_n=20.0).feed_force_threshold_n == 20.0


def test_registry_builds_the_hybrid() -> None:
    settings = registry.validate_settings("hybrid", {"admittance_kf_mm_s_per_n": 0.03})
    assert isinstance(settings, HybridSettings)
    controller = registry.build("hybrid", settings, DOG_01, TICK_S)
    assert controller.name == "hybrid"
    with pytest.raises(registry.ControllerConfigError) as err:
        registry.validate_settings("hybrid", {"feed_force_threshold_n": 31.0})
    assert err.value.key == "feed_force_threshold_n"


# --------------------------------------------------------------------------- hand-worked ticks
FIXED = HybridSettings(
    mfac_lambda_n2_per_mm2=4.0e7,
    mfac_rho=(1.0, 1.0),
    mfac_initial_pseudo_gradient_n_per_mm=(-300.0, 0.0),
    mfac_error_limit_fraction=0.15,
    kp_initial=3.0,
    ki_initial_per_s=3.0,
    kd_initial_s=0.2,
    delta_kp_per_unit=0.0,
    delta_ki_per_s_per_unit=0.0,
    delta_kd_s_per_unit=0.0,
    vertical_output_scale_mm_s=1.0,
    admittance_kf_mm_s_per_n=0.02,
    admittance_kd=0.0,
    start_ramp_s=0.0,
    mfac_follows_sensitivity=False,
    admittance_follows_sensitivity=False,
    mfac_gain_held_to_design=False,
    feed_gains_follow_thin_bone=False,
    feed_gains_at_ceiling=False,
    start_follows_force=False,
)
"""Explicit values (fuzzy increments off) so the hand calculations do not follow the defaults; the paper's
laws as written (no start ramp, fixed gains): ``test_feed_start.py`` works the ramp and the gains'
scaling by hand."""


def test_engage_is_the_vertical_pid_alone() -> None:
    c = HybridController(FIXED, DOG_01, TICK_S)
    # ê = (2 − 1.5)/2 = 0.25; first update proportional only: 1 mm/s · 3 · 0.25 = 0.75 mm/s up.
    assert c.engage(0.0, 1.5) == pytest.approx(0.75, abs=EXACT)
    c.reset(0.0)
    assert c.engage(0.0, 2.5) == pytest.approx(-0.75, abs=EXACT)


def test_first_milling_tick_at_zero_error_feeds_at_vref() -> None:
    c = HybridController(FIXED, DOG_01, TICK_S)
    out = c.mill(0.0, -5.0, 2.0)
    # MFAC: e = 0, ΔU_L = 0 → reset, u = u(0) = V_ref·T = 0.0005 mm → V̂_ref = 0.1; (16): 0.1 + 0.
    assert out.feed_velocity_mm_s == pytest.approx(0.1, abs=EXACT)
    assert out.vertical_velocity_mm_s == pytest.approx(0.0, abs=EXACT)
    assert c.feed_step_mm == pytest.approx(0.0005, abs=EXACT)


def test_too_much_feed_force_slows_the_feed_by_hand() -> None:
    c = HybridController(FIXED, DOG_01, TICK_S)
    c.mill(0.0, -5.0, 2.0)
    out = c.mill(0.005, -6.0, 2.0)
    # F_feed_e = −5 − (−6) = +1 N, ΔF_feed_e = +1 N, both clamped to 0.15·5 = 0.75 N; Δl_feed = 0.
    # ΔU_L = (0, 0) → reset: φ̂ = (−300, 0). (7): Δu = 1·(−300)·0.75/(4e7 + 300²) = −225/40 090 000
    #   = −5.612372e−6 mm → V̂_ref = (0.0005 − 5.612372e−6)/0.005 = 0.1 − 1.1224744e−3 mm/s.
    # (16) on magnitudes: v = V̂_ref + 0.02·(5 − 6) = 0.0788775256 mm/s.
    step = c.last_mfac_step
    assert step is not None and step.reset
    assert step.delta_u_mm == pytest.approx(-225 / 40_090_000, abs=1e-15)
    assert out.feed_velocity_mm_s == pytest.approx(0.1 - 225 / 40_090_000 / 0.005 - 0.02, abs=EXACT)


def test_threshold_stops_the_feed_and_holds_the_mfac() -> None:
    c = HybridController(FIXED, DOG_01, TICK_S)
    c.mill(0.0, -5.0, 2.0)
    held = c.feed_step_mm
    threshold_n = FIXED.feed_force_threshold_n  # the default soft stop, 27.3 N
    at = c.mill(0.005, -threshold_n, 2.0)  # |F_t| = |F_th|: not above, the admittance branch (clamped at 0)
    assert not c.feed_stopped
    assert at.feed_velocity_mm_s == 0.0  # 0.1 − ε + 0.02·(5 − 27.3) < 0 → clamped to 0
    held = c.feed_step_mm
    above = c.mill(0.010, -(threshold_n + 0.0625), 2.0)
    assert c.feed_stopped
    assert above.feed_velocity_mm_s == 0.0
    assert c.last_mfac_step is None
    assert c.feed_step_mm == held  # the MFAC did not step
    # A positive reading beyond the threshold (a reversed force) stops the feed too: |F_t| is compared.
    c.mill(0.015, 31.0, 2.0)
    assert c.feed_stopped


def test_outputs_are_clamped_to_the_safety_limits() -> None:
    settings = FIXED.model_copy(update={"admittance_kf_mm_s_per_n": 1.0, "identify_cut_component": False})
    c = HybridController(settings, DOG_01, TICK_S)
    # No feed force, sheath far below: (16) gives 0.1 + 1.0·5 = 5.1 mm/s, the PID 3·(2 + 20)/2 = 33 mm/s.
    out = c.mill(0.0, 0.0, -20.0)
    assert out.feed_velocity_mm_s == FEED_VELOCITY_LIMIT_MM_S
    assert out.vertical_velocity_mm_s == VERTICAL_VELOCITY_LIMIT_MM_S
    out = c.mill(0.005, -29.0, 40.0)
    assert out.feed_velocity_mm_s == 0.0
    assert out.vertical_velocity_mm_s == -VERTICAL_VELOCITY_LIMIT_MM_S


def test_switching_between_engagement_and_milling_restarts_the_total_error_change() -> None:
    # F_total_e is the vertical error while engaging and feed + vertical error while milling: at each
    # switch its make-up changes, so the first tick after it schedules the gains with ΔF_total_e = 0,
    # as a controller's first tick does. The default settings schedule the gains (FIXED does not); the
    # vertical loop acts from the first milling tick on the reading (no hold to identify the cut's part).
    paper = HybridSettings(identify_cut_component=False)

    def switched(previous_phase: str) -> HybridController:
        c = HybridController(paper, DOG_01, TICK_S)
        for k in range(5):
            if previous_phase == "engage":
                c.engage(k * TICK_S, 1.0)  # F_total_e = +1 N
            else:
                c.mill(k * TICK_S, -8.0, 2.0)  # F_total_e = −5 + 8 + 0 = +3 N
        return c

    engaged = switched("engage")
    engaged.mill(1.0, -8.0, 0.5)  # F_total_e = 3 + 1.5 = 4.5 N: 3.5 N more than the last engage tick
    first_mill = HybridController(paper, DOG_01, TICK_S)
    first_mill.mill(1.0, -8.0, 0.5)
    assert engaged.vertical_gains == first_mill.vertical_gains

    milled = switched("mill")
    milled.engage(1.0, 0.5)  # F_total_e = 1.5 N: 1.5 N less than the last milling tick
    first_engage = HybridController(paper, DOG_01, TICK_S)
    first_engage.engage(1.0, 0.5)
    assert milled.vertical_gains == first_engage.vertical_gains

    # The schedule does depend on ΔF_total_e at these errors: without the restart the gains would differ.
    continued = HybridController(paper, DOG_01, TICK_S)
    continued.mill(0.0, -8.0, 1.0)  # F_total_e = 4 N
    continued.mill(TICK_S, -8.0, 0.5)  # 4.5 N, ΔF_total_e = +0.5 N
    assert continued.vertical_gains != first_mill.vertical_gains


def test_reset_forgets_everything() -> None:
    c = HybridController(FIXED, DOG_01, TICK_S)
    first = c.mill(0.0, -5.0, 2.0)
    c.mill(0.005, -8.0, 1.0)
    c.reset(1.0)
    again = c.mill(1.0, -5.0, 2.0)
    assert again == first


# --------------------------------------------------------------------------- closed loop, test plant
@dataclass
class Trace:
    t_s: np.ndarray
    feed_n: np.ndarray
    vertical_n: np.ndarray
    measured_feed_n: np.ndarray
    feed_cmd_mm_s: np.ndarray
    s_mm: np.ndarray


def run_closed_loop(
    plant: MillPlant,
    controller: HybridController,
    *,
    engage_s: float = 3.0,
    path_mm: float = 6.0,
    max_s: float = 120.0,
) -> Trace:
    t = 0.0
    controller.reset(t)
    while t < engage_s:  # engagement: the vertical loop alone, feed stopped
        _, vertical = plant.measure()
        plant.step(0.0, controller.engage(t, vertical))
        t += TICK_S
    rows = []
    start = t
    while plant.s_mm < path_mm and t - start < max_s:
        feed, vertical = plant.measure()
        out = controller.mill(t, feed, vertical)
        true_feed, true_vertical = plant.true_forces()
        rows.append((t - start, true_feed, true_vertical, feed, out.feed_velocity_mm_s, plant.s_mm))
        plant.step(out.feed_velocity_mm_s, out.vertical_velocity_mm_s)
        t += TICK_S
    a = np.array(rows)
    return Trace(a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4], a[:, 5])


def rmse(x: np.ndarray, target: float) -> float:
    return float(np.sqrt(np.mean((x - target) ** 2)))


def test_closed_loop_holds_both_forces() -> None:
    """Dog at 0.2 mm/s (|F_feed,d| = 10 N), 5.5 mm bone with a 1.5× hard spot over 2.0–2.6 mm and a lower
    surface uneven by 0.35 mm. At V_ref the bone gives 5.75·5.5·0.2^0.8 = 8.3 N, so the controller must
    feed faster than V_ref to reach the set-point, and slow down by (1/1.5)^(1/0.8) in the hard spot."""
    # The plant has no cut component on the vertical axis: the paper's law on the reading (the contact
    # hold is the next test's).
    paper = HybridSettings(identify_cut_component=False)
    plant = MillPlant(thickness_mm=5.5, hard_spots=((2.0, 2.6, 1.5),), seed=4)
    trace = run_closed_loop(plant, HybridController(paper, DOG_02, TICK_S))
    assert trace.s_mm[-1] >= 5.99  # the whole path was milled
    after = trace.t_s >= 3.0
    vertical, feed = trace.vertical_n[after], trace.feed_n[after]
    assert abs(float(np.mean(vertical)) - 2.0) < 0.01
    assert rmse(vertical, 2.0) < 0.02  # 1 % of 2 N
    assert abs(float(np.mean(feed)) + 10.0) < 0.1
    assert rmse(feed, -10.0) < 0.3  # 3 % of 10 N, hard-spot transients included
    # Away from the hard spot's edges (±0.2 mm) the feed force is within 5 % of its set-point.
    calm = after & ((trace.s_mm < 1.8) | ((trace.s_mm > 2.2) & (trace.s_mm < 2.4)) | (trace.s_mm > 2.8))
    assert float(np.max(np.abs(trace.feed_n[calm] + 10.0))) < 0.4
    # Inside the hard spot the controller found the slower feed: 0.2·(8.3/10)^-1.25 / 1.5^1.25.
    inside = (trace.s_mm > 2.3) & (trace.s_mm < 2.55)
    expected_mm_s = (10.0 / (5.75 * 5.5 * 1.5)) ** (1 / 0.8)
    assert float(np.mean(trace.feed_cmd_mm_s[inside])) == pytest.approx(expected_mm_s, rel=0.02)


def test_closed_loop_with_the_contact_hold_is_within_the_estimates_accuracy() -> None:
    """The same plant with the default settings: the vertical axis is held while k (0 here) is
    identified, and the contact then is off by at most (k̂ − k)·|F_feed,d|, with |k̂ − k| within
    2·``MAX_STANDARD_ERROR`` (the estimator's own bound on σ_k, two of them), 0.04 N at 10 N."""
    plant = MillPlant(thickness_mm=5.5, hard_spots=((2.0, 2.6, 1.5),), seed=4)
    controller = HybridController(HybridSettings(), DOG_02, TICK_S)
    trace = run_closed_loop(plant, controller)
    assert controller.contact.state is ContactState.IDENTIFIED
    bound_n = 2.0 * MAX_STANDARD_ERROR * 10.0
    assert abs(controller.contact.fraction) * 10.0 <= bound_n
    after = trace.t_s >= 3.0
    vertical = trace.vertical_n[after]
    assert abs(float(np.mean(vertical)) - 2.0) < bound_n + 0.01
    assert rmse(vertical, 2.0) < bound_n + 0.02


def test_closed_loop_stops_the_feed_above_the_threshold() -> None:
    """A 4× hard spot with F_th tightened to 15 N (|F_feed,d| = 10 N): the force overshoots the threshold
    before the loop can slow down; on every tick whose measured |F| exceeds 15 N the feed command is 0,
    and the feed resumes and finishes the path once the force is back below. The same run with the
    default (27.3 N) threshold peaks higher: the stop is the threshold's doing, not the loop's. On the
    tuned gains (``feed_gains_at_ceiling`` off): at its gain ceiling the loop's own proportional action
    holds the 4× spot to 14.8 N and stops the feed near 15 N in a 5× one, where the stop adds nothing
    to see."""
    plant = MillPlant(thickness_mm=5.5, hard_spots=((2.0, 2.6, 4.0),), seed=5)
    settings = HybridSettings(feed_force_threshold_n=15.0, feed_gains_at_ceiling=False)
    trace = run_closed_loop(plant, HybridController(settings, DOG_02, TICK_S))
    above = np.abs(trace.measured_feed_n) > 15.0
    assert above.sum() >= 5  # the threshold was reached: the test exercises the stop
    assert np.all(trace.feed_cmd_mm_s[above] == 0.0)
    below = (trace.t_s > 1.0) & (np.abs(trace.measured_feed_n) < 14.0)
    assert np.all(trace.feed_cmd_mm_s[below] > 0.0)
    assert trace.s_mm[-1] >= 5.99

    free = run_closed_loop(
        MillPlant(thickness_mm=5.5, hard_spots=((2.0, 2.6, 4.0),), seed=5),
        HybridController(HybridSettings(feed_gains_at_ceiling=False), DOG_02, TICK_S),
    )
    peak_stopped = float(np.max(np.abs(trace.feed_n)))
    peak_free = float(np.max(np.abs(free.feed_n)))
    assert peak_stopped < peak_free - 0.5
    assert peak_free < FEED_FORCE_LIMIT_N
