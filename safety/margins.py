"""Margins for the stopping distance: trip on the force the cutter will reach once it has stopped, not
only on the force the newest sample shows (issue 17, point 3).

Pure logic: the tared forces of each new sample and their times in, the predicted forces out; no I/O,
no clock reads. The monitor (``safety.monitor``) trips its force limits on the prediction as well.

Why the sample is not enough. A trip acts in the tick whose sample shows it, but the sample is the
sensor's latency L old, the hold is written up to a loop period T after that, and the arm then coasts:
its velocity decays through its lag τ_a (v(t) = v₀·e^(−t/τ_a)). The force goes on rising all that while.

Feed axis. The cut is a first-order lag toward its steady force: τ_c·Ḟ = F* − F with
|F*| = k·h·hard·v^a (``drivers.sim.physics``; any law whose force grows as a power a of the feed
velocity and relaxes through a lag). Once the hold is written |F*| decays as |F*₀|·e^(−a·t/τ_a), so with
|F| ≥ |F₀| over the rise, |F*| − |F| ≤ (|F*₀| − |F₀|)·e^(−a·t/τ_a) and the rise after the hold is at most
∫ (|F*| − |F|)/τ_c dt = |Ḟ₀|·τ_a/a. Before it, over L + T, it rises at most |Ḟ₀| (the controller can only
slow the feed, which lowers F*). So from a sample with force F₀ and rate Ḟ₀ the force peaks at most at

    F_peak ≤ F₀ + Ḟ₀·(L + T + τ_a/a)                                          (1)

and a check that waits for the next sample to act is one sensor period T_s later still. The monitor
trips when the prediction P = F₀ + Ḟ₀·H over the horizon

    H_feed = L + T + τ_a / MIN_VELOCITY_EXPONENT + T_s                       (2)

reaches the limit. Defaults (200 Hz, L = 5 ms, τ_a = 20 ms, a ≥ MIN_VELOCITY_EXPONENT = 0.8):
H_feed = 5 + 5 + 25 + 5 = 40 ms.

Vertical axis. The dura is a spring, F = k_d·z, so the force's rate is k_d·v_z and the arm's coast adds
v_z·τ_a of indentation: the same bound with a = 1, H_vertical = L + T + τ_a + T_s = 35 ms. The rate
toward the limit is at most ``MAX_VERTICAL_RATE_N_S`` (10 N/s) while the arm moves it, so the vertical
margin is at most 0.35 N.

The rate Ḟ₀ is the backward difference over ``DERIVATIVE_WINDOW_S`` (at least one sample): for a force
approaching its target through the lag (a concave rise) it over-estimates the present rate, which is
conservative; for an abrupt onset (a hard spot's edge) it sees the full rate one window after the onset.
Its noise is √2·σ/W: with the default sensor (0.02 N noise, 1/16 N resolution: σ = 0.027 N) and
W = 5 ms, 7.6 N/s, 0.30 N over H_feed; six of them, 1.8 N, are far inside the margin between a feed
set-point (≤ 15 N) and its 30 N limit, and the 2 N vertical set-point's 8 N margin to −6 N.

The window no loop can stay within. An onset (a hard spot's edge) that sets the cut's target to F*
from the set-point F_d is seen, at the earliest, in the first sample taken after it, delivered a
latency later: D = T_s + L after the onset at worst (10 ms at 200 Hz), and even a dead stop then (no
arm lag at all) leaves the force risen by (F* − F_d)·(1 − e^(−D/τ_c)). So an onset rate

    Ḟ = (F* − F_d)/τ_c  >  (F_lim − F_d) / (τ_c·(1 − e^(−D/τ_c)))

crosses the limit before any 200 Hz loop can stop it: 1551 N/s (a 16.5× spot) at the goat's 15 N
set-point, 2067 N/s (32×) at the dog's 10 N. A real arm coasts, so its window is narrower: with the
hold alone this margin keeps the true force within the limit up to a 7× spot (goat, 15 N) and 10×
(dog, 10 N); the back-off reaction (``safety.reaction``) widens it (tests/safety/
test_stopping_margin_bound.py, README safety section).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from safety import limits

MIN_VELOCITY_EXPONENT = 0.8
"""The smallest exponent a of the cutting law F ∝ v^a the feed margin is made for: the simulated bone's
(``CuttingParams.velocity_exponent``) and the upper end of the 0.3–1 of bone-milling laws that matter
here (a smaller a makes the force fall more slowly as the arm stops, lengthening τ_a/a: a = 0.5 needs
H_feed = 55 ms)."""

STIFFEST_CONTACT_N_PER_MM = 5.0
"""The stiffest spring the cutter's vertical motion presses on: the paper's sheath at full deformation
(5 N/mm) and the stiffest dura the bounds are made for (``limits.MAX_DURA_STIFFNESS_N_PER_MM``, 4)."""

MAX_VERTICAL_RATE_N_S = STIFFEST_CONTACT_N_PER_MM * limits.VERTICAL_VELOCITY_LIMIT_MM_S
"""The fastest the arm can move the vertical force toward the dura: the stiffest contact times the
vertical velocity cap, 10 N/s. A faster change is not the arm's doing but a step (the sheath's foot
coming free at the path's end, a surface step), which no prediction can get ahead of: the vertical rate
toward the limit is clamped to this, so a step does not make the prediction trip (measured: the foot
coming free at the end of an honest retraction reads as −390 N/s for one sample)."""

DERIVATIVE_WINDOW_S = 0.005
"""The backward difference's span: one 200 Hz sample, five at 1 kHz (the same noise at either rate)."""


