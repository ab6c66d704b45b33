"""PFDL-MFAC (cranifsm.control.mfac), eqs. (5)–(7) and the reset rule (6), with hand-worked steps."""

from __future__ import annotations

import math

import pytest

from cranifsm.control.mfac import Pfdl, PfdlParameters, ResetTrigger, _sign

EXACT = 1e-12


def params(
    *,
    lam: float = 1.75,
    mu: float = 1.0,
    eta: float = 1.0,
    rho: tuple[float, ...] = (0.5, 0.5),
    epsilon: float = 1e-3,
    phi0: tuple[float, ...] = (-1.0, 0.5),
) -> PfdlParameters:
    return PfdlParameters(
        linearisation_length=len(phi0),
        lambda_n2_per_mm2=lam,
        mu_mm2=mu,
        eta=eta,
        rho=rho,
        epsilon=epsilon,
        initial_pseudo_gradient_n_per_mm=phi0,
    )


def test_first_step_resets_and_applies_eq7() -> None:
    mfac = Pfdl(params(), initial_u_mm=10.0)
    # k = 1: ΔU_L(0) = [0, 0] (no history) → ‖ΔU_L‖ = 0 ≤ ε → reset (6): φ̂ = φ̂(1) = (−1, 0.5).
    # (7): u = 10 + ρ1·φ̂1·e/(λ + φ̂1²) − φ̂1·ρ2·φ̂2·Δu(0)/(λ + φ̂1²)
    #        = 10 + 0.5·(−1)·5.5/(1.75 + 1) − 0 = 10 − 2.75/2.75 = 9.
    step = mfac.step(5.5, 0.0, 0.0)
    assert step.reset_triggers == (ResetTrigger.INPUT_CHANGE_SMALL,)
    assert step.reset
    assert step.pseudo_gradient_n_per_mm == (-1.0, 0.5)
    assert step.delta_u_history_mm == (0.0, 0.0)
    assert step.previous_u_mm == 10.0
    assert step.u_mm == pytest.approx(9.0, abs=EXACT)
    assert step.delta_u_mm == pytest.approx(-1.0, abs=EXACT)


def test_one_step_from_a_given_state_by_hand() -> None:
    """L = 2, λ = 1.75, μ = 1, η = 1, ρ = (0.5, 0.5), φ̂(1) = (−1, 0.5); state after step 1 above:
    u(1) = 9, Δu(1) = −1, φ̂(1) = (−1, 0.5)."""
    mfac = Pfdl(params(), initial_u_mm=10.0)
    mfac.step(5.5, 0.0, 0.0)
    # k = 2: e(2) = 3.5, Δe(2) = 3.5 − 5.5 = −2 → Δy(2) = +2; the applied Δl(1) = −1.
    # ΔU_L(1) = [Δu(1), Δu(0)] = [−1, 0], ‖ΔU_L‖² = 1.
    # (5): innovation = Δy − φ̂ᵀΔU = 2 − ((−1)(−1) + 0.5·0) = 1;
    #      φ̂(2) = φ̂(1) + η·ΔU/(μ + 1)·1 = (−1, 0.5) + 0.5·(−1, 0) = (−1.5, 0.5).
    # (6): ‖φ̂‖ = √2.5 > ε, ‖ΔU‖ = 1 > ε, sign(−1.5) = sign(−1): no reset.
    # (7): λ + φ̂1² = 1.75 + 2.25 = 4; ρ1·φ̂1·e = 0.5·(−1.5)·3.5 = −2.625;
    #      φ̂1·ρ2·φ̂2·Δu(1) = (−1.5)·0.5·0.5·(−1) = 0.375;
    #      u(2) = 9 + (−2.625 − 0.375)/4 = 9 − 0.75 = 8.25.
    step = mfac.step(3.5, -2.0, -1.0)
    assert step.reset_triggers == ()
    assert not step.reset
    assert step.delta_u_history_mm == (-1.0, 0.0)
    assert step.estimated_pseudo_gradient_n_per_mm == pytest.approx((-1.5, 0.5), abs=EXACT)
    assert step.pseudo_gradient_n_per_mm == pytest.approx((-1.5, 0.5), abs=EXACT)
    assert step.previous_u_mm == pytest.approx(9.0, abs=EXACT)
    assert step.u_mm == pytest.approx(8.25, abs=EXACT)
    assert step.delta_u_mm == pytest.approx(-0.75, abs=EXACT)
    assert mfac.pseudo_gradient_n_per_mm == pytest.approx((-1.5, 0.5), abs=EXACT)


