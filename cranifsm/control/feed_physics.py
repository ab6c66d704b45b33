"""What the cutting law says about the feed loop: its sensitivity, and the start ramp it allows.

The bone's feed force follows the feed velocity v through the cutting law of DESIGN.md section 4,
|F*| = k·h·hard·v^a (a ≈ 0.8), reached through the cut's first-order lag. Two consequences shape the
hybrid controller's feed axis (``cranifsm.control.hybrid``):

**The sensitivity moves with the bone.** dF/dv = a·|F|/v: at the set-point, held by the velocity v_d,
it is S = a·|F_d|/v_d. On the skull the set-point was chosen for (the paper's condition) v_d = V_ref;
a skull that resists c times more (thicker, harder: c = h·hard against the nominal) holds the set-point
at v_d = V_ref·c^(−1/a), so S grows as c^(1/a): 6.0× in a 2.2× hard spot of a 19 mm goat skull (c = 4.2
against the 10 mm nominal), 0.53× in a 6 mm one. The feed loop's gains (K_f·S, the MFAC's integral
gain × S) grow with it, and the loop's phase margin falls: the crossover moves into the arm's lag and
the loop's delays, and the MFAC's integral rings (8 Hz, 5.8 % true feed RMSE on that skull). The
controller knows v_d without a model: it is what the MFAC has adapted, V̂ = l_feed/T, and
V̂/V_ref = (S at the set-point's skull)/(S here). :func:`sensitivity_ratio` scales the MFAC's gain by
``SENSITIVITY_HEADROOM``·V̂/V_ref, at most 1: the tuned gains act unchanged up to twice the set-point's
sensitivity (every default skull, hard spots included) and beyond it the loop gain is held at that of
twice the sensitivity, where the phase margin with the world's lags is still ≥ 30°
(``tests/control/test_feed_loop_bound.py``).

**The start.** Milling starts with no force and a set-point of |F_d|. A step makes the MFAC integrate
the whole set-point while the force builds through the cut's lag, and the wound-up feed overshoots the
set-point (19–32 % on the default skulls, 115 % on a hard 20 mm goat skull). Instead the set-point the
feed loop holds ramps from 0 to |F_d| over ``T_r`` (:func:`start_ramp_s`). Why that T_r: the feed loop
is type 1 for a force set-point (the MFAC integrates the error into a velocity, and the force follows
the velocity), so it follows a ramp of rate r = |F_d|/T_r with a steady lag of r/g_I, where
g_I = K_I·S (1/s) is the loop's integral rate: K_I the MFAC's integral gain in (mm/s)/(N·s) and S the
sensitivity above. When the ramp ends the lag closes; for the loop's damping (ζ = (1 + K_f·S)/(2·√(g_I·τ))
≈ 0.67 with the cut's lag τ = 0.15 s at the shipped gains) the force overshoots by at most about that
lag. Keeping it within ``START_OVERSHOOT_FRACTION`` of |F_d| gives T_r = 1/(fraction·g_I). The
fraction is half the 10 % the start may overshoot: the other half is the cutting noise's peaks (its
1 % std, 3σ over the first seconds) and the sensor's quantisation (1/16 N). With the gains scaled by
V̂/V_ref, g_I is the same on every skull, so one T_r serves them all.

**The approach.** The ramp only works if the force can follow it, and at the start of milling the
cutter may not touch bone yet: the burr hole's registration (up to 0.3 mm per axis) and the arm's
calibration (0.1–0.5 mm at the burr hole) leave a gap of air between the cutter and the cut face.
A ramp timed from the phase's start finishes in that air while the MFAC integrates the whole
set-point, and the wound-up feed meets the face at up to the 0.5 mm/s cap (130–228 % of |F_d| on
envelope worlds). So milling begins with an approach (``cranifsm.procedure.phases.milling``): the
feed runs at a constant v_a, the MFAC is not stepped (no wind-up, no force to learn from) and the
ramp does not run, until the measured feed force shows bone contact
(``cranifsm.procedure.bone_contact``); the ramp is timed from that contact, starting at the force
measured there, and the MFAC starts from the step that gives v_a (:meth:`HybridController.start_cut`).

Why that v_a (:func:`approach_velocity_mm_s`). Meeting bone at v_a, the force rises through the
cut's lag τ toward F*_a = k·h·hard·v_a^a; nothing acts on it until contact is detected (at F_c) and
the loop's reaction reaches the cutter D later (the sensor's latency, the loop's command pipeline,
the arm's lag: ``APPROACH_DEAD_TIME_S``). Over D the force can rise by at most F*_a·D/τ (the lag's
initial slope bounds its rise). The loop must catch it there: F_c + F*_a·D/τ ≤ (1 +
``START_OVERSHOOT_FRACTION``)·|F_d|, half the 10 % again (the other half for the noise), with F_c at
most ``CONTACT_FRACTION_MAX``·|F_d|. On bone c times more resistant than the set-point's,
F*_a = c·|F_d|·(v_a/V_ref)^a, and the controller is made for c up to (1/``MIN_SENSITIVITY_RATIO``)^a
= 6.3 (its hardest bone, below). So

    v_a = V_ref · [(1 + 0.05 − F_c/|F_d|)·τ/(D·c_max)]^(1/a) = 0.18·V_ref

(τ = 0.15 s, D = 0.075 s, F_c ≤ 0.25·|F_d|, a = 0.8): 0.018 mm/s at 0.1 mm/s, 0.036 mm/s at 0.2.
Faster than the controller's own start V̂ = 0.1·V_ref (which holds |F_d| on the hardest bone
without any reaction), because the loop answers within D of contact. On the set-point's bone the
force at v_a is 0.18^a = 25 % of |F_d| (51 % on a skull twice as resistant), and the ramp raises it.
The approach is bounded (``APPROACH_MAX_MM``): beyond it the cutter is not where the bone is, and
milling ends in ``engagement_failed`` rather than feeding on.

Pure arithmetic; no state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MIN_SENSITIVITY_RATIO = 0.1
"""The smallest factor :func:`sensitivity_ratio` scales the gains by (V̂ = V_ref/20: a bone 20^a ≈ 11×
more resistant than the set-point's, beyond the profiles' thickest goat skull, 2× the nominal, with a
3× hard spot, 6×). The feed also starts from V̂ = this × V_ref: until the force says otherwise, the
controller assumes bone that resists 10^a ≈ 6.3× more than the set-point's, the hardest it is made for."""

