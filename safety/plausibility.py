"""Is the force sensor telling the truth? Cross-checks against independent evidence (DESIGN.md section 6).

Pure logic: time and plain numbers in, a verdict out; no I/O, no clock reads. Two checks (the first
in two forms):

1. **The arm's own force estimate** (``safety.cross_check.ChannelCheck``). Per force axis (feed,
   vertical) the difference d = F_ft − F_arm of the tared F/T sample and the arm's estimate, both in the
   path frame, is averaged over a sliding window of ``window_s`` (only new F/T samples with a finite
   estimate count); a full window whose mean exceeds the tolerance T is a disagreement:
   ``force_implausible``. An honest pair differs by the arm's bias b (constant over a run), both
   channels' noise, the F/T's own slow drift and the F/T's latency against the arm. With N = window_s /
   sample_period samples and the channels' stated accuracies (σ_arm noise std, σ_b bias std, σ_ft noise
   std, q = resolution / √12 quantisation):

       σ_mean = √(σ_arm² + σ_ft² + q²) / √N                      the window mean's noise
       T_q = Z_BIAS · σ_b + Z_NOISE · σ_mean                     the arm's qualification bound
       T   = T_q + L + D                                         the cross-check's tolerance
       L   = n_L · (R_arm + 2 · Z_NOISE · σ_arm) / N              the channels' timing
       D   = ft_drift_n_per_min · MAX_RUN_MIN                    the F/T's drift over a run

   The timing term L. The channels see the same true force F n_L samples apart (n_L = the larger
   stated latency in samples, at least STEP_LATENCY_SAMPLES_MIN = 3, as check 1b), so an honest d
   carries F(j − n_L) − F(j); summed over the window's N samples that telescopes to the n_L values of F
   before the window less the window's last n_L, at most n_L times F's range over the window and the
   n_L samples before it, and its mean to n_L/N of that. F's range there is the arm's own range R_arm
   over those samples give or take its noise at either end (2 · Z_NOISE · σ_arm). It holds whatever
   the true force does, and a lie, which the arm does not see, does not widen it. (It assumes the
   arm's estimate is not older than the F/T sample, arm_latency_s ≤ ft_latency_s as in every shipped
   profile and the simulated arm: otherwise the newest true values are in neither the arm's range nor
   check 1b's.)
   It replaces a rate bound, max(ft_latency_s, arm_latency_s) · MAX_FORCE_RATE_N_S = 0.25 N (the
   stated 5 ms at the fastest honest *cutting* rate, 50 N/s), that an honest collision broke: on the
   lab envelope's seed 1060 (both species, both feed rates) the cutter's true position, 0.47 mm off
   the plan by the arm's calibration error (0.23 mm, 0.09°) and the burr hole's registration
   (−0.19 mm), drifted 0.03 mm further during the descent and crossed the burr hole's edge zone
   (0.5 mm) at 1.2 mm above the lower surface; the simulated bone pushed back with 200 N/mm · 4.1 mm
   = 819 N within one sample. The arm saw it at once, the F/T (2 samples of latency; the envelope
   draws 0–3, the profile states 1) two samples later, and in the first the window mean moved by
   819 / 100 = 8.2 N, past T = 5.35 N: ``force_implausible (insertion)`` with both channels honest.
   No rate bounds a collision; the arm's range does: there L = 3 · (819 + 6) / 100 = 24.8 N, and the
   run ends in the F/T's own, honest, overrange (``sensor_invalid``) one sample later.

   The stated accuracies (and both latencies) come from the hardware profile's ``[channels]``, whose
   defaults are the simulated world's (and today's shipped profiles' values: a 1 kHz sensor's latency is
   its datasheet's, not one sample period).
   Defaults (σ_arm 0.5 N, σ_b 1.0 N, σ_ft 0.02 N, q 0.018 N, 200 Hz, 0.5 s: N = 100, n_L = 3):
   σ_mean = 0.050 N, T_q = 4.5 + 0.30 = 4.80 N, L = 3 · 6 / 100 = 0.18 N at R_arm = 0 and 0.27 N over
   the arm's noise range in steady cutting (about 3 N), D = 0.03 N/min · 10 min = 0.30 N: T = 5.28 N
   (``tolerance_n``, the least it allows) to 5.37 N in steady cutting. Z_BIAS 4.5: an honest arm's
   bias exceeds it with probability 7·10⁻⁶ per axis and run; Z_NOISE 6: a window's noise exceeds it
   with probability 2·10⁻⁹, about 10⁻⁶ over a 10-minute run's ~1200 independent windows. A lie of x N
   shows after the window has seen it for (T/x)·window_s: a ±15 N bias within 0.18 s, a 0.5 N/s drift
   when it reaches T, 11 s after its onset (the geometric bound of check 2 holds meanwhile). A lie
   that comes with a true step of R N is seen later, by the step's n_L · R / N while the step is in
   the window (a 15 N lie with a true 100 N step: 0.38 s instead of 0.28 s).

   Which channel lies? Right after the tare the cutter is in free air (the tare needs it at rest
   there): the first full window after it *qualifies* the arm's estimate. If the F/T then reads zero
   (|mean| ≤ FT_FREE_AIR_N) and the arm does not (|mean d| > T_q) or is noisier than stated (a window
   std above SPREAD_FACTOR · √(σ_arm² + σ_ft² + q²)), the arm's channel is *disqualified* for the run:
   a failing second channel never trips an honest run, and the kinematic check below is then the only
   one. If the F/T itself does not read zero, the window is not used to judge the arm (an F/T fault
   must not be blamed on the arm); the next window tries again. After qualification a disagreement is
   the F/T's: ``force_implausible``, reported once: the sensor is then known to lie, and a check that
   went on tripping would refuse the operator's acknowledgement and so the safe retraction for good.
   An arm without an estimate (none, or non-finite) is never judged.

1b. **A step of the difference** (``safety.cross_check.ChannelCheck``, once the arm is qualified). The
   window mean of check 1 must outgrow the arm's bias allowance (4.5 σ_b) before it speaks, so a lie of
   x N shows only after (T/x)·window_s: 0.18 s for 15 N, in which a +15 N feed bias (the reading falls
   toward zero, the feed controller speeds up: 0.085 → 0.38 mm/s in a tick on a 19 mm goat skull) drove
   the true feed from 15 to 38 N. But the arm's bias is constant over a run, so it cancels from a
   *change* of d: the step check compares d's mean over the last k = STEP_WINDOW_S / period samples (0.1
   s: 20) with its mean over the N = window_samples before them (the baseline) and trips beyond

       T_step = Z_NOISE · σ · √(1/k + 1/N)  +  n_L · (R_arm + 2 · Z_NOISE · σ_arm) · (1/k + 1/N)  +  D_w

   - noise: the two means' difference has std σ·√(1/k + 1/N) (σ = sample_std_n);
   - timing: the channels see the same true force F n_L samples apart (n_L = the larger stated
     latency in samples, at least STEP_LATENCY_SAMPLES_MIN = 3), so an honest d carries
     F(t − n_L) − F(t); summed over a window of k samples that telescopes to a difference of two sums
     of n_L values of F, at most n_L times F's range over the samples the windows and the latency span
     (the same for the baseline's N). That range is the arm's own range R_arm over those samples, give
     or take its noise at either end (2 · Z_NOISE · σ_arm): a true step of the force (the cutter
     running into the hole, the feed falling from 30 N to 0 within a sample) widens the tolerance by
     itself, while a lie, which the arm does not see, does not;
   - D_w: the F/T's stated drift over the k + N samples (1e-4 N).
   Defaults (σ 0.50 N, σ_arm 0.5 N, k = 20, N = 100, n_L = 3): noise 0.735 N; in steady cutting R_arm
   is the arm's noise range, about 3 N, so T_step = 0.735 + 3 · 9 · 0.06 = 2.35 N, and a 15 N lie
   (contrast 15·m/k after m samples) shows in its 4th sample, 15 ms after the onset (+ the F/T's
   latency); on envelope goat 1173 the +15 N feed bias trips 0.16 s sooner than check 1 and the true
   feed stays at 15.9 N. A lie that builds up slower than T_step per window (a drift: 0.5 N/s moves d's
   step by 0.5 · 0.3 = 0.15 N) is check 1's. A one-sample −40 N spike moves the short mean by 2 N,
   within T_step; its own sample latches ``feed_force_limit`` in that tick anyway, which ranks above
   ``force_implausible``.

2. **The kinematics** (``dura_floor_mm``). Engagement finds the sheath's contact with the lower surface
   at height h_c (the force reached the engagement's contact fraction of its set-point). The sheath was
   then compressed (deformation ≥ 0), so the lower surface at the entry is at or below h_c. Along the
   path the lower surface rises at most ``surface_rise_mm`` above the entry's (the profile's
   ``surface_range_mm`` high end: every skull of the profile is planned with its surface at the entry
   at 0), so it is nowhere above h_c + rise. The dura withstands |VERTICAL_FORCE_LIMIT_N| = 6 N; with a
   dura no stiffer than ``limits.MAX_DURA_STIFFNESS_N_PER_MM`` (4 N/mm) that is DURA_ALLOWANCE_MM =
   1.5 mm of indentation. So a cutter at or above

       floor = h_c + rise − DURA_ALLOWANCE_MM

   cannot press the dura harder than the limit whatever the force sensor reads, and a cutter below it
   has been walked there by a lying sensor (with an honest one the vertical limit would have tripped
   first): ``force_implausible``. Honest margin: with z_c the sheath's deformation at the contact
   (0.37 mm at 1 N with the default sheath) the floor is z_c + 0.5 − 1.5 = −0.63 mm from the entry's
   surface; an honest cutter stays above the lowest surface (−0.5 mm) plus the sheath's deformation at
   the unload's 0.2 N (0.09 mm): −0.41 mm, 0.22 mm above the floor. Any z_c ≥ 0 keeps the dura safe
   (under the highest surface the cutter indents at most 1.5 − z_c mm); a softer sheath narrows the
   honest margin (z_c above 0.59 mm would trip an honest unload over the lowest surface allowed).
   Calibration and registration do not move the floor's reference: h_c and the cutter's later heights
   are measured where the sheath really is, through the same kinematics, so a registration offset
   (≤ 0.3 mm per axis) shifts both alike, and the arm's calibration errors (≤ 0.5 mm, 0.2°) show only
   in their difference over the path: 0.004 mm over 5.9 mm of milling at 0.45 mm and 0.19° (envelope
   seed 1001), against the 0.22 mm honest margin. What does walk an honest cutter below the floor is
   a vertical reading that is not the sheath's contact: the cut's own vertical component (a spiral
   burr's axial pull, up to 0.2 of |F_feed| on the envelope) adds to the reading, and a controller
   that holds the *reading* at 2 N lets the contact fall to 2 − 0.19 · 15 = −0.9 N (envelope seed
   1004, goat at 0.2 mm/s): the sheath leaves the bone and indents the dura 1 mm below h_c, with the
   sensor honest. The floor is then right to stop: under the highest surface and the stiffest dura
   that depth is past the limit. (The same world without the cut's vertical component stays 0.54 mm
   above h_c.) The remedy is the vertical controller's (hold the sheath's contact, not the total),
   not a lower floor.
   What it covers: the vertical axis, against any lie that moves the cutter down (drift, bias, scale);
   not the feed axis. A feed check from the cutting law (feed velocity against the force it implies)
   is not sound here: the bone's k·h·hard spans more than 3× within one profile's ranges (goat: 6–20 mm,
   hard spots 1.6×), so it could not tell a 2× lie from a thin or soft skull. Without the arm's estimate
   a feed-axis lie is bounded only by the feed force limit on the reading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from safety import limits

Z_BIAS = 4.5
"""Standard deviations of the arm's bias admitted (see the module)."""
Z_NOISE = 6.0
"""Standard deviations of a window mean's noise admitted."""
SPREAD_FACTOR = 1.5
"""The arm's estimate is noisier than stated when a window's std exceeds this many times the stated
std: with N = 100 samples the sample std's own relative std is 1/√(2N) = 7 %, so 1.5× is 7 of them."""
MAX_FORCE_RATE_N_S = 50.0
"""The fastest an honest force changes in milling over a window: the feed's first-order cut lag from
0 to 16 N in 0.15 s starts at ~100 N/s, but averaged over the window it is far below 50 N/s; the stall
spring (200 N/mm at 0.2 mm/s) gives 40 N/s. Milling's rate, not a bound on every force (a collision
in insertion steps by hundreds of N within a sample): the cross-check's timing term uses the arm's own
range instead (the module's check 1); the admittance controller's overshoot bound uses this rate."""
MAX_RUN_MIN = 10.0
"""The run length the F/T's stated drift rate is allowed for (the loop's max_duration_s is 600 s)."""
FT_FREE_AIR_N = 0.25
"""In free air right after the tare the tared F/T reads 0: its window mean within its resolution
(0.0625 N: the tare's and the mean's rounding), 6 σ_mean and the stated drift over the window; 0.25 N
leaves room for a finer-noise sensor's quantisation. Beyond it the window does not judge the arm."""
DEFAULT_WINDOW_S = 0.5
"""The cross-check's averaging window: long enough that 0.5 N noise averages to 0.05 N, short enough
that a ±15 N lie shows within a fifth of it."""