def test_the_applied_change_not_the_computed_one_enters_the_history() -> None:
    mfac = Pfdl(params(), initial_u_mm=10.0)
    mfac.step(5.5, 0.0, 0.0)
    mfac.step(3.5, -2.0, -1.0)  # computed u(2) = 8.25, Δu(2) = −0.75
    # The caller applied only −0.5 (say, a clamp). k = 3: u(2) = 9 − 0.5 = 8.5,
    # ΔU_L(2) = [−0.5, −1]; e(3) = 2, Δe(3) = −1.5 → Δy = 1.5.
    # (5): φ̂ᵀΔU = (−1.5)(−0.5) + 0.5·(−1) = 0.25, innovation = 1.25, ‖ΔU‖² = 1.25,
    #      gain = 1.25/2.25 = 5/9; φ̂(3) = (−1.5 − 5/18, 0.5 − 5/9) = (−16/9, −1/18).
    # (7): λ + φ̂1² = 1.75 + 256/81 = 397.75/81; ρ1·φ̂1·e = 0.5·(−16/9)·2 = −16/9;
    #      φ̂1·ρ2·φ̂2·Δu(2) = (−16/9)·0.5·(−1/18)·(−0.5) = −2/81;
    #      u(3) = 8.5 + (−16/9 + 2/81)/(397.75/81) = 8.5 + (−144 + 2)/397.75 = 8.5 − 142/397.75.
    step = mfac.step(2.0, -1.5, -0.5)
    assert step.previous_u_mm == pytest.approx(8.5, abs=EXACT)
    assert step.delta_u_history_mm == (-0.5, -1.0)
    assert step.pseudo_gradient_n_per_mm == pytest.approx((-16 / 9, -1 / 18), abs=EXACT)
    assert step.u_mm == pytest.approx(8.5 - 142 / 397.75, abs=EXACT)


def prepared(phi0: tuple[float, float] = (-1.0, 0.0), epsilon: float = 0.1) -> Pfdl:
    """λ = 1, ρ1 = 0.5, μ = η = 1, φ̂1(1) = ±1: step 1 with e = 4 gives Δu(1) = 0.5·φ̂1·4/(1 + 1) = φ̂1."""
    mfac = Pfdl(params(lam=1.0, rho=(0.5, 0.5), epsilon=epsilon, phi0=phi0), initial_u_mm=0.0)
    first = mfac.step(4.0, 0.0, 0.0)
    assert first.u_mm == pytest.approx(phi0[0], abs=EXACT)
    return mfac


def test_reset_when_the_pseudo_gradient_is_small() -> None:
    mfac = prepared()
    # ΔU_L(1) = [−1, 0]; want φ̂1 = −0.05: −1 + g·(−1) = −0.05 → g = −0.95 = innovation/(1 + 1)
    # → innovation = −1.9 = Δy − 1 → Δy = −0.9, i.e. Δe = +0.9. ‖φ̂‖ = 0.05 ≤ ε = 0.1; ‖ΔU‖ = 1 > ε;
    # sign(−0.05) = sign(−1).
    step = mfac.step(3.0, 0.9, -1.0)
    assert step.estimated_pseudo_gradient_n_per_mm == pytest.approx((-0.05, 0.0), abs=EXACT)
    assert step.reset_triggers == (ResetTrigger.PSEUDO_GRADIENT_SMALL,)
    assert step.pseudo_gradient_n_per_mm == (-1.0, 0.0)
    # (7) with φ̂(1): u(2) = −1 + 0.5·(−1)·3/(1 + 1) = −1.75.
    assert step.u_mm == pytest.approx(-1.75, abs=EXACT)


def test_reset_when_the_input_change_is_small() -> None:
    mfac = Pfdl(params(lam=1.0, epsilon=0.1, phi0=(-1.0, 0.0)), initial_u_mm=0.0)
    mfac.step(0.0, 0.0, 0.0)  # e = 0: Δu(1) = 0
    # k = 2 with an applied change of 0.05 mm: ΔU_L(1) = [0.05, 0], ‖ΔU‖ = 0.05 ≤ ε = 0.1.
    # (5) would move φ̂: innovation = Δy − (−1)(0.05) = 2 + 0.05 = 2.05 (Δe = −2),
    #     g = 2.05/(1 + 0.0025), φ̂1 = −1 + g·0.05 = −0.897755…: not small, same sign.
    step = mfac.step(1.0, -2.0, 0.05)
    assert step.estimated_pseudo_gradient_n_per_mm[0] == pytest.approx(-1 + 0.05 * 2.05 / 1.0025, abs=EXACT)
    assert step.reset_triggers == (ResetTrigger.INPUT_CHANGE_SMALL,)
    assert step.pseudo_gradient_n_per_mm == (-1.0, 0.0)


