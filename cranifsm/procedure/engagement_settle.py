"""Engagement's settle test: has the sheath's vertical force come to rest at its set-point?

**What it protects.** The feed starts when the settle test passes: the sheath must then press the
skull's lower surface with its set-point force (not still rising toward it, not oscillating around
it). That is a statement about the force's *mean* over a short time, not about every sample: a raw
sample carries the sensor's noise, and a sensor noisier than the nominal one (0.05 N against 0.02 N)
left the band of ±5 % of 2 N (±0.1 N) often enough that engagement never settled (issue 15).

**The filtered force.** The test judges a first-order low-pass of the new samples,
y ← y + α·(F − y) with α = 1 − e^(−Δt/τ_f) for the time Δt since the previous sample (exact for a
signal held between samples); it starts at the first settling sample.
τ_f = ``SETTLE_FILTER_TIME_CONSTANT_S`` = 0.05 s: its corner, 20 rad/s, is above the vertical loop's
crossover (3–7.5 rad/s at the default fuzzy-PID gains, up to ~15 rad/s at the shipped profiles'), so a
loop that still rings shows in y at ≥ 80 % of its size and cannot pass for settled; the settle hold
(``engagement.settle_s``, 0.5 s by default) is 10 τ_f, so y has forgotten its start long before the
hold ends.

**The band.** White sample noise σ leaves the filter with std σ_y = σ·√(α/(2 − α)) (0.22 σ at
200 Hz). The band is the profile's (``engagement.settle_band_pct`` of the set-point), widened to
``SETTLE_NOISE_Z`` σ_y when the sensor is so noisy that its filtered noise alone could leave the
profile's band: σ is the vertical noise measured over the tare at rest (``ForceTare.noise_fz_n``:
this sensor's noise in this run, quantisation included, rather than a datasheet's). Z = 4: the
filtered noise leaves ±4 σ_y with probability 6·10⁻⁵ per independent value, and a 0.5 s hold holds
about 5 of them (0.5 s / 2τ_f), so noise alone breaks a settled hold about once in 3,000 holds.
Values: nominal 0.02 N and 1/16 N quantisation (σ ≈ 0.027 N): 4 σ_y = 0.024 N, the profile's 0.1 N
stands; 0.05 N: 0.048 N, still 0.1 N; the band widens only beyond σ ≈ 0.11 N (4 σ_y = 0.1 N). A
widened band is never wider than the noise requires, so the mean force at the feed's start is within
the profile's band of its set-point or within 4 σ_y of it.

**A live sensor.** A vertical force that has not changed by a single bit over the whole hold is as
consistent with a frozen sensor as with a settled one, and the feed must not start on a frozen reading
(the frozen feed channel would hide the cut's force). So a hold counts only while the raw force has
changed within the last ``engagement.settle_s``; a frozen sensor never settles and the monitor's frozen
check (``safety.frozen``) catches it in engagement. A live sensor quiet enough to repeat for a whole
hold (0.01 N on a 1/16 N grid near a bin's centre repeats with probability 0.996 per sample) only
settles a little later, at its next change. A change is one of more than ``LIVE_CHANGE_N``, not a
bit: the reading the test sees is the sample less the tare and the tool's weight in the sensor's
current orientation, and a frozen sample read through that arithmetic still wobbles by float rounding
(1.9421875000000002 and …06 N, the fault matrix's ``sensor_freeze`` in engagement, where the wobble
kept a frozen sensor "live" and milling began 0.57 s after the freeze, on its reading) and by the
weight's turn with the tool (4.9 N times the orientation's micro-radians). 1e-4 N is 100 times below the
quietest envelope sensor's noise (0.01 N) and 600 times below a 1/16 N step, by which a quantised live
sensor changes, and above the weight's turn for tool rotations up to 20 µrad.
"""

from __future__ import annotations

import math

SETTLE_FILTER_TIME_CONSTANT_S = 0.05
"""τ_f of the settle test's low-pass (see the module)."""

LIVE_CHANGE_N = 1e-4
"""A raw reading that moves by more than this has changed: the sensor is live (see the module)."""
SETTLE_NOISE_Z = 4.0
"""The settle band is at least this many standard deviations of the filtered noise (see the module)."""


def filtered_noise_factor(alpha: float) -> float:
    """σ_y / σ for a first-order low-pass of gain ``alpha`` per sample on white noise: √(α/(2 − α))."""
    return math.sqrt(alpha / (2.0 - alpha))


class SettleFilter:
    """The low-pass of the vertical force that engagement's settle test judges (see the module)."""

    __slots__ = ("_alpha", "_changed_s", "_last_n", "_t_s", "time_constant_s", "value_n")

    def __init__(self, time_constant_s: float = SETTLE_FILTER_TIME_CONSTANT_S) -> None:
        if not (math.isfinite(time_constant_s) and time_constant_s > 0.0):
            raise ValueError(f"time_constant_s must be positive and finite, got {time_constant_s!r}")
        self.time_constant_s = time_constant_s
        self.value_n: float | None = None
        self._t_s: float | None = None
        self._alpha = 1.0
        self._last_n = math.nan
        self._changed_s = -math.inf

    def reset(self) -> None:
        self.value_n = None
        self._t_s = None
        self._alpha = 1.0
        self._last_n = math.nan
        self._changed_s = -math.inf

    def unchanged_s(self, t_s: float) -> float:
        """How long the raw force has repeated bit for bit, at ``t_s`` (inf before the first sample)."""
        return t_s - self._changed_s

    def update(self, t_s: float, force_n: float) -> float:
        """Take one new sample (at loop time ``t_s``); returns the filtered force."""
        # The first sample (against NaN) counts as a change: one hold's worth of trust.
        if not abs(force_n - self._last_n) <= LIVE_CHANGE_N:
            self._changed_s = t_s
            self._last_n = force_n
        if self.value_n is None or self._t_s is None or not math.isfinite(self.value_n):
            self.value_n, self._t_s = force_n, t_s
            return force_n
        dt = t_s - self._t_s
        self._t_s = t_s
        if dt > 0.0:
            self._alpha = 1.0 - math.exp(-dt / self.time_constant_s)
            self.value_n += self._alpha * (force_n - self.value_n)
        return self.value_n

    def band_n(self, profile_band_n: float, noise_n: float) -> float:
        """The settle band: the profile's, or ``SETTLE_NOISE_Z`` filtered-noise std if that is wider."""
        return max(profile_band_n, SETTLE_NOISE_Z * noise_n * filtered_noise_factor(self._alpha))
