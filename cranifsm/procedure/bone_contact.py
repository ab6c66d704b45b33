"""The approach's contact test: has the cutter met bone? (``cranifsm.procedure.phases.milling``)

**What it protects.** Milling's feed ramp and the MFAC's integral must start when the burr starts
cutting, not when the phase starts (``cranifsm.control.feed_physics``: the approach). Too early (air
read as bone) and the ramp winds up in air again; too late and the force builds at the approach
speed without control, which the approach speed is sized to survive (its bound takes the contact
force F_c up to ``feed_physics.CONTACT_FRACTION_MAX`` of |F_d|).

**What the force shows before contact.** Not zero: the engaged sheath slides on the skull's lower
surface and drags against the feed, μ·|F_vertical| (μ of metal on wet bone 0.1–0.4, the lab
envelope's range; up to 0.8 N at the 2 N vertical set-point), on top of the sensor's noise σ. The
cutting force then adds k·h·hard·v_a^a through the cut's lag.

**The test.** A new sample shows contact when its feed magnitude exceeds the threshold:

- *absolute*, always: ``SHEATH_FRICTION_MAX``·(max(F_vertical, 0) + Δ/2 + d) + d + ``CONTACT_NOISE_Z``·σ
  + Δ/2: the most the sliding sheath can drag, plus the noise, plus the half step a quantised reading
  may round up, with d the most the bias can have drifted since the tare (below, *The absolute test and
  the sensor's bias*);
- *relative to the sliding drag measured*, once the baseline window is over: the sliding drag b
  (first the mean feed magnitude over ``BASELINE_WINDOW_S`` of sliding, which starts
  ``BASELINE_DELAY_S`` into the approach, when the feed has passed the drag's 0.01 mm/s saturation;
  from then on *tracked*, below), plus what a higher vertical force adds to the drag
  (``SHEATH_FRICTION_MAX``·(F_vertical − its tracked mean), if higher), plus Z·σ, plus one
  resolution step Δ. The lower of the two counts: on a low-friction sheath the relative test sees a
  small cut (a 4 mm dog skull at the approach speed gives 0.9 N) that the absolute test would miss.

**The sensor's resolution Δ** (the hardware profile's stated ``ft_resolution_n``, 1/16 N on the
simulated sensor). A reading is the force rounded to a multiple of Δ, so a force x reads within x ± Δ/2,
and a flat drag whose noise σ is below Δ reads one level most of the time and the next one up now and
then. The baseline, the mean of such readings, is within Δ/2 of x, a single reading up to
x + n + Δ/2: a reading can exceed the baseline by the noise n plus a whole step Δ with no cut at all.
Without Δ a quiet sensor's step read as contact (measured: envelope goat seed 1092, σ 0.0155 N: a
0.0625 N step over 5σ = 0.05 N, the ramp then ran in air and met the face at the 0.5 mm/s cap, 204 %
of |F_d|; dog seed 1021 163 %).

**Tracking the drag.** The approach may slide for seconds before the face (1 mm at 0.018 mm/s is 55 s),
and the reading moves meanwhile without any cut: the sensor's bias drifts (up to 0.2 N/min in the lab
envelope, a step of Δ in 20 s) and the drag follows the contact the vertical loop holds. So after the
window the baseline b and the vertical force's mean follow every sample that shows no contact with a
first-order filter of ``BASELINE_TRACK_S``. It lags a drift of rate r by r·T (0.0033 N at 0.2 N/min),
and absorbs of a cut's rise only the fraction t/T of what rose in the t it takes to cross the threshold
(the cut at the approach speed crosses Z·σ + Δ within a few of its 0.15 s lags: t/T ≤ 0.1). Without it a
drift of one step over an 11 s approach read as contact (measured: envelope goat seed 1038, 184 %).

**The absolute test and the sensor's bias.** The sheath's bound holds for the true forces; the test
reads them through a sensor whose bias has drifted since the tare (``DriftObserver.clamp_n``: at most
0.2 N/min × the time since the tare, 0.13 N after the 38 s of a long insertion and engagement) and
whose vertical reading is within Δ/2 of its force. Without them a drag read past the bound counted:
envelope dog 0.1 mm/s seed 1192 (with the calibration-sized insertion) slid 14.5 s on a 0.78 N drag that
the drift read 0.81–0.88 N, over 0.4 × 1.92 N; one reading a level up (0.939 N) while the vertical
reading was a step down cleared 0.4 × 1.9234 + 5σ + Δ/2 = 0.933 N: contact 9 s before the cut, k̂
identified on air (true vertical / feed RMSE 11.4 / 21.2 %, 1.43 / 1.45 % without the false contact).
The drift adds to the threshold only what the bias can have moved (0.05 N 15 s after the tare); a cut
in the window still counts by the relative test once the window is over.

**The noise over the slide.** σ at the tare and over the 10-sample window can read 0 on a quiet sensor:
a force whose noise is well under the step Δ reads one level flat. Envelope goat 0.1 mm/s seed 1048:
σ 0 from both, so the relative threshold was b + Δ; the drag read 0.4406 N and, one sample in 35, the
level below, so b, their mean, sat 0.0014 N under the level, and the first reading one level up
(0.5031 N, a 3σ excursion of a sensor whose true noise was near 0.013 N) cleared it by that much:
contact 2.9 s before the cut, k̂ on air (true feed RMSE 4.02 %, the worst of the 400-run envelope).
The slide shows the noise the tare hid: the readings below the tracked drag. So σ also takes the slide's
noise, √(2·mean(min(r, 0)²)) over the residuals r = reading − b of the samples that show no contact
(the mean over the samples so far, seeded with the window's σ² for its samples, then over
``NOISE_TRACK_S``): the noise is symmetric about the drag and a cut only adds, so the downward half
carries half the variance and a slow rise never reads as noise. Seed 1048 then reads σ 0.014 N
(threshold b + 0.13 N), rejects the level-up reading and counts the cut 4.66 s into the approach, at
its second sample (0.44 → 0.57 → 0.69 N). The downward residual also covers what the tare cannot see:
the drag's slow ripple and the vertical loop's motion, which pull the reading under b as often as over.
A σ floor of Δ/√12 (0.018 N, tried) put the threshold at b + 0.153 N, over two steps, for every quiet
sensor, so a slow two-step rise did not count; the slide's σ stays at the tare's where the readings
seldom fall below the drag (a quiet sensor whose drag reads the level below once in 100 samples:
√(2/100)·Δ = 0.0088 N), and two levels up still count. A persistence rule (the exceedance confirmed
by a second sample) was not taken: a cut found at its first sample over the threshold is the contract
the measured cases below encode (the absolute test's cut at once; the 0.7 N cut over a 0.2 N drag),
and the slide's σ removes the single-sample false contacts measured.

σ is the largest of the slide's noise (above), the sensor's noise measured over the tare at rest
(``ForceTare.noise_fz_n``, the same sensor's noise, quantisation included) and the feed force's noise
over the baseline window (the feed axis's own noise and the drag's ripple), taken from successive
differences so that a force still building (a cutter that met bone at once) does not read as noise
and lift the threshold above it.
Z = 5: a single Gaussian sample exceeds 5σ with probability 3·10⁻⁷, so the longest approach (1 mm
at 0.018 mm/s, 11,000 samples) reads noise as contact about once in 300 runs, and then only starts
the ramp early, as the start did before the approach. If the cutter meets bone during the baseline
window (no gap), the absolute test catches a force above the drag's bound, and the relative one the
rest of the cut's build-up after the window.

**The onset: the vertical axis held before the contact is certain.** The cut pushes on the cutter's
axis as it builds (``control.contact``: k·|F_feed|, k up to 0.3), and until the contact is declared
the vertical loop holds the raw reading, so it reads that component as contact and moves the sheath
off the bone by it: the ~0.1 s the cut takes to cross the threshold at the approach speed was enough
for a 0.14 N (7 %) drop of the true contact (envelope dog 0.2 mm/s seed 1230: the loop drove down at
up to 0.37 mm/s while |F_feed| rose 0.3 → 1.3 N). The contact estimate's identification then starts
from that lower contact and its intercept reads the drop as drag (D̂ 0.74 N against a drag of
0.25 N), so the loop held the contact 0.14 N low for the rest of the run (true vertical RMSE 7.5 %).
So ``rising`` says a cut may be building unseen: until the baseline window is over (the absolute test
allows the whole drag's bound, 0.8 N, so a cutter that met bone at once builds ~1 N before it counts;
the axis was just settled by engagement and stays still for 0.11 s), and afterwards from the first
sample that exceeds the *onset* level, the threshold less (``CONTACT_NOISE_Z`` − ``ONSET_NOISE_Z``)·σ,
until a sample falls back to the drag's own level, the threshold less (``CONTACT_NOISE_Z`` −
``RELEASE_NOISE_Z``)·σ and one resolution step (the baseline + 1σ on the relative test). The approach
holds the vertical axis while it is True (``procedure.phases.milling``). A sample of noise exceeds 3σ
with probability 1.3·10⁻³, and the next one is back under 1σ with probability 0.84: a few holds of a
sample or two (5–10 ms) over a long approach, nothing the vertical loop feels. A cut keeps rising and
holds the axis until its contact is declared: its samples dip under the onset level by noise and a
resolution step now and then, never back to the drag. (With the onset level alone as the release, a
cut that read one quantisation step flat for two samples let the loop act on a reading carrying the
cut's push, k·|F_feed| = 0.13 N: envelope dog 0.1 mm/s seed 1039 drove down at 0.47 mm/s and held the
contact 0.06 N low, and the loop's held readings, the contact estimate's F_0, read 2.095 N against a
contact of 1.99 N.) The drag's level is the baseline less what a cut that began in the baseline window
lifted it by: the window's least-squares line from its first sample to its mean, if it rises. Such a cut
makes the mean a level between the drag and the cut, which a sample of the building cut falls under now
and then. On a flat drag the lift is its noise alone, within about σ/2 over the window's 10 samples, and
costs at most a sample or two more of a held axis after a sample of noise over the onset. (Released at
the mean + 1σ, seed 1039 again: its cut rose 0.63 → 0.94 N across the window, a sample under the 0.85 N
mean + 1σ let the axis go, and the cut then levelled off near 1 N, between that level and the onset's,
so the axis stayed free for 80 ms and the loop drove down on the cut's push: the contact held 0.13 N
low, true vertical RMSE 6.90 %; held, 3.52 %.) The level still follows the tracked drag, and so a
drifting bias, since the window's lift is a constant.

**The drag handed on** (``drag_n``). The baseline is a drag only while it is one: a flat slide below
what the sheath can drag. A baseline that reaches ``SHEATH_FRICTION_MAX`` times the vertical force is
a cut that began in the window (μ of metal on wet bone tops at 0.4, so the drag alone never gets
there): envelope dog 0.1 mm/s seeds 1039, 1013, 1046 and 1062 measured 0.84–0.86 N against drags of
0.32–0.47 N, which, clamped to the bound, held the contact 0.06–0.08 N low (true vertical RMSE
4.6–7.2 %). Such a baseline hands on no drag (0), and the contact estimate takes it from its
identification's intercept (``control.contact``).

Pure logic with time passed in.
"""