def test_reset_when_the_sign_of_phi1_flips() -> None:
    mfac = prepared()
    # ΔU_L(1) = [−1, 0]; want φ̂1 = +1: −1 + g·(−1) = 1 → g = −2 → innovation = −4 = Δy − 1 → Δy = −3,
    # Δe = +3. ‖φ̂‖ = 1 > ε, ‖ΔU‖ = 1 > ε, sign(+1) ≠ sign(−1).
    step = mfac.step(2.0, 3.0, -1.0)
    assert step.estimated_pseudo_gradient_n_per_mm == pytest.approx((1.0, 0.0), abs=EXACT)
    assert step.reset_triggers == (ResetTrigger.SIGN_FLIP,)
    assert step.pseudo_gradient_n_per_mm == (-1.0, 0.0)
    # (7) with φ̂(1): u(2) = −1 + 0.5·(−1)·2/2 = −1.5 (with the flipped estimate it would have been −0.5).
    assert step.u_mm == pytest.approx(-1.5, abs=EXACT)


def test_no_reset_keeps_the_estimate() -> None:
    mfac = prepared()
    # Δe = −1 → Δy = 1 = φ̂ᵀΔU: zero innovation, φ̂ stays (−1, 0), no trigger.
    step = mfac.step(2.0, -1.0, -1.0)
    assert step.reset_triggers == ()
    assert step.pseudo_gradient_n_per_mm == pytest.approx((-1.0, 0.0), abs=EXACT)


def test_a_positive_initial_gradient_keeps_its_own_sign() -> None:
    # The sign test compares with φ̂1(1), whatever its sign: a positive φ̂1(1) going negative resets.
    mfac = prepared(phi0=(1.0, 0.0))  # step 1: u = 0.5·1·4/2 = +1 → Δu(1) = +1
    # ΔU = [1, 0]; want φ̂1 = −1: 1 + g = −1 → g = −2 → innovation = −4 = Δy − 1 → Δy = −3 (Δe = 3).
    step = mfac.step(1.0, 3.0, 1.0)
    assert step.estimated_pseudo_gradient_n_per_mm[0] == pytest.approx(-1.0, abs=EXACT)
    assert step.reset_triggers == (ResetTrigger.SIGN_FLIP,)


def test_reset_restores_the_initial_state() -> None:
    mfac = Pfdl(params(), initial_u_mm=10.0)
    mfac.step(5.5, 0.0, 0.0)
    mfac.step(3.5, -2.0, -1.0)
    mfac.reset()
    assert mfac.pseudo_gradient_n_per_mm == (-1.0, 0.5)
    assert mfac.u_mm == 10.0
    again = mfac.step(5.5, 0.0, 0.0)
    assert again.u_mm == pytest.approx(9.0, abs=EXACT)