@dataclass(frozen=True, slots=True)
class Horizons:
    """The stopping horizons (s) of equation (2), from the sensor's latency and period, the loop's
    period and the arm's lag."""

    feed_s: float
    vertical_s: float

    @staticmethod
    def of(
        sensor_latency_s: float, sensor_period_s: float, loop_period_s: float, arm_time_constant_s: float
    ) -> Horizons:
        base = sensor_latency_s + loop_period_s + sensor_period_s
        return Horizons(
            feed_s=base + arm_time_constant_s / MIN_VELOCITY_EXPONENT,
            vertical_s=base + arm_time_constant_s,
        )


@dataclass(frozen=True, slots=True)
class Prediction:
    """The forces predicted at the end of the stopping horizons (NaN before two samples): the feed
    force's magnitude (|F| + max(0, d|F|/dt)·H: only a growing magnitude is extrapolated) and the
    vertical force (F + max(dF/dt, −MAX_VERTICAL_RATE_N_S)·H), with the rates they were made from."""

    feed_magnitude_n: float
    vertical_n: float
    feed_magnitude_rate_n_s: float
    vertical_rate_n_s: float


NO_PREDICTION = Prediction(math.nan, math.nan, math.nan, math.nan)


class StoppingMargin:
    """Feed it every new tared sample (``add``, or ``update`` for the plain floats); ``prediction`` is
    then equation (2)'s forecast.

    The forecast is kept as four floats (``feed_magnitude_n``, ``vertical_n``,
    ``feed_magnitude_rate_n_s``, ``vertical_rate_n_s``: NaN before two samples), so that the monitor's
    every tick builds no object; ``prediction`` wraps them in a ``Prediction``.
    """

    __slots__ = (
        "_feed_s",
        "_samples",
        "_span",
        "_vertical_s",
        "feed_magnitude_n",
        "feed_magnitude_rate_n_s",
        "horizons",
        "vertical_n",
        "vertical_rate_n_s",
    )

    def __init__(self, horizons: Horizons, sensor_period_s: float) -> None:
        if not (horizons.feed_s > 0.0 and horizons.vertical_s > 0.0 and sensor_period_s > 0.0):
            raise ValueError("horizons and the sensor period must be positive")
        self.horizons = horizons
        self._feed_s, self._vertical_s = horizons.feed_s, horizons.vertical_s
        self._span = max(1, round(DERIVATIVE_WINDOW_S / sensor_period_s))
        self._samples: deque[tuple[float, float, float]] = deque(maxlen=self._span + 1)
        self.feed_magnitude_n = self.vertical_n = math.nan
        self.feed_magnitude_rate_n_s = self.vertical_rate_n_s = math.nan

    @property
    def prediction(self) -> Prediction:
        """The forecast of the samples so far (``NO_PREDICTION`` before two)."""
        return Prediction(
            self.feed_magnitude_n, self.vertical_n, self.feed_magnitude_rate_n_s, self.vertical_rate_n_s
        )

    def reset(self) -> None:
        """Forget the samples (not tared, a gap in the samples): no prediction until two new ones."""
        self._samples.clear()
        self.feed_magnitude_n = self.vertical_n = math.nan
        self.feed_magnitude_rate_n_s = self.vertical_rate_n_s = math.nan

    def add(self, t_s: float, feed_n: float, vertical_n: float) -> Prediction:
        """One new tared sample at loop time ``t_s``; returns the prediction."""
        self.update(t_s, feed_n, vertical_n)
        return self.prediction

    def update(self, t_s: float, feed_n: float, vertical_n: float) -> None:
        """``add`` without the ``Prediction``: the forecast is in this margin's four floats."""
        samples = self._samples
        if not (math.isfinite(t_s) and math.isfinite(feed_n) and math.isfinite(vertical_n)):
            self.reset()
            return
        if samples and not t_s > samples[-1][0]:
            self.reset()
        samples.append((t_s, feed_n, vertical_n))
        if len(samples) < 2:
            return
        t0, f0, v0 = samples[0]
        dt = t_s - t0
        # On the magnitude: the limit is on |F|, and a force falling to zero (the cutter running into
        # the hole at the path's end: −10 N to 0 in one sample) must not be extrapolated past it.
        feed_rate = (abs(feed_n) - abs(f0)) / dt
        vertical_rate = (vertical_n - v0) / dt
        if vertical_rate < -MAX_VERTICAL_RATE_N_S:
            vertical_rate = -MAX_VERTICAL_RATE_N_S  # max(rate, −MAX): the clamp of a step
        self.feed_magnitude_n = abs(feed_n) + (feed_rate if feed_rate > 0.0 else 0.0) * self._feed_s
        self.vertical_n = vertical_n + vertical_rate * self._vertical_s
        self.feed_magnitude_rate_n_s = feed_rate
        self.vertical_rate_n_s = vertical_rate
