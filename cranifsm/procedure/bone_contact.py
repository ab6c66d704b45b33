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

- *absolute*, always: ``SHEATH_FRICTION_MAX``·max(F_vertical, 0) + ``CONTACT_NOISE_Z``·σ + Δ/2: the
  most the sliding sheath can drag, plus the noise, plus the half step a quantised reading may round up;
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

σ is the larger of the sensor's noise measured over the tare at rest (``ForceTare.noise_fz_n``, the
same sensor's noise, quantisation included) and the feed force's noise over the baseline window (the
feed axis's own noise and the drag's ripple), taken from successive differences so that a force still
building (a cutter that met bone at once) does not read as noise and lift the threshold above it.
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
contact of 1.99 N.)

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


class BoneContact:
    """Contact test of the approach (module docstring). ``reset`` at the approach's start, then
    ``update`` with every new sample; ``contact`` latches True at the first sample over the threshold."""

    __slots__ = (
        "_count",
        "_first_n",
        "_last_n",
        "_noise_n",
        "_resolution_n",
        "_started_s",
        "_sum_feed",
        "_sum_sq_diff",
        "_sum_vertical",
        "_tracked_s",
        "_vertical_mean_n",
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
        self._sum_vertical = 0.0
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

    def update(self, t_s: float, feed_magnitude_n: float, vertical_n: float) -> bool:
        """Judge one new sample: the feed force's magnitude (N, positive while the bone resists) and the
        vertical force (N) measured with it. Returns ``contact``. Non-finite samples are ignored."""
        if self.contact:
            return True
        if not (math.isfinite(feed_magnitude_n) and math.isfinite(vertical_n)):
            return False
        elapsed_s = t_s - self._started_s
        pressed_n = max(vertical_n, 0.0)
        sigma_n = max(self._noise_n, self._window_std_n())
        step_n = self._resolution_n
        threshold_n = SHEATH_FRICTION_MAX * pressed_n + CONTACT_NOISE_Z * sigma_n + 0.5 * step_n
        window_end_s = BASELINE_DELAY_S + BASELINE_WINDOW_S
        if self._count and elapsed_s >= window_end_s:
            if self.baseline_n is None:
                self.baseline_n = self._sum_feed / self._count
                self._vertical_mean_n = self._sum_vertical / self._count
                self._tracked_s = t_s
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
            self.rising = (
                feed_magnitude_n > threshold_n - (CONTACT_NOISE_Z - RELEASE_NOISE_Z) * sigma_n - step_n
            )
        if feed_magnitude_n > threshold_n:
            self.contact = True
            return True
        if self.baseline_n is not None:
            # No contact in this sample: the drag (and the contact it rides on) follow it slowly.
            gain = min(max(t_s - self._tracked_s, 0.0) / BASELINE_TRACK_S, 1.0)
            self._tracked_s = t_s
            self.baseline_n += gain * (feed_magnitude_n - self.baseline_n)
            self._vertical_mean_n += gain * (pressed_n - self._vertical_mean_n)
        elif BASELINE_DELAY_S <= elapsed_s < window_end_s:
            if self._count:
                diff = feed_magnitude_n - self._last_n
                self._sum_sq_diff += diff * diff
            else:
                self._first_n = feed_magnitude_n
            self._count += 1
            self._last_n = feed_magnitude_n
            self._sum_feed += feed_magnitude_n
            self._sum_vertical += pressed_n
        return False