from __future__ import annotations

import math

SHEATH_FRICTION_MAX = 0.4
"""μ of the sheath's metal on wet bone or dura, at most (0.1–0.4; the lab envelope's range)."""

CONTACT_NOISE_Z = 5.0
"""The threshold's noise allowance, in standard deviations of a single sample (module docstring)."""

BASELINE_DELAY_S = 0.06
"""The baseline window starts this long into the approach: the feed has passed the drag's 0.01 mm/s
saturation (at the slowest approach, 0.018 mm/s, 55 % of it: 10 ms of command pipeline and 0.8 of the
slowest arm's 0.05 s lag) and the sensor's latency (≤ 15 ms) has passed it on; module docstring."""

BASELINE_WINDOW_S = 0.05
"""The sliding drag's baseline is the mean over this long (10 samples at 200 Hz): short and early, so
that a cut which started at once (no gap) has built little of its force into it."""

ONSET_NOISE_Z = 3.0
"""The onset level's noise allowance (σ), below the contact's ``CONTACT_NOISE_Z`` (module docstring,
*The onset*)."""

RELEASE_NOISE_Z = 1.0
"""The release level's noise allowance (σ, and one resolution step): a held axis is let go once a
sample is back at the drag (module docstring, *The onset*)."""

BASELINE_TRACK_S = 1.0
"""After the window the baseline follows the samples that show no contact with this time constant
(module docstring, *Tracking the drag*): it lags a 0.2 N/min drift by 0.0033 N, a twentieth of the
1/16 N step, and moves by under a tenth of what a cut builds while it crosses the threshold."""