SENSITIVITY_HEADROOM = 2.0
"""The gains are scaled down only where the bone's sensitivity exceeds this multiple of the set-point's:
up to it the tuned loop keeps a phase margin of ≥ 30° with the world's lags
(``tests/control/test_feed_loop_bound.py``), so no default skull sees a change."""

START_OVERSHOOT_FRACTION = 0.05
"""The start ramp is sized so that its steady lag, the overshoot it can leave, is this fraction of
|F_d| (half of the 10 % allowed; see the module docstring)."""


ASSUMED_VELOCITY_EXPONENT = 0.8
"""a of the cutting law as the start assumes it where no controller setting says otherwise (the
procedure's approach; ``HybridSettings.cutting_velocity_exponent`` has the same default). Bone's a is
0.7–0.9; since v_a/V_ref < 1, a real a above the assumed one lowers the force at v_a, and one of 0.7
raises it by 0.18^(−0.1) = 19 %, within the bound's margin (``tests/control/test_approach_bound.py``:
4·v_a is where it overshoots)."""

CUT_LAG_S = 0.15
"""τ, the cut's first-order lag the start is sized for (DESIGN.md section 4: the force follows a feed
change over ~0.15 s of chip formation); a longer lag only slows the rise the approach must catch."""

APPROACH_DEAD_TIME_S = 0.075
"""D: from the sample that first shows contact to the cutter's feed answering it, at worst: the sensor's
latency (up to 3 samples at 200 Hz, 15 ms: an on-board filter and a network hop), the loop's command
pipeline (two ticks, 10 ms: ``tests/control/feedplant.py`` measured it) and the arm's velocity lag
(up to 0.05 s for UR, Franka and KUKA arms)."""

CONTACT_FRACTION_MAX = 0.25
"""F_c/|F_d| at most: the contact threshold (``cranifsm.procedure.bone_contact``: the lower of its
absolute test, the sheath's sliding drag up to 0.4·2 N plus five sensor-noise σ ≤ 0.08 N plus half a
1/16 N step, and its relative one) is at most 1.23 N, a quarter of the smallest set-point (the dog's
5 N)."""

