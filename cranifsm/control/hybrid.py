"""The paper's hybrid admittance controller (section III-B, Fig. 2): PFDL-MFAC and the admittance law on
the feed, a fuzzy PID on the vertical force.

Block diagram (one tick; T = the loop period, 0.005 s at 200 Hz)::

  feed_n (N; sensor sign, < 0 while cutting)             vertical_n (N; > 0 = sheath pressed up)
    │                                                    │
    ├─► F_feed_e = −|F_feed,d| − feed_n (N, signed)      ├─► F_vertical_e = F_vertical,d − vertical_n (N)
    │     │ and ΔF_feed_e (N per tick), clamped to       │     │
    │     │ ± mfac_error_limit_fraction·|F_feed,d|       │     ▼
    │     │ (ΔF: per 5 ms, scaled to the tick)           │   F_total_e = F_feed_e + F_vertical_e (N),
    │     ▼                                              │   ΔF_total_e (N per 5 ms window)
    │   ┌─────────────────────────┐                      │
    │   │ PFDL-MFAC, (5)–(7),     │◄─ Δl_feed: the       │     ▼
    │   │ reset rule (6)          │   step change        │   ┌───────────────────────────────────┐
    │   └───────────┬─────────────┘   applied (mm)       │   │ fuzzy rule base, Table I,         │
    │               │ l_feed(k): feed displacement       │   │ (13)–(14) → Δk_p, Δk_i, Δk_d      │
    │               │ per tick (mm), clamped ≥ 0         │   └─────────────────┬─────────────────┘
    │               ▼ V̂_ref = l_feed / T (mm/s)          │                     ▼ k = k_initial + Δk (15)
    │   ┌────────────────────────────────────────┐       │   ┌───────────────────────────────────┐
    └──►│ admittance (16) on |F_t| = −feed_n     │       └──►│ PID on the vertical force         │
        │ THRESHOLD: |feed_n| > F_th → 0         │           │ (relative error, control.pid)     │
        │ else (V̂_ref + K_f·(|F_d| − |F_t|))     │           └─────────────────┬─────────────────┘
        │      / (1 + K_d)                       │                             │
        └───────────────────┬────────────────────┘                             ▼ v_vertical (mm/s)
                            ▼ v_feed (mm/s)                        clamp ±VERTICAL_VELOCITY_LIMIT_MM_S
              clamp [0, FEED_VELOCITY_LIMIT_MM_S]
                            └──► feed_velocity_mm_s, vertical_velocity_mm_s ◄──┘
                                 → eq. (17), resolved rate (cranifsm.motion)

Why this composition (the paper leaves the joins open):

* **MFAC → l_feed.** Section III-A says the MFAC's output is the feed displacement l_feed "for the next
  time step", regulated from F_feed_e, ΔF_feed_e and Δl_feed. Here l_feed(k) is the displacement the
  cutter is to advance over the next tick; divided by T it is a velocity. Because the bone's force
  follows the feed *velocity* (DESIGN.md section 4), this makes the MFAC law (7), u(k) = u(k−1) + …,
  an adaptive *integral* action on the feed force: it adapts the feed step until the force error is
  zero, over thickness changes and hard spots, which the proportional law (16) alone cannot do.
* **Admittance (16) around the adapted reference.** The admittance law turns the instantaneous force
  error into a velocity around the reference: proportional action and the threshold stop. Its V_ref is
  the MFAC-adapted one, V̂_ref = l_feed/T; the MFAC starts from l_feed = (1 + K_d)·V_ref·T, the step for
  which (16) gives exactly V_ref at zero error. So before any adaptation the feed runs at the paper's
  V_ref, and (16) stays the last block before the robot.
* **The threshold acts last**, on the measured |F_t| of this tick, inside (16): when |feed_n| > F_th
  the feed velocity is 0 whatever the MFAC says, and the MFAC holds (no step, so it neither winds up nor
  learns from a plant that is not moving); it resumes from its held state when the force falls back.
  F_th defaults to 27.3 N, a soft stop below ``safety.limits.FEED_FORCE_LIMIT_N`` (the paper's 30 N,
  where the safety layer trips independently: a threshold equal to it could never act), and is never
  above that limit.
* **Fuzzy PID on velocity.** The fuzzy rule base schedules the gains from the total error (section
  III-B: inputs F_total_e and ΔF_total_e); the inner PID acts on the vertical force (the only axis that
  moves the sheath) and outputs the vertical velocity, whose integral over a tick is the vertical
  displacement increment Δl_vertical. A velocity is what the controller protocol hands to eq. (17).
* **Signs.** F_feed_e is signed like the sensor (F_feed,d = −|F_feed,d|), so too much feed force gives a
  positive F_feed_e; the MFAC works on the signed force with φ̂_1(1) < 0 (feeding more makes the force
  more negative). The admittance law works on magnitudes (see ``cranifsm.control.admittance``).
  F_total_e = F_feed_e + F_vertical_e, as the paper sums them, in N.
* **Two additions from the cutting law** (``cranifsm.control.feed_physics``, where they are derived):
  the feed-force set-point ramps up to |F_feed,d| at the rate |F_feed,d|/``start_ramp_s`` from the
  cut's start: the bone contact the procedure's approach found (``start_cut``: from the contact's force
  and the approach's speed), or else the first milling tick (from 0, the feed from V̂ = 0.1·V_ref),
  so the start does not overshoot; and the error the MFAC
  integrates is scaled by min(1, 2·V̂/V_ref), so that its integral rate stops growing with the bone's
  sensitivity beyond twice the set-point's, where the loop's lags would make it ring. Both can be
  switched off (``start_ramp_s = 0``, ``mfac_follows_sensitivity = false``) for the paper's law.
* **A Smith predictor on the feed force** (``cranifsm.control.feed_predictor``, ``feed_predictor``): the
  feed loop (the MFAC and (16)) acts on the measured |F| plus what its own commands have yet to do to it
  through the arm's lag and the loop's dead time, with its gains 3× the plain loop's phase-margin ceiling
  and, once the contact estimate's window has closed, K_f raised to τ_cut·K_I, the PI's zero at the
  cut's pole (``proportional_gain_at_cut_pole``: the delay-free loop an integrator, less of the cutting
  noise left); the threshold stop and the vertical loop's F_total_e use the measured force.
* **The contact, not the reading** (``cranifsm.control.contact``): the vertical PID acts on the sheath's
  contact, the vertical reading less the cut's vertical component k̂·|F_feed|, with k̂ identified at
  the start of milling while the vertical axis is held still (the feed force builds meanwhile); the
  paper's controlled quantity is the force between the sheath and the skull's lower surface. F_vertical_e
  is of the contact too.
* ``engage()`` runs only the vertical part with the feed stopped: F_total_e = F_vertical_e there. The
  first ``mill()`` tick restarts ΔF_total_e (the feed term enters the sum) and ΔF_feed_e.

**Any loop period.** The MFAC works per tick (u is the feed displacement over one tick), so λ, μ and ε
are given at the reference period T_ref = 5 ms (``cranifsm.control.discrete``) and scaled to the loop's
T at construction, each by the power of T that keeps its effect per *second* the same (derivations in
:class:`HybridSettings`); the clamp on ΔF_feed_e is a rate (the error clamp per 5 ms) and the fuzzy
PID's ΔF_total_e is taken over a 5 ms window. What stays per tick: the linearisation length L (ticks of
input history, 10 ms at 200 Hz and 2 ms at 1 kHz for L = 2; the coupling it adds is ∝ T² relative to the
main term and negligible at both rates), η and ρ (dimensionless step weights). φ̂ (N/mm) needs no
scaling: a feed step of Δv for one tick is Δu = Δv·T mm and moves the force by about G·Δv·T/τ in that
tick (G the force's sensitivity to feed velocity, τ the cut's lag), so Δy/Δu ≈ G/τ at any T.

Pure: time and inputs in, velocities out; no I/O, no clock reads.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from cranifsm.control import feed_physics
from cranifsm.control.admittance import admittance_velocity, threshold_exceeded
from cranifsm.control.arm_lag import ArmLag, ArmLagEstimator
from cranifsm.control.base import ForceSetpoints, MillingOutput
from cranifsm.control.contact import SHEATH_FRICTION_MAX, CutComponentEstimator
from cranifsm.control.discrete import CHANGE_WINDOW_S, check_period
from cranifsm.control.feed_predictor import (
    PREDICTOR_HEADROOM,
    FeedPredictor,
    cut_sensitivity_n_per_mm_s,
    proportional_gain_at_cut_pole,
)
from cranifsm.control.fuzzy_pid import FuzzyPid
from cranifsm.control.hybrid_settings import (
    MAX_LINEARISATION_LENGTH,
    PER_SECOND_SPELLINGS,
    HybridSettings,
)
from cranifsm.control.mfac import Pfdl, PfdlStep
from cranifsm.control.pid import PidGains
from safety.limits import FEED_VELOCITY_LIMIT_MM_S, VERTICAL_VELOCITY_LIMIT_MM_S

__all__ = ["MAX_LINEARISATION_LENGTH", "PER_SECOND_SPELLINGS", "HybridController", "HybridSettings"]


class HybridController:
    """The hybrid admittance controller (see the module docstring for the block diagram).

    Implements ``cranifsm.control.base.MillingController``. ``period_s`` is the loop period T that turns
    the MFAC's per-tick feed displacement into a velocity.
    """

    name = "hybrid"

    def __init__(self, settings: HybridSettings, setpoints: ForceSetpoints, period_s: float) -> None:
        self.settings = settings
        self.setpoints = setpoints
        self.period_s = check_period(period_s)
        self._admittance = settings.admittance_gains()
        damping = 1.0 + settings.admittance_kd
        # The step for which (16) gives V_ref at zero error; the gains' scale is V̂/V_ref = step / this.
        self._nominal_step_mm = damping * setpoints.vref_mm_s * self.period_s
        start_ratio = feed_physics.MIN_SENSITIVITY_RATIO if settings.mfac_follows_sensitivity else 1.0
        self._initial_step_mm = start_ratio * self._nominal_step_mm
        self._max_step_mm = damping * FEED_VELOCITY_LIMIT_MM_S * self.period_s
        self._derived_ramp_s = settings.start_ramp(setpoints, self.period_s)
        self.start_ramp_s = self._derived_ramp_s
        """T_r of the feed set-point's start ramp (s), given or derived (``HybridSettings.start_ramp_s``)."""
        self._arm = ArmLagEstimator()
        self._position_gain_per_s = feed_physics.RESOLVED_RATE_GAIN_PER_S
        self._sensor_latency_s = feed_physics.DESIGN_SENSOR_LATENCY_S
        self.arm_lag: ArmLag | None = None
        """The arm's lag as measured while positioning (``observe_arm``), None if not measured."""
        self._headroom = feed_physics.SENSITIVITY_HEADROOM
        self._kf_follows = settings.admittance_follows_sensitivity
        self._s0_n_per_mm_s = feed_physics.nominal_sensitivity_n_per_mm_s(
            setpoints.feed_magnitude_n, setpoints.vref_mm_s, settings.cutting_velocity_exponent
        )
        self._predictor: FeedPredictor | None = None
        self._kf_factor = 1.0
        """K_f's factor on top of the schedule's: the predicted loop's K_f at the cut's pole over the
        admittance's (``feed_predictor.proportional_gain_at_cut_pole``); 1 without the predictor."""
        self._ceiling_max_ratio = feed_physics.MAX_VELOCITY_RATIO
        if settings.feed_gains_follow_lags:
            self._design_for_lags()
        # ΔF_feed_e's clamp is the error clamp per CHANGE_WINDOW_S; per tick × T/window (1.0 at 200 Hz).
        self._change_limit_per_error_limit = self.period_s / CHANGE_WINDOW_S
        self._mfac = Pfdl(settings.pfdl_parameters(self.period_s), initial_u_mm=self._initial_step_mm)
        self._vertical = FuzzyPid(
            settings.fuzzy_parameters(),
            output_scale_mm_s=settings.vertical_output_scale_mm_s,
            output_min_mm_s=-VERTICAL_VELOCITY_LIMIT_MM_S,
            output_max_mm_s=VERTICAL_VELOCITY_LIMIT_MM_S,
            derivative_filter_time_constant_s=settings.derivative_filter_s,
            period_s=self.period_s,
            change_window_s=CHANGE_WINDOW_S,
        )
        self._contact = CutComponentEstimator(setpoints.feed_magnitude_n, setpoints.vertical_n)
        self._last_feed_mm_s = 0.0
        self._milling = False
        self._milling_started_s = 0.0
        self._cut_started = False
        self._ramp_start_n = 0.0
        self._max_ratio = feed_physics.MAX_VELOCITY_RATIO if settings.feed_gains_follow_thin_bone else 1.0
        self._default_approach_mm_s = feed_physics.approach_velocity_mm_s(
            setpoints.vref_mm_s, settings.cutting_velocity_exponent
        )
        self._approach_mm_s = self._default_approach_mm_s
        self._start_capped = False
        self._step_mm = self._initial_step_mm
        self._applied_change_mm = 0.0
        self._previous_feed_error_n: float | None = None
        self._last_step: PfdlStep | None = None
        self._stopped = False

    # ------------------------------------------------------------------ introspection
    @property
    def feed_step_mm(self) -> float:
        """l_feed: the feed displacement per tick the MFAC holds now (mm, after clamping)."""
        return self._step_mm

    @property
    def last_mfac_step(self) -> PfdlStep | None:
        """The last MFAC step (None before the first, or while the threshold held it)."""
        return self._last_step

    @property
    def feed_stopped(self) -> bool:
        """Whether the last ``mill()`` tick stopped the feed at the threshold of eq. (16)."""
        return self._stopped

    @property
    def contact(self) -> CutComponentEstimator:
        """The cut's vertical component the vertical loop takes off the reading (``control.contact``)."""
        return self._contact

    @property
    def vertical_gains(self) -> PidGains:
        """The fuzzy PID's dynamic gains of the last tick (eq. 15)."""
        return self._vertical.gains

    @property
    def gain_headroom(self) -> float:
        """S_max/S_0: the cut sensitivity, over the set-point's, up to which the feed loop's gains act
        unscaled (the lags' ceiling, or the fixed ``feed_physics.SENSITIVITY_HEADROOM``)."""
        return self._headroom

    def observe_arm(
        self, t_s: float, commanded_rad_s: Iterable[float], measured_rad_s: Iterable[float]
    ) -> None:
        """``control.base.ArmObserver``: a tick of the arm moving, for the lag's fit (``control.arm_lag``)."""
        self._arm.update(t_s, commanded_rad_s, measured_rad_s)

    def use_position_gain(self, position_gain_per_s: float) -> None:
        """``control.base.TrackingGainAware``: the resolved rate's K_p in force (the arm's feed response,
        ``feed_physics.arm_feed_response``, depends on it); the lag design is redone with it."""
        self._position_gain_per_s = position_gain_per_s
        if self.settings.feed_gains_follow_lags:
            self._design_for_lags()

    def use_sensor_latency(self, latency_s: float | None) -> None:
        """``control.base.SensorLatencyAware``: the sensor latency the hardware profile states (s), for
        the lag design; None: ``feed_physics.DESIGN_SENSOR_LATENCY_S``, the latest the controller is
        made for. The lag design is redone with it."""
        stated = feed_physics.DESIGN_SENSOR_LATENCY_S if latency_s is None else float(latency_s)
        if not (math.isfinite(stated) and stated >= 0.0):
            raise ValueError(f"the sensor latency must be a non-negative time, got {latency_s!r}")
        self._sensor_latency_s = stated
        if self.settings.feed_gains_follow_lags:
            self._design_for_lags()

    def _design_for_lags(self) -> None:
        """The feed loop's gain ceiling (``feed_physics.sensitivity_ceiling``) for the arm's lag
        (measured, else the nominal) and the sensor's latency (stated, else the latest:
        ``use_sensor_latency``); a derived start ramp stretched by 1/min(1, headroom) so that its steady
        lag, the start's overshoot, stays as designed."""
        st = self.settings
        lag = self._arm.estimate()
        self.arm_lag = lag
        tau_s = lag.time_constant_s if lag is not None else feed_physics.NOMINAL_ARM_TIME_CONSTANT_S
        delay_ticks = lag.delay_ticks if lag is not None else 0
        p = st.pfdl_parameters(self.period_s)
        integral_gain = feed_physics.integral_gain_mm_s_per_n_s(
            p.lambda_n2_per_mm2, p.initial_pseudo_gradient_n_per_mm[0], p.rho[0], self.period_s
        )
        lags = feed_physics.FeedLoopLags(
            arm_time_constant_s=tau_s,
            sensor_latency_s=self._sensor_latency_s,
            pipeline_delay_s=delay_ticks * self.period_s,
            position_gain_per_s=self._position_gain_per_s,
        )
        ceiling = feed_physics.sensitivity_ceiling(
            st.admittance_kf_mm_s_per_n / (1.0 + st.admittance_kd), integral_gain, lags
        )
        self._headroom = ceiling / self._s0_n_per_mm_s
        if st.feed_predictor and st.feed_gains_at_ceiling:  # control.feed_predictor: more gain allowed
            self._predictor = FeedPredictor(self.period_s, tau_s, self._position_gain_per_s, lags.dead_time_s)
            self._headroom *= PREDICTOR_HEADROOM
            kf = st.admittance_kf_mm_s_per_n
            # A factor on K_f cannot raise a K_f of 0, the range's closed low end: a profile that turns
            # the proportional action off keeps it off (a setting that is accepted takes effect).
            self._kf_factor = (
                proportional_gain_at_cut_pole(kf, integral_gain, lags.cut_lag_s) / kf if kf > 0.0 else 1.0
            )
            self._ceiling_max_ratio = feed_physics.MAX_VELOCITY_RATIO * PREDICTOR_HEADROOM
        self._kf_follows = True
        if st.start_ramp_s is None:
            self.start_ramp_s = self._derived_ramp_s / min(1.0, self._headroom)

    # ------------------------------------------------------------------ protocol
    def reset(self, t_s: float) -> None:
        self._vertical.reset()
        self._contact = CutComponentEstimator(self.setpoints.feed_magnitude_n, self.setpoints.vertical_n)
        self._last_feed_mm_s = 0.0
        self._mfac.reset(self._initial_step_mm)
        self._milling = False
        self._cut_started = False
        self._ramp_start_n = 0.0
        self._start_capped = False
        self._step_mm = self._initial_step_mm
        self._applied_change_mm = 0.0
        self._previous_feed_error_n = None
        self._last_step = None
        self._stopped = False

    def engage(self, t_s: float, vertical_n: float) -> float:
        """Vertical velocity (mm/s) from the fuzzy PID alone, F_total_e = F_vertical_e; feed stopped."""
        if self._milling:
            self._vertical.restart_change()
            self._milling = False
        sp = self.setpoints
        self._contact.held(t_s, vertical_n)  # F_0 for the drag from the intercept (control.contact)
        return self._vertical.update(t_s, sp.vertical_n, vertical_n, sp.vertical_n - vertical_n)

    def sheath_drag(self, drag_n: float) -> None:
        """The sheath's sliding drag in the feed reading (``control.base.SheathDrag``): the contact
        estimate takes it off |F_feed| before the cut's component (``control.contact``)."""
        self._contact.sheath_drag(drag_n)

    def start_cut(self, t_s: float, feed_velocity_mm_s: float, feed_magnitude_n: float) -> None:
        """The cut starts at ``t_s`` (the procedure's approach met bone; ``feed_physics``: the approach):
        the ramp is timed from here and starts at the contact's measured force ``feed_magnitude_n`` (N),
        and the MFAC starts from the step that gives the approach's ``feed_velocity_mm_s`` at zero error
        (no bump in the feed). The next ``mill`` is the cut's first tick."""
        velocity = min(max(float(feed_velocity_mm_s), 0.0), FEED_VELOCITY_LIMIT_MM_S)
        step_mm = (1.0 + self.settings.admittance_kd) * velocity * self.period_s
        self._mfac.reset(step_mm)
        self._step_mm = step_mm
        self._applied_change_mm = 0.0
        self._last_step = None
        self._cut_started = True
        if self.settings.feed_gains_follow_lags:
            self._design_for_lags()  # the arm has moved by now: its lag is measured
        if self._predictor is not None:
            self._predictor.reset(velocity)  # the approach fed at it
        self._milling_started_s = t_s
        self._approach_mm_s = velocity
        self._start_capped = self.settings.start_follows_force
        magnitude = float(feed_magnitude_n)
        self._ramp_start_n = magnitude if magnitude == magnitude else 0.0  # NaN: from 0

    def _vertical_mm_s(self, t_s: float, feed_n: float, vertical_n: float, feed_error_n: float) -> float:
        """The vertical path: the fuzzy PID on the sheath's contact (the reading less the cut's vertical
        component, ``control.contact``), F_vertical_e = F_vertical,d − contact. While the component is
        being identified the vertical axis is held still (0 mm/s) and the PID only follows."""
        contact = self._contact
        if not self.settings.identify_cut_component:
            sp_n = self.setpoints.vertical_n
            return self._vertical.update(t_s, sp_n, vertical_n, feed_error_n + (sp_n - vertical_n))
        if contact.update(t_s, feed_n, vertical_n, self._last_feed_mm_s):
            self._vertical.track(t_s, contact.running_contact_n(feed_n, vertical_n))
            return 0.0
        contact_n = contact.contact_n(feed_n, vertical_n)
        sp_n = self.setpoints.vertical_n
        return self._vertical.update(t_s, sp_n, contact_n, feed_error_n + (sp_n - contact_n))

    def _kf_factor_now(self) -> float:
        """K_f's factor this tick: the cut's pole's (``_kf_factor``) once the contact estimate's window
        has closed, 1 while it is open. The window fits the vertical reading's slope over the feed
        force's build-up (``control.contact``), and k̂ there is fixed for the rest of the run; a faster
        proportional action changes that build-up, and with it k̂ by ±0.002 (envelope seed 1005, goat
        0.2 mm/s, drift-free: 0.1714 → 0.1691, a 0.03 N bias of the held contact for the rest of the
        run). The noise the cut's pole is for is the steady cut's, after the window."""
        return 1.0 if self._contact.holding else self._kf_factor

    def _step_for_mm_s(self, velocity_mm_s: float) -> float:
        """The MFAC step (mm per tick) for which (16) gives ``velocity_mm_s`` at zero error."""
        return (1.0 + self.settings.admittance_kd) * velocity_mm_s * self.period_s

    def _approaching(self, t_s: float, force_magnitude_n: float) -> bool:
        """Whether the cut is still an approach: until the measured force first reaches the set-point,
        while the MFAC's V̂ is at or above what that force (less the sheath's drag) says the least
        resistant bone allows (``feed_physics.start_velocity_cap_mm_s``), no bone resists yet. Then the
        feed is the approach's, the MFAC holds its step and the ramp is timed from here at this force,
        as ``start_cut`` does when the procedure's approach meets bone."""
        if not self._start_capped:
            return False
        sp = self.setpoints
        drag_bound_n = max(self._contact.drag_n, SHEATH_FRICTION_MAX * sp.vertical_n)
        if feed_physics.start_released(force_magnitude_n, sp.feed_magnitude_n, drag_bound_n):
            self._start_capped = False
            return False
        cap_mm_s = feed_physics.start_velocity_cap_mm_s(
            sp.vref_mm_s,
            sp.feed_magnitude_n,
            force_magnitude_n - self._contact.drag_n,
            self._approach_mm_s,
            self.settings.cutting_velocity_exponent,
        )
        if self._step_mm < self._step_for_mm_s(cap_mm_s):
            return False
        step_mm = self._step_for_mm_s(self._approach_mm_s)
        self._mfac.reset(step_mm)
        self._step_mm = step_mm
        self._applied_change_mm = 0.0
        self._milling_started_s = t_s
        self._ramp_start_n = max(force_magnitude_n, 0.0)
        return True

    def mill(self, t_s: float, feed_n: float, vertical_n: float) -> MillingOutput:
        sp = self.setpoints
        st = self.settings
        if not self._milling:
            self._vertical.restart_change()
            self._previous_feed_error_n = None
            self._milling = True
            if not self._cut_started:  # no start_cut: the cut starts at this first milling tick
                self._milling_started_s = t_s
                self._ramp_start_n = 0.0
                self._approach_mm_s = self._default_approach_mm_s
                self._start_capped = st.start_follows_force
                if st.feed_gains_follow_lags:
                    self._design_for_lags()
                if self._predictor is not None:
                    self._predictor.reset(0.0)  # the feed was stopped before milling
            self._cut_started = False
            self._contact.start(t_s)
        # The set-point the feed holds ramps up from the cut's start (feed_physics: the start).
        desired_n = feed_physics.ramped_setpoint_n(
            sp.feed_magnitude_n, t_s - self._milling_started_s, self.start_ramp_s, self._ramp_start_n
        )
        # V̂/V_ref: the set-point's sensitivity over this bone's (feed_physics: the sensitivity).
        if st.feed_gains_at_ceiling and st.feed_gains_follow_lags:  # feed_physics.ceiling_ratio
            ratio = feed_physics.ceiling_ratio(
                self._step_mm, self._nominal_step_mm, self._headroom, self._ceiling_max_ratio
            )
        else:
            ratio = feed_physics.sensitivity_ratio(
                self._step_mm, self._nominal_step_mm, self._headroom, self._max_ratio
            )
        measured_error_n = -desired_n - feed_n
        vertical_mm_s = self._vertical_mm_s(t_s, feed_n, vertical_n, measured_error_n)
        # The feed loop's force: the measured one, with the predictor's correction (control.feed_predictor).
        loop_force_n = -feed_n
        if self._predictor is not None:
            s = cut_sensitivity_n_per_mm_s(self._s0_n_per_mm_s, self._step_mm, self._nominal_step_mm)
            loop_force_n += self._predictor.correction_n(s)
        feed_error_n = loop_force_n - desired_n

        previous = self._previous_feed_error_n
        feed_error_change_n = 0.0 if previous is None else feed_error_n - previous
        force_magnitude_n = -feed_n
        self._stopped = threshold_exceeded(force_magnitude_n, self._admittance.threshold_n)
        if self._stopped:
            # Threshold branch of (16): no feed. The MFAC holds its state, including the step change it
            # last made, which reaches it as Δl_feed at its next step (see the module docstring).
            self._last_step = None
            feed_mm_s = 0.0
        elif self._approaching(t_s, force_magnitude_n):  # no bone resists yet (feed_physics)
            self._last_step = None
            feed_mm_s = self._approach_mm_s
        else:
            limit_n = self.settings.mfac_error_limit_fraction * sp.feed_magnitude_n
            change_limit_n = limit_n * self._change_limit_per_error_limit
            error_n = min(max(feed_error_n, -limit_n), limit_n)
            scale = ratio if st.mfac_follows_sensitivity or st.feed_gains_follow_lags else 1.0
            if st.mfac_gain_held_to_design:  # feed_physics.integral_gain_scale: φ̂_1's drift
                p = self._mfac.params
                scale *= feed_physics.integral_gain_scale(
                    self._mfac.pseudo_gradient_n_per_mm[0],
                    p.initial_pseudo_gradient_n_per_mm[0],
                    p.lambda_n2_per_mm2,
                )
            step = self._mfac.step(
                scale * error_n,
                min(max(feed_error_change_n, -change_limit_n), change_limit_n),
                self._applied_change_mm,
            )
            self._last_step = step
            new_step_mm = min(max(step.u_mm, 0.0), self._max_step_mm)
            self._applied_change_mm = new_step_mm - step.previous_u_mm
            self._step_mm = new_step_mm
            out = admittance_velocity(
                self._admittance,
                new_step_mm / self.period_s,
                desired_n,
                loop_force_n,
                kf_scale=(ratio if self._kf_follows else 1.0) * self._kf_factor_now(),
            )
            feed_mm_s = min(max(out.velocity_mm_s, 0.0), FEED_VELOCITY_LIMIT_MM_S)
        if self._predictor is not None:
            self._predictor.step(feed_mm_s)
        self._previous_feed_error_n = feed_error_n
        self._last_feed_mm_s = feed_mm_s  # the contact estimator's travel (control.contact)
        return MillingOutput(
            feed_velocity_mm_s=feed_mm_s,
            vertical_velocity_mm_s=vertical_mm_s,
            cut_vertical_fraction=self._contact.fraction,
            sheath_drag_n=self._contact.drag_n,
        )
