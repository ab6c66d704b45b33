"""The feed set-point's start ramp and the gains' sensitivity scaling (``cranifsm.control.feed_physics``
and their use in ``cranifsm.control.hybrid``), worked by hand."""

from __future__ import annotations

import pytest
from millplant import TICK_S
from pydantic import ValidationError

from cranifsm.control import feed_physics
from cranifsm.control.base import ForceSetpoints
from cranifsm.control.hybrid import HybridController, HybridSettings

EXACT = 1e-12
DOG_01 = ForceSetpoints(vertical_n=2.0, feed_magnitude_n=5.0, vref_mm_s=0.1)
PLAIN = HybridSettings(
    delta_kp_per_unit=0.0, delta_ki_per_s_per_unit=0.0, delta_kd_s_per_unit=0.0, feed_predictor=False
)
"""The by-hand laws act on the measured force: no feed predictor (its correction: test_feed_predictor)."""


def test_the_integral_gain_of_law_7() -> None:
    # ρ_1·|φ̂_1|/((λ + φ̂_1²)·T²) = 300/(40 090 000 · 2.5e−5) = 0.29933… (mm/s)/(N·s)
    gain = feed_physics.integral_gain_mm_s_per_n_s(4.0e7, -300.0, 1.0, 0.005)
    assert gain == pytest.approx(300.0 / (40_090_000 * 2.5e-5), rel=EXACT)


def test_the_ramp_of_the_default_dog_condition() -> None:
    # S = 0.8·5/0.1 = 40 N per mm/s; T_r = 1/(0.05·0.29933·40) = 1.6703 s.
    controller = HybridController(PLAIN, DOG_01, TICK_S)
    assert controller.start_ramp_s == pytest.approx(1.0 / (0.05 * 300.0 / (40_090_000 * 2.5e-5) * 40.0))
    assert (
        HybridController(PLAIN.model_copy(update={"start_ramp_s": 0.5}), DOG_01, TICK_S).start_ramp_s == 0.5
    )


def test_the_ramp_is_the_same_at_1_khz() -> None:
    # λ scales as (T_ref/T)², K_I = ρ|φ̂|/((λ + φ̂²)T²) then stays (φ̂² is negligible against λ).
    at_200 = HybridController(PLAIN, DOG_01, 0.005).start_ramp_s
    at_1000 = HybridController(PLAIN, DOG_01, 0.001).start_ramp_s
    assert at_1000 == pytest.approx(at_200, rel=3e-3)


def test_the_ramped_setpoint() -> None:
    assert feed_physics.ramped_setpoint_n(10.0, 0.0, 2.0) == 0.0
    assert feed_physics.ramped_setpoint_n(10.0, 0.5, 2.0) == 2.5
    assert feed_physics.ramped_setpoint_n(10.0, 2.0, 2.0) == 10.0
    assert feed_physics.ramped_setpoint_n(10.0, 7.0, 2.0) == 10.0
    assert feed_physics.ramped_setpoint_n(10.0, 0.0, 0.0) == 10.0  # no ramp: the paper's step


def test_the_sensitivity_ratio_has_headroom_a_floor_and_a_ceiling() -> None:
    nominal = 0.0005
    assert feed_physics.sensitivity_ratio(nominal, nominal) == 1.0  # the set-point's bone
    assert feed_physics.sensitivity_ratio(0.5 * nominal, nominal) == 1.0  # twice as sensitive: as tuned
    assert feed_physics.sensitivity_ratio(0.25 * nominal, nominal) == pytest.approx(0.5)
    assert feed_physics.sensitivity_ratio(0.0, nominal) == feed_physics.MIN_SENSITIVITY_RATIO
    assert feed_physics.sensitivity_ratio(5.0 * nominal, nominal) == 1.0  # never above the tuned gain


def test_the_first_milling_tick_feeds_slowly_against_a_zero_setpoint() -> None:
    c = HybridController(PLAIN, DOG_01, TICK_S)
    out = c.mill(0.0, 0.0, 2.0)
    # Ramped set-point 0, force 0: no error, (16) gives V̂ = 0.1·V_ref = 0.01 mm/s (the hardest bone).
    assert out.feed_velocity_mm_s == pytest.approx(0.1 * DOG_01.vref_mm_s, abs=EXACT)
    assert c.feed_step_mm == pytest.approx(0.1 * DOG_01.vref_mm_s * TICK_S, abs=EXACT)


def test_half_way_up_the_ramp_the_admittance_sees_half_the_setpoint() -> None:
    c = HybridController(PLAIN, DOG_01, TICK_S)
    c.mill(0.0, 0.0, 2.0)
    half = 0.5 * c.start_ramp_s
    out = c.mill(half, -2.5, 2.0)  # exactly on the ramp: F_feed_e = 0, so the MFAC does not move u
    assert out.feed_velocity_mm_s == pytest.approx(c.feed_step_mm / TICK_S, abs=EXACT)


@pytest.mark.parametrize("follow_lags", [False, True])
def test_the_scaled_error_reaches_the_mfac(follow_lags: bool) -> None:
    # At V̂ = 0.1·V_ref the factor is headroom·0.1: with the fixed headroom 2·0.1 = 0.2, the MFAC
    # integrates a fifth of the (clamped) error; with the lags' ceiling, its headroom (2.74 for dog at
    # 0.1 mm/s on the nominal arm) times 0.1.
    update = {"start_ramp_s": 0.0, "feed_gains_follow_lags": follow_lags}
    scaled = HybridController(PLAIN.model_copy(update=update), DOG_01, TICK_S)
    fixed = HybridController(
        PLAIN.model_copy(
            update={**update, "mfac_follows_sensitivity": False, "feed_gains_follow_lags": False}
        ),
        DOG_01,
        TICK_S,
    )
    scaled.mill(0.0, -4.0, 2.0)
    fixed.mill(0.0, -4.0, 2.0)
    scaled_step, fixed_step = scaled.last_mfac_step, fixed.last_mfac_step
    assert scaled_step is not None and fixed_step is not None
    headroom = scaled.gain_headroom
    assert headroom == (pytest.approx(2.74, abs=0.03) if follow_lags else 2.0)
    assert scaled_step.delta_u_mm == pytest.approx(0.1 * headroom * fixed_step.delta_u_mm, rel=1e-9)


@pytest.mark.parametrize(
    "section", [{"start_ramp_s": -0.1}, {"start_ramp_s": 3.5}, {"cutting_velocity_exponent": 0.0}]
)
def test_out_of_range_start_settings_are_rejected(section: dict[str, object]) -> None:
    with pytest.raises(ValidationError):
        HybridSettings.model_validate(section)