APPROACH_MAX_MM = 1.0
"""The approach gives up after this much feed without bone contact: the burr hole's registration (up
to 0.3 mm) and the arm's calibration at the burr hole (up to 0.5 mm) put the cut face at most ~0.6 mm
from the planned edge (``procedure.machine.BREAKTHROUGH_ZONE_MM`` argues the same for the path's end);
1 mm leaves a margin. Further, the cutter is not where the bone is."""


def hardest_bone_ratio(velocity_exponent: float) -> float:
    """c_max = (1/``MIN_SENSITIVITY_RATIO``)^a: the most resistant bone, against the set-point's, the
    feed loop is made for (6.3 at a = 0.8)."""
    return float((1.0 / MIN_SENSITIVITY_RATIO) ** velocity_exponent)


def approach_velocity_mm_s(vref_mm_s: float, velocity_exponent: float) -> float:
    """v_a = V_ref·[(1 + ``START_OVERSHOOT_FRACTION`` − ``CONTACT_FRACTION_MAX``)·τ/(D·c_max)]^(1/a)
    (mm/s): the fastest approach whose force build-up at first contact the loop can catch within the
    start's budget on the hardest bone (module docstring)."""
    if not (math.isfinite(vref_mm_s) and vref_mm_s > 0.0):
        raise ValueError(f"V_ref must be positive, got {vref_mm_s!r}")
    if not (math.isfinite(velocity_exponent) and velocity_exponent > 0.0):
        raise ValueError(f"the cutting law's exponent must be positive, got {velocity_exponent!r}")
    force_ratio = (1.0 + START_OVERSHOOT_FRACTION - CONTACT_FRACTION_MAX) * CUT_LAG_S / APPROACH_DEAD_TIME_S
    return float(
        vref_mm_s * (force_ratio / hardest_bone_ratio(velocity_exponent)) ** (1.0 / velocity_exponent)
    )


def integral_gain_mm_s_per_n_s(
    lambda_n2_per_mm2: float, phi_1_n_per_mm: float, rho_1: float, period_s: float
) -> float:
    """K_I of the MFAC law (7) as a velocity integral gain, (mm/s) per N·s: each tick adds
    ρ_1·|φ̂_1|·e/(λ + φ̂_1²) mm to the feed step, i.e. that / T mm/s to the velocity, T times a second."""
    return rho_1 * abs(phi_1_n_per_mm) / ((lambda_n2_per_mm2 + phi_1_n_per_mm * phi_1_n_per_mm) * period_s**2)


def nominal_sensitivity_n_per_mm_s(desired_n: float, vref_mm_s: float, velocity_exponent: float) -> float:
    """S = a·|F_d|/V_ref, N per mm/s: dF/dv of the cutting law at the set-point on its own skull."""
    return velocity_exponent * abs(desired_n) / vref_mm_s


def start_ramp_s(integral_gain: float, sensitivity_n_per_mm_s: float) -> float:
    """T_r = 1/(``START_OVERSHOOT_FRACTION``·K_I·S), s: the ramp whose steady lag is that fraction of
    the set-point (module docstring). ``integral_gain`` K_I in (mm/s)/(N·s), S in N/(mm/s)."""
    rate_per_s = integral_gain * sensitivity_n_per_mm_s
    if not (math.isfinite(rate_per_s) and rate_per_s > 0.0):
        raise ValueError(f"the feed loop's integral rate must be positive, got {rate_per_s!r}")
    return 1.0 / (START_OVERSHOOT_FRACTION * rate_per_s)


def ramped_setpoint_n(desired_n: float, elapsed_s: float, ramp_s: float, start_n: float = 0.0) -> float:
    """min(|F_d|, F_0 + |F_d|·elapsed/T_r): the set-point the feed loop holds ``elapsed_s`` into the cut,
    rising at the ramp's rate |F_d|/T_r from ``start_n`` F_0 (the force measured at bone contact, 0 by
    default; clamped to [0, |F_d|]); the full set-point at once for ``ramp_s`` 0. Starting at the
    contact's force keeps the ramp's rate, and so its steady lag (module docstring), and makes no bump."""
    if ramp_s <= 0.0:
        return desired_n
    start = min(max(start_n, 0.0), desired_n)
    return min(desired_n, start + desired_n * max(elapsed_s, 0.0) / ramp_s)