@pytest.mark.parametrize(
    "change",
    [
        {"eta": 0.0},
        {"eta": 2.5},
        {"mu": 0.0},
        {"lam": -1.0},
        {"epsilon": 0.0},
        {"rho": (0.5, 1.5)},
        {"rho": (0.5,)},
        {"phi0": (0.0, 1.0)},
    ],
)
def test_invalid_parameters_are_rejected(change: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        params(**change)  # type: ignore[arg-type]


def test_eta_two_and_rho_one_are_allowed() -> None:
    p = params(eta=2.0, rho=(1.0, 1.0))
    assert p.eta == 2.0 and p.rho == (1.0, 1.0)


def test_non_finite_input_leaves_the_state() -> None:
    mfac = Pfdl(params(), initial_u_mm=10.0)
    mfac.step(5.5, 0.0, 0.0)
    with pytest.raises(ValueError):
        mfac.step(math.nan, 0.0, -1.0)
    step = mfac.step(3.5, -2.0, -1.0)
    assert step.u_mm == pytest.approx(8.25, abs=EXACT)


@pytest.mark.parametrize("big_l", [0, -1, True, 2.0])
def test_the_linearisation_length_must_be_an_integer_of_at_least_one(big_l: object) -> None:
    # True is an int to Python, and 2.0 equals 2: neither is a length.
    with pytest.raises(ValueError, match="linearisation_length L must be an integer"):
        PfdlParameters(
            linearisation_length=big_l,  # type: ignore[arg-type]
            lambda_n2_per_mm2=1.75,
            mu_mm2=1.0,
            eta=1.0,
            rho=(0.5, 0.5),
            epsilon=1e-3,
            initial_pseudo_gradient_n_per_mm=(-1.0, 0.5),
        )


@pytest.mark.parametrize(
    ("phi0", "says"),
    [
        ((-1.0,), "needs L = 2 values, got 1"),
        ((-1.0, math.nan), "must be finite"),
        ((-math.inf, 0.5), "must be finite"),
    ],
)
def test_the_initial_pseudo_gradient_needs_l_finite_values(phi0: tuple[float, ...], says: str) -> None:
    with pytest.raises(ValueError, match=says):
        PfdlParameters(
            linearisation_length=2,
            lambda_n2_per_mm2=1.75,
            mu_mm2=1.0,
            eta=1.0,
            rho=(0.5, 0.5),
            epsilon=1e-3,
            initial_pseudo_gradient_n_per_mm=phi0,
        )


def test_a_non_finite_initial_output_is_refused() -> None:
    with pytest.raises(ValueError, match="initial_u_mm must be finite"):
        Pfdl(params(), initial_u_mm=math.nan)
    mfac = Pfdl(params(), initial_u_mm=10.0)
    with pytest.raises(ValueError, match="initial_u_mm must be finite"):
        mfac.reset(math.inf)
    assert mfac.u_mm == 10.0


def test_reset_with_a_new_initial_output_keeps_it_for_later_resets() -> None:
    mfac = Pfdl(params(), initial_u_mm=10.0)
    mfac.step(5.5, 0.0, 0.0)
    mfac.reset(4.0)
    assert mfac.u_mm == 4.0
    mfac.step(5.5, 0.0, 0.0)
    mfac.reset()  # the new initial output, not the constructor's
    assert mfac.u_mm == 4.0


def test_the_sign_of_zero_is_zero() -> None:
    # The reset rule (6) compares signs: an estimate of exactly 0 has lost the initial sign.
    assert (_sign(-2.0), _sign(0.0), _sign(-0.0), _sign(3.0)) == (-1, 0, 0, 1)


def test_l_of_one_is_a_valid_linearisation_length_and_a_zero_rho_is_not() -> None:
    one = params(rho=(0.5,), phi0=(-1.0,))
    assert one.linearisation_length == 1
    assert Pfdl(one).step(1.0, 0.0, 0.0).delta_u_history_mm == (0.0,)
    with pytest.raises(ValueError, match="rho_1 must be in"):
        params(rho=(0.0, 0.5))


def test_the_reset_rule_fires_at_exactly_epsilon() -> None:
    # (6) resets when ‖φ̂(k)‖ ≤ ε or ‖ΔU_L(k−1)‖ ≤ ε. ε = 0.5 and the values below are exact in binary;
    # Δy = φ̂(k−1)·ΔU_L makes the innovation 0, so (5) leaves φ̂ where it was.
    # ‖ΔU_L‖ = ‖(0.5, 0)‖ = ε exactly, ‖φ̂‖ = ‖(−1, 0.5)‖ > ε:
    mfac = Pfdl(params(epsilon=0.5, phi0=(-1.0, 0.5)))
    step = mfac.step(1.0, 0.5, 0.5)  # ΔF_e = 0.5 → Δy = −0.5 = (−1)·0.5
    assert step.estimated_pseudo_gradient_n_per_mm == (-1.0, 0.5)
    assert step.reset_triggers == (ResetTrigger.INPUT_CHANGE_SMALL,)
    # ‖φ̂‖ = ‖(−0.5, 0)‖ = ε exactly, ‖ΔU_L‖ = ‖(1, 0)‖ > ε:
    mfac = Pfdl(params(epsilon=0.5, phi0=(-0.5, 0.0)))
    step = mfac.step(1.0, 0.5, 1.0)  # Δy = −0.5 = (−0.5)·1
    assert step.estimated_pseudo_gradient_n_per_mm == (-0.5, 0.0)
    assert step.reset_triggers == (ResetTrigger.PSEUDO_GRADIENT_SMALL,)