STEP_WINDOW_S = 0.1
"""The step check's short window (check 1b): 20 samples at 200 Hz. Its noise term shrinks as 1/√k and
its timing term as 1/k, while a lie's contrast grows as m/k after m samples: the lie is seen after
about k·T_step/x samples, 4 of them (20 ms) for a 15 N lie at 200 Hz."""
STEP_LATENCY_SAMPLES_MIN = 3
"""The fewest samples of F/T latency the step check is made for, whatever the profile states: an F/T's
on-board filter or its serial or Ethernet hop adds up to 3 samples that a datasheet's figure may leave
out (the lab envelope's 0–3, ``cranifsm.campaign.envelope``). An understated latency would trip an
honest run at every fast force change (the cutter running into the hole at the path's end: the feed
falls to zero within a sample); an overstated one only delays the check by a fraction of a sample."""

DURA_ALLOWANCE_MM = -limits.VERTICAL_FORCE_LIMIT_N / limits.MAX_DURA_STIFFNESS_N_PER_MM
"""How far the sheath may indent the stiffest dura before it presses with the vertical limit (1.5 mm)."""


class ArmChannel(StrEnum):
    """The arm estimate's standing: ``waiting`` (not tared yet, or no estimate so far),
    ``qualifying`` (the first window after the tare), ``qualified`` (cross-checked),
    ``disqualified`` (it failed its free-air check: not used for the rest of the run)."""

    WAITING = "waiting"
    QUALIFYING = "qualifying"
    QUALIFIED = "qualified"
    DISQUALIFIED = "disqualified"