def sensitivity_ratio(
    step_mm: float,
    nominal_step_mm: float,
    headroom: float = SENSITIVITY_HEADROOM,
    max_ratio: float = 1.0,
) -> float:
    """headroom·V̂/V_ref (the MFAC's step over the step at V_ref), within [``MIN_SENSITIVITY_RATIO``,
    1]: the factor that holds the feed loop's gain at most at its value for a bone ``headroom`` times as
    sensitive as the set-point's (twice by default; the lags' ceiling over S_0 with
    ``HybridSettings.feed_gains_follow_lags``).

    ``max_ratio`` > 1 raises the gains on bone less sensitive than the set-point's (V̂ > V_ref) by
    V̂/V_ref, at most ``max_ratio``: S = S_0·V_ref/V̂ there, so the loop's gain is held at the
    set-point's, S_0·(K_f, K_I), instead of falling with S (``HybridSettings.feed_gains_follow_thin_bone``).
    Never above the headroom's factor: a loop at S_0 keeps its margin only where S_0 is below the
    ceiling (headroom ≥ 1)."""
    x = step_mm / nominal_step_mm
    return min(max(headroom * x, MIN_SENSITIVITY_RATIO), max(1.0, min(x, max_ratio)))


def ceiling_ratio(step_mm: float, nominal_step_mm: float, headroom: float, max_ratio: float) -> float:
    """headroom·V̂/V_ref within [``MIN_SENSITIVITY_RATIO``, ``max_ratio``]: the factor on K_f and on the
    MFAC's error that puts the feed loop *at* its gain ceiling on the bone the MFAC has adapted to
    (``HybridSettings.feed_gains_at_ceiling``), not only below it as :func:`sensitivity_ratio` does.

    Why: the sensitivity there is S = S_0·V_ref/V̂ (the cutting law, module docstring), so the loop's
    gains scaled by r are r·S·(K_f, K_I) = (S_max/S_0)·S_0·(K_f, K_I) = S_max·(K_f, K_I) on every bone:
    the loop the phase-margin ceiling allows (:func:`sensitivity_ceiling`), the fastest one with
    ``FEED_PHASE_MARGIN_DEG`` of margin. :func:`sensitivity_ratio` held it at S_0's gains wherever
    S ≤ S_max (every default skull, thin ones raised back to S_0's), 1.3–2.7× below the ceiling with the
    envelope's lags: a loop slower than its lags need, which left the thin 0.2 mm/s dog skulls' hard-spot
    edges and cutting noise (its std grows with the feed, 1.7× on a 4 mm skull) at 3–4 % true feed RMSE.
    ``max_ratio`` bounds the raise (``MAX_VELOCITY_RATIO``: bone thinner than the loop is made for is not
    fed with gains beyond 3× the tuned ones)."""
    x = step_mm / nominal_step_mm
    return min(max(headroom * x, MIN_SENSITIVITY_RATIO), max_ratio)


# --- The feed loop's lags: the gain ceiling a phase margin allows (issue 15 point 5) ---------------

FEED_PHASE_MARGIN_DEG = 30.0
"""The phase margin the feed loop keeps at its gain ceiling (:func:`sensitivity_ceiling`). 30° is what
the tuned gains keep on the nominal arm at twice the set-point's sensitivity (the old fixed headroom,
``SENSITIVITY_HEADROOM``, every default skull's hard spots inside it), so on the nominal arm the
ceiling is where the shipped loop already worked; on a slower arm it moves down with the lag."""

DESIGN_SENSOR_LATENCY_S = 0.015
"""The sensor latency the ceiling is computed for when nothing states the sensor's: the latest the
controller is made for (3 samples at 200 Hz, an on-board filter and a network hop, as
``APPROACH_DEAD_TIME_S``), the envelope's latest. A hardware profile that states its sensor's latency
(``[channels] ft_latency_s``) gets the ceiling for that latency instead (``HybridController.
use_sensor_latency``): later than 15 ms the assumed value would leave less than the 30° margin (a
30 ms sensor on the nominal arm: the 15 ms ceiling keeps 12°), earlier it holds the gains lower than
they need be (goat at 0.1 mm/s on the nominal arm: 1.89 × S_0 at 5 ms against 1.36 at 15 ms). A
scenario that sets the simulated sensor's latency itself (every envelope world) is not described by
the statement; the run uses this."""