NOISE_TRACK_S = 10.0
"""The slide's noise is the mean of its downward residuals over the samples so far, then over this long
(module docstring, *The noise over the slide*): long enough to keep the rare level a quiet, quantised
sensor reads below the drag (envelope goat seed 1048: 10 in 350 samples), short beside a 55 s slide."""


class BoneContact:
    """Contact test of the approach (module docstring). ``reset`` at the approach's start, then
    ``update`` with every new sample; ``contact`` latches True at the first sample over the threshold."""

    __slots__ = (
        "_count",
        "_first_n",
        "_last_n",
        "_lift_n",
        "_noise_n",
        "_residual_count",
        "_residual_sq_n2",
        "_resolution_n",
        "_started_s",
        "_sum_feed",
        "_sum_sq_diff",
        "_sum_t",
        "_sum_tf",
        "_sum_tt",
        "_sum_vertical",
        "_tracked_s",
        "_vertical_mean_n",
        "_window_start_s",
        "baseline_n",
        "contact",
        "rising",
        "threshold_n",
    )

    def __init__(self) -> None:
        self.reset(0.0, 0.0)

    def reset(self, t_s: float, noise_n: float, resolution_n: float = 0.0) -> None:
        """A new approach at ``t_s`` on a sensor whose noise at rest is ``noise_n`` (N) and whose readings
        are quantised to ``resolution_n`` (N, the stated resolution; 0: not quantised)."""
        self._started_s = t_s
        self._noise_n = max(float(noise_n), 0.0) if math.isfinite(noise_n) else 0.0
        self._resolution_n = max(float(resolution_n), 0.0) if math.isfinite(resolution_n) else 0.0
        self._tracked_s = math.nan
        self._vertical_mean_n = 0.0
        self._count = 0
        self._sum_feed = 0.0
        self._sum_sq_diff = 0.0
        self._last_n = math.nan
        self._first_n = math.nan
        self._lift_n = 0.0
        self._window_start_s = 0.0
        self._sum_t = 0.0
        self._sum_tt = 0.0
        self._sum_tf = 0.0
        self._sum_vertical = 0.0
        self._residual_count = 0
        self._residual_sq_n2 = 0.0
        self.baseline_n: float | None = None
        """The sliding drag (N) once the baseline window is over: the window's mean, then tracked."""
        self.threshold_n = math.inf
        """The threshold the last sample was judged against (N)."""
        self.contact = False
        self.rising = True
        """Whether a cut may be building (module docstring, *The onset*): from a sample over the onset
        level until one is back at the drag; the approach holds the vertical axis for it."""

    @property
    def drag_n(self) -> float:
        """The sheath's sliding drag (N) for the contact estimate (``control.contact``): the baseline b,
        at most what the sliding sheath can drag, ``SHEATH_FRICTION_MAX`` times the window's mean
        vertical force (a baseline lifted by a cut that started in the window would otherwise read as
        drag and put the estimate above the contact, toward the dura); 0 without a baseline (the
        estimate is then low by k·D: the contact above its set-point, toward the bone), and 0 when the
        feed rose across the window by more than ``ONSET_NOISE_Z``·σ·√2 + Δ (the difference of two
        samples of noise σ, and one resolution step, which a flat drag on a quiet sensor reads now and
        then: 3σ·√2 alone is 0.05 N at σ 0.012 N, under the 1/16 N step): a sliding drag is flat once
        past its saturation, so a rising baseline is a cut that began in it (seen: 0.7 → 1.0 N over
        the window, D̂ 0.81 N against a drag near 0.5 N; and with 5σ·√2, envelope dog seed 1111:
        0.74 → 1.18 N, under its 0.53 N, D̂ 0.81 N against 0.33 N). When it fails, the estimate
        then takes the drag from its identification's intercept (``control.contact``), as good once
        the approach holds the axis (module docstring, *The onset*). And 0 when the baseline reaches
        that bound: no drag gets there, a cut in the window does (module docstring, *The drag handed
        on*)."""
        if self.baseline_n is None or not self._count:
            return 0.0
        sigma_n = max(self._noise_n, self._window_std_n())
        if self._last_n - self._first_n > ONSET_NOISE_Z * sigma_n * math.sqrt(2.0) + self._resolution_n:
            return 0.0
        bound_n = SHEATH_FRICTION_MAX * self._vertical_mean_n
        if self.baseline_n >= bound_n:
            return 0.0
        return max(self.baseline_n, 0.0)

    def _window_std_n(self) -> float:
        """σ from the window's successive differences, √(Σ(Δ)²/(2(n−1))): the noise without the trend
        of a force still building (a cutter that met bone at once)."""
        n = self._count
        if n < 2:
            return 0.0
        return math.sqrt(self._sum_sq_diff / (2.0 * (n - 1)))

    def _window_lift_n(self) -> float:
        """How far the window's least-squares line rises from its first sample to its mean (N, ≥ 0): what a
        cut that began in the window lifted the baseline by (module docstring, *The onset*); about 0 on a
        flat drag, within half a σ of its noise over the window's 10 samples."""
        n = self._count
        spread_s2 = self._sum_tt - self._sum_t * self._sum_t / n if n > 1 else 0.0
        if not spread_s2 > 0.0:
            return 0.0
        slope_n_per_s = (self._sum_tf - self._sum_t * self._sum_feed / n) / spread_s2
        return max(slope_n_per_s * self._sum_t / n, 0.0)

    @property
    def sigma_n(self) -> float:
        """The noise σ (N) the threshold allows for: the largest of the tare's, the baseline window's and
        the slide's (module docstring, *The noise over the slide*)."""
        return max(self._noise_n, self._window_std_n(), math.sqrt(self._residual_sq_n2))

    def update(
        self, t_s: float, feed_magnitude_n: float, vertical_n: float, drift_allowance_n: float = 0.0
    ) -> bool:
        """Judge one new sample: the feed force's magnitude (N, positive while the bone resists) and the
        vertical force (N) measured with it; ``drift_allowance_n``: the most the sensor's bias can have
        drifted since the tare (N, ``DriftObserver.clamp_n``; the absolute test allows it on both axes).
        Returns ``contact``. Non-finite samples are ignored."""
        if self.contact:
            return True
        if not (math.isfinite(feed_magnitude_n) and math.isfinite(vertical_n)):
            return False
        elapsed_s = t_s - self._started_s
        pressed_n = max(vertical_n, 0.0)
        sigma_n = self.sigma_n
        step_n = self._resolution_n
        drift_n = max(drift_allowance_n, 0.0) if math.isfinite(drift_allowance_n) else 0.0
        # The absolute bound on the true forces, read through the sensor (module docstring, *The
        # absolute test and the sensor's bias*): the vertical reading within Δ/2 and the drift of the
        # true pressing force, the feed reading within the drift, the noise and Δ/2 of it.
        threshold_n = (
            SHEATH_FRICTION_MAX * (pressed_n + 0.5 * step_n + drift_n)
            + drift_n
            + CONTACT_NOISE_Z * sigma_n
            + 0.5 * step_n
        )
        window_end_s = BASELINE_DELAY_S + BASELINE_WINDOW_S
        if self._count and elapsed_s >= window_end_s:
            if self.baseline_n is None:
                self.baseline_n = self._sum_feed / self._count
                self._vertical_mean_n = self._sum_vertical / self._count
                self._lift_n = self._window_lift_n()
                self._tracked_s = t_s
                # The slide's noise starts from the window's, weighted by its samples.
                self._residual_count = self._count
                self._residual_sq_n2 = self._window_std_n() ** 2
            relative_n = (
                self.baseline_n
                + SHEATH_FRICTION_MAX * max(0.0, pressed_n - self._vertical_mean_n)
                + CONTACT_NOISE_Z * sigma_n
                + step_n
            )
            threshold_n = min(threshold_n, relative_n)
        self.threshold_n = threshold_n
        onset_n = threshold_n - (CONTACT_NOISE_Z - ONSET_NOISE_Z) * sigma_n
        if self.baseline_n is None or feed_magnitude_n > onset_n:
            self.rising = True
        elif self.rising:
            # Released only once the force is back at the drag: a building cut stays above it
            # (module docstring, *The onset*), a sample of noise falls back within a few samples.
            # ... less what a cut that began in the baseline window lifted the baseline by (its line's
            # rise to its mean): the drag is under the window's start, not its mean.
            release_n = threshold_n - (CONTACT_NOISE_Z - RELEASE_NOISE_Z) * sigma_n - step_n
            self.rising = feed_magnitude_n > release_n - self._lift_n
        if feed_magnitude_n > threshold_n:
            self.contact = True
            return True
        if self.baseline_n is not None:
            # No contact in this sample: the drag (and the contact it rides on) follow it slowly.
            gain = min(max(t_s - self._tracked_s, 0.0) / BASELINE_TRACK_S, 1.0)
            self._tracked_s = t_s
            # The slide's noise from the residuals below the drag only: the noise is symmetric about
            # the drag, a cut only adds, so a slow rise never reads as noise (module docstring).
            below_n = min(feed_magnitude_n - self.baseline_n, 0.0)
            self._residual_count += 1
            weight = max(1.0 / self._residual_count, min(gain * BASELINE_TRACK_S / NOISE_TRACK_S, 1.0))
            self._residual_sq_n2 += weight * (2.0 * below_n * below_n - self._residual_sq_n2)
            self.baseline_n += gain * (feed_magnitude_n - self.baseline_n)
            self._vertical_mean_n += gain * (pressed_n - self._vertical_mean_n)
        elif BASELINE_DELAY_S <= elapsed_s < window_end_s:
            if self._count:
                diff = feed_magnitude_n - self._last_n
                self._sum_sq_diff += diff * diff
            else:
                self._first_n = feed_magnitude_n
                self._window_start_s = elapsed_s
            since_s = elapsed_s - self._window_start_s
            self._sum_t += since_s
            self._sum_tt += since_s * since_s
            self._sum_tf += since_s * feed_magnitude_n
            self._count += 1
            self._last_n = feed_magnitude_n
            self._sum_feed += feed_magnitude_n
            self._sum_vertical += pressed_n
        return False