@dataclass(frozen=True, slots=True)
class ChannelAccuracy:
    """The two force channels' stated accuracies (per axis, N) and the check's window."""

    sample_period_s: float = 0.005
    ft_noise_n: float = 0.02
    ft_resolution_n: float = 0.0625
    ft_drift_n_per_min: float = 0.03
    ft_latency_s: float = 0.005
    arm_noise_n: float = 0.5
    arm_bias_n: float = 1.0
    window_s: float = DEFAULT_WINDOW_S
    arm_latency_s: float = 0.0
    """The arm estimate's own age (s). With the F/T's ``ft_latency_s`` the two channels' timing
    differs by at most max(ft_latency_s, arm_latency_s): the latency term L uses that."""

    def __post_init__(self) -> None:
        for name in self.__slots__:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and ≥ 0, got {value!r}")
        if not (self.sample_period_s > 0.0 and self.window_s >= self.sample_period_s):
            raise ValueError("sample_period_s must be positive and window_s at least one period")

    @property
    def window_samples(self) -> int:
        return max(1, round(self.window_s / self.sample_period_s))

    @property
    def sample_std_n(self) -> float:
        """One honest difference's noise std: √(σ_arm² + σ_ft² + q²)."""
        q = self.ft_resolution_n / math.sqrt(12.0)
        return math.sqrt(self.arm_noise_n**2 + self.ft_noise_n**2 + q**2)

    @property
    def qualification_n(self) -> float:
        """T_q: the most an honest arm's window mean differs from the truth."""
        return Z_BIAS * self.arm_bias_n + Z_NOISE * self.sample_std_n / math.sqrt(self.window_samples)

    def window_tolerance_n(self, arm_range_n: float) -> float:
        """T (check 1): the most an honest F/T and an honest, qualified arm disagree over a window,
        given the arm's own range ``arm_range_n`` over the window's samples and the n_L before them."""
        return self.tolerances().window_n(arm_range_n)

    @property
    def tolerance_n(self) -> float:
        """T with the arm's range at 0 (a constant true force): the least check 1 ever allows, and
        about what it allows in steady cutting (the arm's noise range adds n_L · 3 N / N = 0.09 N)."""
        return self.window_tolerance_n(0.0)

    @property
    def step_samples(self) -> int:
        """k: the step check's short window, in samples."""
        return max(1, round(STEP_WINDOW_S / self.sample_period_s))

    @property
    def latency_samples(self) -> int:
        """n_L: the channels' timing difference the step check allows, in whole samples."""
        stated = math.ceil(max(self.ft_latency_s, self.arm_latency_s) / self.sample_period_s - 1e-9)
        return max(STEP_LATENCY_SAMPLES_MIN, stated)

    def step_tolerance_n(self, arm_range_n: float) -> float:
        """T_step (check 1b): the most an honest pair's short-window difference departs from its
        baseline, given the arm's own range ``arm_range_n`` over the samples both windows span."""
        return self.tolerances().step_n(arm_range_n)

    def tolerances(self) -> Tolerances:
        """The tolerances' parts that depend on these accuracies alone, computed once (the cross-check
        keeps them for its run instead of deriving them in every tick)."""
        k, n = self.step_samples, self.window_samples
        span = (1.0 / k + 1.0 / n) if n > 0 else 1.0 / k
        return Tolerances(
            qualification_n=self.qualification_n,
            latency_samples=self.latency_samples,
            window_samples=n,
            noise_swing_n=2.0 * Z_NOISE * self.arm_noise_n,
            window_drift_n=self.ft_drift_n_per_min * MAX_RUN_MIN,
            step_noise_n=Z_NOISE * self.sample_std_n * math.sqrt(span),
            step_span=span,
            step_drift_n=self.ft_drift_n_per_min * (k + n) * self.sample_period_s / 60.0,
        )