LOOP_DELAY_S = 0.0075
"""The loop's own delay beyond the sensor's latency and the pipeline delay the arm's fit found: from the
sample read to the command applied one tick later, and half a tick for the command held over its tick,
1.5 ticks at the reference 200 Hz. Kept at that value at any loop rate: a faster loop's shorter delay
only adds margin, and the feed loop stays the same at 200 Hz and 1 kHz (``test_period_invariance``)."""

NOMINAL_ARM_TIME_CONSTANT_S = 0.02
"""The arm lag assumed when none was measured (``cranifsm.control.arm_lag``): the hardware profiles'
nominal ``[arm] time_constant_s``."""

RESOLVED_RATE_GAIN_PER_S = 20.0
"""K_p of eq. (17) (``[kinematics] position_gain_per_s``, the profiles' default): the reference pose
integrates the commanded feed and K_p pulls the arm onto it, which makes the arm's response to a feed
command second order (:func:`arm_feed_response`)."""

_FREQUENCIES_RAD_S = np.logspace(-0.5, 2.5, 2000)
"""0.3–300 rad/s: the feed loop's crossovers lie at 5–40 rad/s."""


def arm_feed_response(s: complex, time_constant_s: float, position_gain_per_s: float) -> complex:
    """The tool's feed velocity over the commanded one, for an arm whose joint velocities follow their
    command with the lag τ and the resolved-rate tracking of eq. (17): the command is q̇ = J†(v_d +
    K_p·(p_ref − p)) with p_ref the integral of v_d, so V/V_d = (s + K_p)/(τ·s² + s + K_p): resonant at
    √(K_p/τ) with damping 1/(2√(K_p·τ)), 0.79 on the nominal 0.02 s arm and 0.52 on a 0.047 s one,
    where it lifts the loop's gain by 1.4× near 20 rad/s, the feed loop's crossover."""
    return (s + position_gain_per_s) / (time_constant_s * s * s + s + position_gain_per_s)


@dataclass(frozen=True, slots=True)
class FeedLoopLags:
    """The feed loop's lags and delays, as :func:`feed_loop_phase_margin_deg` and
    :func:`sensitivity_ceiling` model them: the arm's velocity lag ``arm_time_constant_s`` τ_arm (measured,
    ``control.arm_lag``, else ``NOMINAL_ARM_TIME_CONSTANT_S``), the resolved rate's
    ``position_gain_per_s`` K_p (:func:`arm_feed_response`), the cut's lag ``cut_lag_s`` τ_cut, and the
    loop's dead time T_d = ``sensor_latency_s`` + ``loop_delay_s`` + ``pipeline_delay_s`` (the
    sensor's latency, the loop's own delay, the command pipeline's delay the arm's fit found)."""

    arm_time_constant_s: float
    sensor_latency_s: float = DESIGN_SENSOR_LATENCY_S
    pipeline_delay_s: float = 0.0
    loop_delay_s: float = LOOP_DELAY_S
    position_gain_per_s: float = RESOLVED_RATE_GAIN_PER_S
    cut_lag_s: float = CUT_LAG_S

    @property
    def dead_time_s(self) -> float:
        """T_d (s): the sensor's latency, the loop's delay and the pipeline's delay."""
        return self.sensor_latency_s + self.loop_delay_s + self.pipeline_delay_s


def feed_loop_phase_margin_deg(
    sensitivity_n_per_mm_s: float, kf_mm_s_per_n: float, integral_gain: float, lags: FeedLoopLags
) -> float:
    """180° + arg L(jω_c), ω_c the highest gain crossover of the linearised feed loop

        L(s) = S·(K_f + K_I/s)·A(s)·e^(−s·T_d)/(1 + s·τ_cut),  A = :func:`arm_feed_response`

    (S the cut's sensitivity at the set-point, K_f the admittance gain, K_I the MFAC's integral gain in
    (mm/s)/(N·s), T_d, τ_cut and A's τ_arm, K_p from ``lags``); 180 when |L| never reaches 1, negative
    when unstable."""
    return _phase_margin_deg(sensitivity_n_per_mm_s, _LoopShape(kf_mm_s_per_n, integral_gain, lags))


