"""The hybrid controller's settings (``[controller.hybrid]`` of an animal profile): every parameter with its
unit, range and reason, and the derived parameters the controller builds from them (eqs. (5)–(7) at the
loop's period, the fuzzy PID's, the start ramp's, the admittance law's).

Kept apart from ``cranifsm.control.hybrid`` (the controller's tick) so that each module has one job; the
controller module re-exports :class:`HybridSettings`, so the registry's ``cranifsm.control.hybrid`` path
and profiles are unchanged.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, model_validator

from cranifsm.control import feed_physics, ranges
from cranifsm.control.admittance import DEFAULT_FEED_FORCE_THRESHOLD_N, AdmittanceGains
from cranifsm.control.base import ForceSetpoints
from cranifsm.control.discrete import CHANGE_WINDOW_S, REFERENCE_PERIOD_S, reference_ratio
from cranifsm.control.fuzzy_pid import FuzzyPidParameters
from cranifsm.control.mfac import PfdlParameters
from cranifsm.control.pid import PidGains

ForceError = Annotated[float, ranges.FORCE_ERROR_N]
Range = tuple[ForceError, ForceError]
ForceErrorRate = Annotated[float, ranges.FORCE_ERROR_RATE_N_S]
RateRange = tuple[ForceErrorRate, ForceErrorRate]

MAX_LINEARISATION_LENGTH = int(ranges.LINEARISATION_LENGTH.high)
"""L above this buys nothing at 200 Hz and costs per-tick work."""

PER_SECOND_SPELLINGS: tuple[tuple[str, str], ...] = (
    ("mfac_lambda_n2_per_mm2", "mfac_lambda_n2_s2_per_mm2"),
    ("mfac_mu_mm2", "mfac_mu_mm2_per_s2"),
    ("mfac_epsilon", "mfac_epsilon_mm_per_s2"),
    ("total_error_change_range_n", "total_error_rate_range_n_s"),
)
"""(per reference tick, per second) spellings of the same parameter: a section gives one of each pair."""


class HybridSettings(BaseModel):
    """The hybrid controller's parameters (``[controller.hybrid]`` of an animal profile).

    Units: the MFAC's u is the feed displacement per tick in mm, forces in N, so φ̂ is in N/mm, λ in
    N²/mm², μ in mm² and ε in N/mm and mm (one ε for both norms, as the paper writes it). λ, μ, ε and
    the ΔF_total_e range are given per *reference tick* (T_ref = 5 ms, the 200 Hz tick they were tuned
    at) and scaled to the loop's period T (see each field); each has a per-second spelling as well
    (``…_s2…``, ``total_error_rate_range_n_s``), mutually exclusive with its per-tick one. At 200 Hz a
    per-tick value is used exactly as given.

    The paper gives none of these values ("chosen by a trial and error method"); the defaults were tuned
    by hand on the simulated world (dog and goat at 0.1 and 0.2 mm/s, and skulls of 4, 7, 6 and 20 mm)
    for a feed loop that stays stable from the thinnest to the thickest skull. Orders of magnitude: the
    feed force's sensitivity to the feed velocity, 0.8·|F|/v, is 40–80 N/(mm/s) at the paper's four
    conditions and up to ~300 N/(mm/s) in a 1.6× hard spot of a 20 mm goat skull.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    # --- PFDL-MFAC, eqs. (5)–(7), feed axis
    mfac_linearisation_length: Annotated[int, ranges.LINEARISATION_LENGTH] = 2
    """L, the control-input linearisation length: 2, the smallest that lets (7) weigh the previous
    step change (ρ_2·φ̂_2·Δu(k−1)) as well."""
    mfac_lambda_n2_per_mm2: Annotated[float, ranges.LAMBDA_N2_PER_MM2] = 4.0e7
    """λ of (7) at T_ref = 5 ms. λ ≫ φ̂_1², so (7) adds ≈ ρ_1·φ̂_1·F_feed_e/λ to the step each tick: with
    φ̂_1 = −300 N/mm that is 7.5e−6 mm per N per tick, an integral gain of 0.3 (mm/s)/(N·s) on the feed
    velocity, which settles the force in about a second at the nominal sensitivities and stays stable at
    ~300 N/(mm/s). **Period:** the step's change per tick is a velocity change Δu/T, so the integral gain
    is K_I = ρ_1·|φ̂_1|/((λ + φ̂_1²)·T²); φ̂ does not depend on T (module docstring), so K_I stays put when
    λ ∝ 1/T²: λ(T) = λ·(T_ref/T)², 25× at 1 kHz (φ̂_1² is 0.2 % of λ at 200 Hz, 0.01 % at 1 kHz)."""
    mfac_lambda_n2_s2_per_mm2: Annotated[float, ranges.LAMBDA_N2_S2_PER_MM2] | None = None
    """λ·T² (N²·s²/mm²), the same λ for any period (λ(T) = this / T²); 1000 is the default λ. Give this or
    ``mfac_lambda_n2_per_mm2``, not both."""
    mfac_mu_mm2: Annotated[float, ranges.MU_MM2] = 1.0e-6
    """μ of (5) at T_ref = 5 ms. The step changes are ~1e−6 mm per tick, so μ ≫ ‖ΔU_L‖² and (5) moves φ̂
    by η·ΔU_L·(innovation)/μ: slowly, a few per cent over a run on the nominal sensor. (On a noisy, late
    one it drifts: −300 → −790 N/mm over envelope seed 1070's run; ``mfac_gain_held_to_design`` keeps
    the drift from raising the loop's integral gain.)
    **Period:** a step change is Δu = T·Δv with Δv = K_I·e·T, so ΔU_L ∝ T², and the innovation's signal
    part (a force change per tick) ∝ T: φ̂ moves by ∝ η·T³/μ per tick, ∝ η·T²/μ per second. That rate
    stays put when μ ∝ T²: μ(T) = μ·(T/T_ref)², and μ ≫ ‖ΔU_L‖² (∝ T⁴) then holds better at 1 kHz. (The
    noise part of the innovation is per sample, not ∝ T: its random walk in φ̂ grows by √(T_ref/T),
    2.2× at 1 kHz, still a few per cent of φ̂ over a run.)"""
    mfac_mu_mm2_per_s2: Annotated[float, ranges.MU_MM2_PER_S2] | None = None
    """μ/T² (mm²/s²), the same μ for any period (μ(T) = this · T²); 0.04 is the default μ. Give this or
    ``mfac_mu_mm2``, not both."""
    mfac_eta: Annotated[float, ranges.ETA] = 0.5
    """η ∈ (0, 2] of (5); mid-range."""
    mfac_rho: tuple[Annotated[float, ranges.RHO], ...] = (1.0, 1.0)
    """ρ_1 … ρ_L ∈ (0, 1] of (7); 1 (the integral gain is set by λ instead)."""
    mfac_epsilon: Annotated[float, ranges.EPSILON] = 1.0e-9
    """ε of the reset rule (6) at T_ref = 5 ms, far below the smallest non-zero step change (~1e−7 mm):
    (6) resets when the step has not changed for L ticks (the quantised force sat exactly on its
    set-point), never because of the size of a real change; ‖φ̂‖ ≤ ε never happens at these magnitudes.
    **Period:** step changes are ∝ T² (see μ), so ε(T) = ε·(T/T_ref)² keeps it as far below them
    (4e−11 mm at 1 kHz against changes of ~4e−9 mm); the same ε on ‖φ̂‖ (N/mm, which does not scale)
    only gets smaller, and still never fires."""
    mfac_epsilon_mm_per_s2: Annotated[float, ranges.EPSILON_MM_PER_S2] | None = None
    """ε/T² (mm/s², a feed acceleration), the same ε for any period (ε(T) = this · T²); 4e−5 is the
    default ε. Give this or ``mfac_epsilon``, not both."""
    mfac_error_limit_fraction: Annotated[float, ranges.ERROR_LIMIT_FRACTION] = 0.15
    """F_feed_e reaches the MFAC clamped to ± this fraction of |F_feed,d|, and ΔF_feed_e to ± this
    fraction per 5 ms (per tick: × T/5 ms, the same rate of change at any period). Not in the paper: at
    the start of milling the error is the whole set-point for the 0.5 s the force takes to build, and
    the unclamped integral would overshoot (to 28 N in a 20 mm goat skull at 0.2 mm/s, near F_th)."""
    mfac_initial_pseudo_gradient_n_per_mm: tuple[Annotated[float, ranges.PSEUDO_GRADIENT_N_PER_MM], ...] = (
        -300.0,
        0.0,
    )
    """φ̂_L(1); φ̂_1(1) < 0 because feeding further makes the (negative) feed force more negative. −300
    N/mm is of the order of the one-tick response: 60 N/(mm/s) sensitivity over a 0.15 s lag is ~2 N per
    mm/s per tick, i.e. ~400 N per mm of step; φ̂_2(1) = 0 (no prior on the older step)."""

    # --- fuzzy PID, eqs. (13)–(15), vertical axis
    kp_initial: Annotated[float, ranges.GAIN_P] = 3.0
    """k_p-initial (dimensionless, on the relative vertical force error). The paper does not give the
    fuzzy PID's initial gains; 3 (against Table II's 0.8 for the plain PID) gives a vertical loop
    crossover of 3–7.5 rad/s on the 2–5 N/mm sheath, well inside the arm's 0.02 s lag and the latency."""
    ki_initial_per_s: Annotated[float, ranges.GAIN_I_PER_S] = 3.0
    """k_i-initial (1/s): removes the error of the uneven lower surface (a slope of ~0.02 mm/s)."""
    kd_initial_s: Annotated[float, ranges.GAIN_D_S] = 0.2
    """k_d-initial (s), Table II's; the derivative acts on the filtered measurement."""
    total_error_range_n: Range = (-4.0, 4.0)
    """[e_L, e_H] of F_total_e for eq. (14): ± 4 N, twice the vertical set-point (the feed error
    dominates the sum; its hard-spot excursions are 1–3 N)."""
    total_error_change_range_n: Range = (-0.5, 0.5)
    """[e_L, e_H] of ΔF_total_e for eq. (14), in N per 5 ms window (N per tick at 200 Hz): ± 0.5 N, a few
    quantisation steps (1/16 N). **Period:** ΔF_total_e is the change over 5 ms at any period
    (``cranifsm.control.fuzzy_pid``), so the range needs no scaling and one quantisation step stays an
    eighth of it; over one 1 ms tick the step would be 5× larger in N/s."""
    total_error_rate_range_n_s: RateRange | None = None
    """The same range as a rate, N/s (× 5 ms = the per-window range; ± 100 N/s is the default). Give
    this or ``total_error_change_range_n``, not both."""
    delta_kp_per_unit: Annotated[float, ranges.DELTA_GAIN] = 0.25
    """Δk_p per universe unit: |Δk_p| ≤ 0.5, a sixth of k_p."""
    delta_ki_per_s_per_unit: Annotated[float, ranges.DELTA_GAIN_PER_S] = 0.25
    """Δk_i (1/s) per universe unit: |Δk_i| ≤ 0.5 /s, a sixth of k_i."""
    delta_kd_s_per_unit: Annotated[float, ranges.DELTA_GAIN_S] = 0.05
    """Δk_d (s) per universe unit: |Δk_d| ≤ 0.1 s, half of k_d."""
    vertical_output_scale_mm_s: Annotated[float, ranges.OUTPUT_SCALE_MM_S] = 1.0
    """The inner PID's output per unit of relative vertical error (mm/s), as the PID baseline's."""
    derivative_filter_s: Annotated[float, ranges.DERIVATIVE_FILTER_S] = 0.05
    """The inner PID's derivative low-pass (s)."""

    # --- admittance, eq. (16), feed axis
    admittance_kf_mm_s_per_n: Annotated[float, ranges.ADMITTANCE_KF_MM_S_PER_N] = 0.02
    """K_f of (16), (mm/s)/N on force magnitudes: a proportional loop gain of 0.8–1.6 at the paper's
    conditions and ~6 in the worst hard spot (where it is still stable with the lag and latency)."""
    admittance_kd: Annotated[float, ranges.ADMITTANCE_KD] = 0.0
    """K_d of (16), dimensionless. Solved explicitly, (16) divides by 1 + K_d, which only rescales K_f
    and (through the MFAC's start) nothing else; 0 keeps K_f's value readable."""
    feed_force_threshold_n: Annotated[float, ranges.FEED_FORCE_THRESHOLD_N] = DEFAULT_FEED_FORCE_THRESHOLD_N
    """|F_th| of (16): the feed stops while |F_t| exceeds it. Never above the safety limit; by default
    27.3 N, a soft stop below the 30 N limit (``cranifsm.control.admittance``: derived from the limit
    and the stop's overshoot)."""

    # --- the feed loop against the cutting law (cranifsm.control.feed_physics)
    start_ramp_s: Annotated[float, ranges.START_RAMP_S] | None = None
    """The feed-force set-point ramps up at |F_feed,d| per this time from the cut's start (the bone
    contact, from the contact's force: ``start_cut``; without it the first milling tick, from 0).
    None (default): derived, 1/(0.05·K_I·S) with the MFAC's integral gain K_I and the set-point's
    sensitivity S = a·|F_d|/V_ref (``feed_physics.start_ramp_s``): 1.67 s for dog, 0.84 s for goat at
    0.1 mm/s and 1.11 s at 0.2 mm/s at the shipped gains. 0: the full set-point at once (the paper's
    step), which overshoots."""
    cutting_velocity_exponent: Annotated[float, ranges.CUTTING_VELOCITY_EXPONENT] = 0.8
    """a of the cutting law |F| ∝ v^a (DESIGN.md section 4) as the controller assumes it: it sets the
    sensitivity S = a·|F_d|/V_ref from which the start ramp is derived. Bone's a is 0.7–0.9 in drilling
    and milling studies; a smaller a than assumed means a lower S, a slower loop, and a ramp shorter than
    that loop needs (a = 0.7 against 0.8: 14 % short)."""
    mfac_follows_sensitivity: bool = True
    """Scale the error the MFAC's law (7) integrates by min(1, 2·V̂/V_ref) (``feed_physics``), so that its
    integral rate K_I·S never exceeds the tuned one's on bone twice as sensitive as the set-point's;
    False: the paper's fixed law, which rings on hard bone (5.8 % true feed RMSE on a 16–19 mm goat skull
    with a 2.2× hard spot, 0.1 mm/s)."""
    admittance_follows_sensitivity: bool = False
    """Scale K_f of (16) by the same factor. Off by default: on a 16–19 mm goat skull with 1.8× and 2.2×
    hard spots (seed 1000; with V̂/V_ref scaling, no headroom) the MFAC's scaling alone gave 0.97 % and
    1.16 % true feed RMSE at 0.1 and 0.2 mm/s, both together 1.20 % and 1.70 % (a smaller K_f in the hard
    spots rejects their edges more slowly), neither 5.84 % and 1.27 %."""
    feed_gains_follow_lags: bool = True
    """Hold the feed loop's gain below the ceiling its lags allow (``feed_physics.sensitivity_ceiling``:
    ``FEED_PHASE_MARGIN_DEG`` of phase margin with the arm's lag as measured while positioning,
    ``control.arm_lag``, the latest sensor and the resolved-rate tracking): K_f and the MFAC's error
    are both scaled by min(1, (S_max/S_0)·V̂/V_ref), and a derived start ramp is stretched by the
    ceiling where it lies below the set-point's sensitivity. False: the fixed headroom of twice the
    set-point's sensitivity (``mfac_follows_sensitivity``, ``admittance_follows_sensitivity``), which
    rings on a slow arm (a 0.047 s arm on a 15–17 mm goat skull: 12 % true feed RMSE)."""
    feed_gains_at_ceiling: bool = True
    """Schedule the feed loop's gains onto its ceiling (``feed_physics.ceiling_ratio``): K_f and the
    MFAC's error scaled by (S_max/S_0)·V̂/V_ref within [0.1, ``feed_physics.MAX_VELOCITY_RATIO``], so the
    loop runs at the ceiling's gains S_max·(K_f, K_I) on every bone, the fastest with
    ``FEED_PHASE_MARGIN_DEG`` of margin; False: the tuned gains wherever the bone's sensitivity is below
    the ceiling (``feed_physics.sensitivity_ratio``), a loop 1.3–2.7× slower than its lags allow on the
    envelope (dog at 0.2 mm/s, thin skulls with hard spots: 3–4 % true feed RMSE). Only with
    ``feed_gains_follow_lags`` (a ceiling from the lags); without it the fixed headroom's law holds."""
    mfac_gain_held_to_design: bool = True
    """Scale the MFAC's error by min(1, K_I(φ̂_1(1))/K_I(φ̂_1)) (``feed_physics.integral_gain_scale``), so
    that the estimate's drift on a noisy, late sensor cannot raise the integral gain past the one the
    gain ceiling was designed with; False: (7)'s gain follows φ̂_1 (envelope seed 1070: φ̂_1 −300 →
    −790 N/mm, the loop rang, 11 % true feed RMSE)."""
    feed_gains_follow_thin_bone: bool = True
    """On bone less sensitive than the set-point's (V̂ > V_ref), raise K_f and the MFAC's error by V̂/V_ref,
    at most ``feed_physics.MAX_VELOCITY_RATIO`` and never past the lags' ceiling
    (``feed_physics.sensitivity_ratio``), so that the loop's gain stays the set-point's instead of
    falling with the sensitivity; False: the tuned gains there (the loop slows on thin skulls)."""
    feed_predictor: bool = True
    """The feed loop acts on the measured force plus what its own commands have yet to do to it
    (``cranifsm.control.feed_predictor``: a Smith predictor on the arm's lag, the resolved-rate tracking
    and the loop's dead time), and its gains are scheduled ``feed_predictor.PREDICTOR_HEADROOM`` (3×)
    above the plain loop's 30° ceiling, where the predicted loop keeps ≥ 28° of margin (the cut's
    sensitivity 1.4× the model's, the slowest arm, the latest sensor) and the plain one is unstable.
    False: the plain loop at its ceiling. Only with ``feed_gains_follow_lags`` and
    ``feed_gains_at_ceiling``."""
    start_follows_force: bool = True
    """Until the measured feed force first reaches the set-point, hold the feed within what that force
    says the least resistant bone allows (``feed_physics.start_velocity_cap_mm_s``), never below the
    approach's speed; False: the MFAC may wind up against the ramp while no bone resists."""
    identify_cut_component: bool = True
    """Hold the sheath's contact (``cranifsm.control.contact``: the vertical axis held still while the
    cut's vertical component is identified at the start of milling, then the reading less it); False:
    the paper's law on the vertical reading as it is, which lets the sheath leave the bone under a burr
    that pushes up (0.18·15 N = 2.7 N against the 2 N set-point)."""

    @model_validator(mode="after")
    def _consistent(self) -> HybridSettings:
        big_l = self.mfac_linearisation_length
        if len(self.mfac_rho) != big_l:
            raise ValueError(f"mfac_rho needs mfac_linearisation_length = {big_l} values")
        if len(self.mfac_initial_pseudo_gradient_n_per_mm) != big_l:
            raise ValueError(f"mfac_initial_pseudo_gradient_n_per_mm needs {big_l} values")
        if not self.mfac_initial_pseudo_gradient_n_per_mm[0] < 0.0:
            raise ValueError(
                "mfac_initial_pseudo_gradient_n_per_mm: phi_1(1) must be negative "
                "(feeding further makes the feed force more negative)"
            )
        for per_tick, per_second in PER_SECOND_SPELLINGS:
            if per_tick in self.model_fields_set and getattr(self, per_second) is not None:
                raise ValueError(f"give {per_tick} or {per_second}, not both (the same parameter)")
        for name in ("total_error_range_n", "total_error_change_range_n", "total_error_rate_range_n_s"):
            value = getattr(self, name)
            if value is not None and not value[0] < value[1]:
                raise ValueError(f"{name} must be (low, high) with low < high")
        return self

    def pfdl_parameters(self, period_s: float = REFERENCE_PERIOD_S) -> PfdlParameters:
        """Eqs. (5)–(7)'s parameters for a loop of period ``period_s`` (λ, μ, ε scaled, see each field;
        at the default 200 Hz they are the per-tick values as given)."""
        ratio = reference_ratio(period_s)
        period_s = float(period_s)
        if self.mfac_lambda_n2_s2_per_mm2 is not None:
            lambda_n2_per_mm2 = self.mfac_lambda_n2_s2_per_mm2 / (period_s * period_s)
        else:
            lambda_n2_per_mm2 = self.mfac_lambda_n2_per_mm2 * (ratio * ratio)
        if self.mfac_mu_mm2_per_s2 is not None:
            mu_mm2 = self.mfac_mu_mm2_per_s2 * (period_s * period_s)
        else:
            mu_mm2 = self.mfac_mu_mm2 / (ratio * ratio)
        if self.mfac_epsilon_mm_per_s2 is not None:
            epsilon = self.mfac_epsilon_mm_per_s2 * (period_s * period_s)
        else:
            epsilon = self.mfac_epsilon / (ratio * ratio)
        return PfdlParameters(
            linearisation_length=self.mfac_linearisation_length,
            lambda_n2_per_mm2=lambda_n2_per_mm2,
            mu_mm2=mu_mm2,
            eta=self.mfac_eta,
            rho=tuple(self.mfac_rho),
            epsilon=epsilon,
            initial_pseudo_gradient_n_per_mm=tuple(self.mfac_initial_pseudo_gradient_n_per_mm),
        )

    @property
    def change_range_per_window_n(self) -> Range:
        """[e_L, e_H] of ΔF_total_e in N per ``CHANGE_WINDOW_S`` (from whichever spelling was given)."""
        rate = self.total_error_rate_range_n_s
        if rate is None:
            return self.total_error_change_range_n
        return (rate[0] * CHANGE_WINDOW_S, rate[1] * CHANGE_WINDOW_S)

    def fuzzy_parameters(self) -> FuzzyPidParameters:
        return FuzzyPidParameters(
            initial_gains=PidGains(self.kp_initial, self.ki_initial_per_s, self.kd_initial_s),
            error_range_n=self.total_error_range_n,
            error_change_range_n=self.change_range_per_window_n,
            delta_kp_per_unit=self.delta_kp_per_unit,
            delta_ki_per_s_per_unit=self.delta_ki_per_s_per_unit,
            delta_kd_s_per_unit=self.delta_kd_s_per_unit,
        )

    def start_ramp(self, setpoints: ForceSetpoints, period_s: float = REFERENCE_PERIOD_S) -> float:
        """T_r (s): ``start_ramp_s`` if given, else derived from the MFAC's integral gain at φ̂_1(1) and
        the set-point's sensitivity (``feed_physics.start_ramp_s``)."""
        if self.start_ramp_s is not None:
            return self.start_ramp_s
        p = self.pfdl_parameters(period_s)
        integral_gain = feed_physics.integral_gain_mm_s_per_n_s(
            p.lambda_n2_per_mm2, p.initial_pseudo_gradient_n_per_mm[0], p.rho[0], float(period_s)
        )
        sensitivity = feed_physics.nominal_sensitivity_n_per_mm_s(
            setpoints.feed_magnitude_n, setpoints.vref_mm_s, self.cutting_velocity_exponent
        )
        return feed_physics.start_ramp_s(integral_gain, sensitivity)

    def admittance_gains(self) -> AdmittanceGains:
        return AdmittanceGains(
            kf_mm_s_per_n=self.admittance_kf_mm_s_per_n,
            kd=self.admittance_kd,
            threshold_n=self.feed_force_threshold_n,
        )