@dataclass(frozen=True, slots=True)
class Tolerances:
    """The cross-check's tolerances T (``window_n``) and T_step (``step_n``) as functions of the arm's
    range, their constant parts precomputed (``ChannelAccuracy.tolerances``; the module's formulas).

    Both grow with the range and never fall below their value at range 0 (``least_window_n``,
    ``least_step_n``): every operation in them is a sum or a product with a positive factor, and
    rounding to the nearest float is monotone, so for any range ≥ 0 the computed T(range) ≥ T(0) bit
    for bit. A difference within T(0) is therefore within T(range) too, and the range need not be
    looked at (the checks' shortcut: the same decision, exactly)."""

    qualification_n: float
    """T_q."""
    latency_samples: int
    """n_L."""
    window_samples: int
    """N."""
    noise_swing_n: float
    """2 · Z_NOISE · σ_arm: the arm's noise at either end of its range."""
    window_drift_n: float
    """D: the F/T's stated drift over a run."""
    step_noise_n: float
    """Z_NOISE · σ · √(1/k + 1/N)."""
    step_span: float
    """1/k + 1/N."""
    step_drift_n: float
    """D_w: the F/T's stated drift over the k + N samples."""

    def window_n(self, arm_range_n: float) -> float:
        """T = T_q + n_L · (R_arm + 2 · Z_NOISE · σ_arm) / N + D."""
        timing_n = self.latency_samples * (arm_range_n + self.noise_swing_n) / self.window_samples
        return self.qualification_n + timing_n + self.window_drift_n

    def step_n(self, arm_range_n: float) -> float:
        """T_step = noise + n_L · (R_arm + 2 · Z_NOISE · σ_arm) · (1/k + 1/N) + D_w."""
        swing_n = arm_range_n + self.noise_swing_n
        return self.step_noise_n + self.latency_samples * swing_n * self.step_span + self.step_drift_n

    @property
    def least_window_n(self) -> float:
        return self.window_n(0.0)

    @property
    def least_step_n(self) -> float:
        return self.step_n(0.0)


@dataclass(frozen=True, slots=True)
class Disagreement:
    """The F/T sensor and the arm disagree on ``axis`` ("feed" or "vertical") by ``mean_n`` over the
    last ``window_s``, beyond ``tolerance_n``: against zero (check 1), or a change of the difference
    against its baseline (``step``: check 1b)."""

    axis: str
    mean_n: float
    tolerance_n: float
    window_s: float = DEFAULT_WINDOW_S
    step: bool = False


def dura_floor_mm(contact_height_mm: float, surface_rise_mm: float) -> float:
    """The lowest cutter height at which the sheath cannot press the dura beyond the vertical limit
    (check 2 of the module): the engagement contact height + the surface's rise − DURA_ALLOWANCE_MM."""
    return contact_height_mm + surface_rise_mm - DURA_ALLOWANCE_MM