class _LoopShape:
    """The parts of :func:`feed_loop_phase_margin_deg`'s L(s) that do not depend on S, over the
    frequency grid, computed once for the many S of :func:`sensitivity_ceiling`'s bisection (3.4 ms for
    its 50 steps otherwise, one late tick at 1 kHz where the cut starts). L is evaluated in the same
    order as before, ((S·PI)·A)/C, so every S gives the same bits."""

    __slots__ = ("arm", "controller", "cut", "dead_time_s")

    def __init__(self, kf_mm_s_per_n: float, integral_gain: float, lags: FeedLoopLags) -> None:
        s = 1j * _FREQUENCIES_RAD_S
        self.controller = kf_mm_s_per_n + integral_gain / s
        self.arm = arm_feed_response(s, lags.arm_time_constant_s, lags.position_gain_per_s)  # type: ignore[arg-type]
        self.cut = 1.0 + s * lags.cut_lag_s
        self.dead_time_s = lags.dead_time_s


def _phase_margin_deg(sensitivity_n_per_mm_s: float, shape: _LoopShape) -> float:
    """:func:`feed_loop_phase_margin_deg` on a precomputed :class:`_LoopShape`."""
    loop = sensitivity_n_per_mm_s * shape.controller * shape.arm / shape.cut
    above = np.abs(loop) >= 1.0
    crossings = np.flatnonzero(above[:-1] & ~above[1:])
    if crossings.size == 0:
        return 180.0
    i = int(crossings[-1])
    # The rational part's phase lies in (−270°, 0°]; the delay adds −ω·T_d.
    rational_deg = math.degrees(math.atan2(loop[i].imag, loop[i].real))
    if rational_deg > 0.0:
        rational_deg -= 360.0
    return 180.0 + rational_deg - math.degrees(float(_FREQUENCIES_RAD_S[i]) * shape.dead_time_s)


def sensitivity_ceiling(
    kf_mm_s_per_n: float,
    integral_gain: float,
    lags: FeedLoopLags,
    margin_deg: float = FEED_PHASE_MARGIN_DEG,
) -> float:
    """S_max, N per mm/s: the largest cut sensitivity at which the feed loop with these gains and
    ``lags`` keeps ``margin_deg`` of phase margin (bisection on :func:`feed_loop_phase_margin_deg`,
    which falls as S rises). Above it the controller scales K_f and the MFAC's integral by S_max/S, so
    the loop is the one at S_max whatever the skull (``sensitivity_ratio``)."""
    shape = _LoopShape(kf_mm_s_per_n, integral_gain, lags)
    low, high = 1.0e-3, 1.0e4
    for _ in range(50):
        middle = math.sqrt(low * high)
        margin = _phase_margin_deg(middle, shape)
        if margin >= margin_deg:
            low = middle
        else:
            high = middle
    return low


# --- The feed loop's tail on the envelope (issue 15 point 5): the gain the MFAC really applies, thin
# bone, and a start that meets no bone -------------------------------------------------------------

MAX_VELOCITY_RATIO = 3.0
"""The largest V̂/V_ref the feed loop is made for: bone 3^a ≈ 2.4× less resistant than the set-point's
(c_min = 0.42). The profiles' thinnest skulls against their set-points' (a 4 mm dog skull holds 10 N at
1.6–1.9·V_ref on the envelope) lie inside it with the cutting law's exponent down to 0.7. Used twice:
thin bone's gains are raised by V̂/V_ref at most this far (:func:`sensitivity_ratio`), and at the start
the feed may run at most this much faster than the force measured says the set-point's bone would
allow (:func:`start_velocity_cap_mm_s`)."""


def integral_gain_scale(
    phi_1_n_per_mm: float, initial_phi_1_n_per_mm: float, lambda_n2_per_mm2: float
) -> float:
    """min(1, K_I(φ̂_1(1))/K_I(φ̂_1)): the factor on the MFAC's error that keeps its integral gain
    K_I = ρ_1·|φ̂_1|/((λ + φ̂_1²)·T²) (:func:`integral_gain_mm_s_per_n_s`) at most the one the gain
    ceiling was designed with (φ̂_1(1), :func:`sensitivity_ceiling`).

    Why: with λ ≫ φ̂_1², K_I grows in proportion to |φ̂_1|, and the estimate (5) drifts. Its innovation
    correlates the loop's own noise-driven steps Δu with the force changes Δy they cause a latency
    later, so φ̂_1 walks away from φ̂_1(1) on a noisy, late sensor: −300 to −790 N/mm over envelope
    seed 1070's run (0.078 N noise, 3 samples late), 2.6× the designed integral rate, past the phase
    margin the ceiling keeps; the loop rings at the slow arm's resonance √(K_p/τ_arm) (3.4 Hz on its
    0.039 s arm, 11 % true feed RMSE). An estimate below φ̂_1(1) only slows the loop, and is kept."""
    design = abs(initial_phi_1_n_per_mm) / (lambda_n2_per_mm2 + initial_phi_1_n_per_mm**2)
    now = abs(phi_1_n_per_mm) / (lambda_n2_per_mm2 + phi_1_n_per_mm**2)
    if not (math.isfinite(now) and now > design):
        return 1.0
    return design / now


AIR_FORCE_BOUND_N = 0.6
"""The most feed force, above the sheath's drag, that a cutter which meets no bone yet can read (N): the
envelope's noisiest sensor's 6 σ (6 · 0.08 = 0.48 N, about once in 10⁹ samples) and its largest drift,
0.2 N/min, over the 30 s from the tare to the cut's start (0.10 N). A reading beyond it and beyond the
drag is bone resisting the feed, whatever speed the start cap allows: the start is over
(``start_released``)."""


def start_released(measured_n: float, desired_n: float, drag_bound_n: float) -> bool:
    """Whether the start's approach is over: the measured |F| has reached the set-point, or is more than
    ``AIR_FORCE_BOUND_N`` above ``drag_bound_n``, the most the sheath's drag can be (the caller's: the
    friction's bound times the contact, or the drag measured if that is larger), so bone resists.
    Without the second test a hard bone that holds the force between the two at the approach's speed
    kept the cut an approach for good: the cap from that force stays under the MFAC's next step while
    the cut's lag delays the force's rise, and the cap check reset the MFAC to v_a each time (envelope
    seed 1037, goat 0.1 mm/s: 2.5–5 N for 28 s, 45 % true feed RMSE)."""
    return measured_n >= abs(desired_n) or measured_n - max(drag_bound_n, 0.0) > AIR_FORCE_BOUND_N


def start_velocity_cap_mm_s(
    vref_mm_s: float, desired_n: float, measured_n: float, approach_mm_s: float, velocity_exponent: float
) -> float:
    """The fastest feed the start allows with ``measured_n`` |F| of feed force:
    max(v_a, ``MAX_VELOCITY_RATIO``·V_ref·(|F|/|F_d|)^(1/a)), mm/s.

    The cutting law bounds the feed that makes a force: on bone c times as resistant as the
    set-point's, |F| = c·|F_d|·(v/V_ref)^a, so v = V_ref·(|F|/(c·|F_d|))^(1/a), and on the least
    resistant bone the loop is made for (c_min, ``MAX_VELOCITY_RATIO``) v is at most the cap. A feed
    beyond it is not cutting bone: the contact that started the cut was the sheath's drag or noise,
    or the cutter is still short of the face. The MFAC would wind up against the ramp in the air (the
    error clamp's rate, 0.45 mm/s per s at goat 0.1 mm/s) and meet the face fast: envelope seed 1048
    (goat, 0.1 mm/s, a 17–19 mm skull) reached 2.7·V_ref before the force rose, 184 % of |F_d|. Below
    the cap stays the approach's v_a, whose meeting with the hardest bone the loop catches
    (``approach_velocity_mm_s``), so the cut goes on as an approach until the force rises."""
    ratio = max(measured_n, 0.0) / abs(desired_n)
    return max(approach_mm_s, MAX_VELOCITY_RATIO * vref_mm_s * ratio ** (1.0 / velocity_exponent))
