"""The sheath's contact force, separated from the cut's vertical component (issues 15 and 17).

The controlled quantity is the vertical force between the sheath and the skull's lower surface (the
paper's 2 N). A force sensor on the cutter does not read it alone: the burr's cut pushes (or pulls) the
cutter along its axis too, by a fraction k of the feed force, so

    F_sensed = F_contact + k·|F_feed|                                                     (1)

and a loop that holds the *reading* at 2 N leaves the contact at 2 − k·|F_feed|: with k = 0.18 and a
15 N feed the sheath leaves the bone and lies on the dura. k depends on the burr (its helix, its wear)
and on the bone, so it is not a set-up constant: it is identified on the bone, at the start of milling.

Identification (model-free, the paper's spirit: no cutting model, only the two readings and the
controller's own feed command). At the start of milling the feed force builds from about 0 to its
set-point. The controller holds the vertical axis still over that build-up (it commands no vertical
velocity), so the sheath's deformation changes only as the lower surface under it rises or falls along
the path the cutter travels meanwhile: the contact is c + g·s, with s the travel since the window opened
(the integral of the controller's own feed-velocity command, mm) and g the contact's change per mm of
path (the sheath's stiffness times the surface's slope, N/mm). Then (1) is linear in |F_feed| and s,

    F_sensed = c + k·|F_feed| + g·s                                                     (2)

and a least-squares fit over the window gives k̂, ĝ and k̂'s standard error σ_k from the residuals.
|F_feed| rises during the build-up and then stays, while s grows slowly during it (the feed starts slow)
and steadily after it: the two regressors separate, and σ_k says how well (it grows with their
correlation). Without the travel term a rising surface would read as a negative k (a 0.1 slope over the
first 0.3 mm of path: −0.0075 on a 10 N dog set-point, 4 % of the contact). While the travel spans less
than ``MIN_TRAVEL_MM`` the term is left out (the surface cannot move the contact measurably over it).
The identification ends once the feed force has built up (``END_FRACTION`` of |F_feed,d|, having spanned
``SPREAD_FRACTION`` of it) after at least ``MIN_WINDOW_S`` and σ_k ≤ ``MAX_STANDARD_ERROR``. Both
axes' sensor noise and latency are the same sensor's: the noise on |F_feed| (≤ 0.08 N against a 5–15 N
spread) attenuates k̂ by less than 10⁻⁴ of itself; the cut's own noise is force, in both readings. The
readings it is given are the ones the controller holds: the sensor's reading less its drift since the
tare as the drift observer sees it against the arm's own estimate (``cranifsm.control.drift``), so the
contact estimate is of the true force, not the drifted one; what drift is left over the window enters
(2) as part of c + g·s.

The sheath's drag. The feed reading is not the cut alone: the engaged sheath slides on the skull's
lower surface and drags against the feed, D = μ·F_contact (μ 0.1–0.4, ``procedure.bone_contact``), and
that drag, a friction along the path, has no vertical component. So the cut's magnitude is |F_feed| − D
and (1) reads F_sensed = F_contact + k·(|F_feed| − D). Leaving D out made the estimate k·D low, and the
loop held the true contact k·D above its set-point: 0.1·0.4 N = 0.04 N (2 %) on the default dog world,
0.1685·0.8 N = 0.13 N (7 %) on the envelope's worst. The fit (2) is unaffected (a constant offset of the
regressor goes into c); the contact estimate is ``vertical − k̂·(|F_feed| − D̂)``, with D̂ the sliding
drag the approach measured just before the bone contact (``sheath_drag``, ``BoneContact.drag_n``), at the
same held contact: D̂ is μ·2 N while the contact is held at 2 N, and a contact that wanders by δ moves D
by μ·δ, which moves the estimate by k·μ·δ (0.3·0.4·0.1 N = 0.012 N at most for a 0.1 N excursion).
Without a measured drag (a cutter that met bone in the approach's baseline window) the window's own
intercept tells it: at |F_feed| = 0 and s = 0, eq. (2) with the drag reads c = F_0 − k·D, F_0 the contact
when the window opened, which is the contact the vertical loop held there, as its reading showed it
with no cut in it yet: the mean of the readings the loop held last before the window (``held``, the
vertical loop's ``engage`` ticks, over ``HELD_MEAN_S``; the approach holds the axis still from there to
the window, ``procedure.bone_contact``), else its set-point. The set-point alone is off by the loop's
own wander at that moment (±0.03 N on a quiet sensor), and the contact estimate's error is exactly
F_0's: with D̂ from the intercept the loop holds the contact at the F_0 it assumed (default goat
0.1 mm/s seed 1000: the contact 0.025 N above 2 N at the window, D̂ 0.14 N against 0.40 N; from the
readings' mean 0.395 N). So D̂ = (F_0 − ĉ)/k̂, kept within
the physics, 0 ≤ D̂ ≤ ``SHEATH_FRICTION_MAX``·F_0: a wrong intercept moves the contact by at most what
the drag can (k·0.8 N), and a measured D̂ = 0 left it high by exactly that (envelope dog seed 1006,
μ = 0.34, k = 0.09: the true contact 0.065 N above 2 N, true vertical RMSE 5.0 %; with D̂ from the
intercept 2.0 %). ĉ's error is −x̄·δk (x̄ the window's mean |F_feed|), so the contact's error from k̂
becomes δk·(x̄ − |F_feed|) instead of −δk·|F_feed|: the intercept also halves k̂'s own error at the
set-point. Below ``MIN_DRAG_FRACTION`` of |k̂| the drag cannot matter and D̂ stays 0.

Which drag. What the loop's contact estimate needs is not D itself but the reading's offset at no cut:
at the set-point the contact's error is −[(k − k̂)·|F_feed| − k̂·D̂ + (the reading's offset beyond
F_contact + k·|F_feed|)], and the readings hold offsets the drag does not explain (the sensor's tilt
against the cut's lateral and feed parts, the tool's weight turned with it): envelope dog 0.2 mm/s
seed 1005 (drift removed) read 0.034 N under F_contact + k̂·(|F_feed| − D̂) with D̂ the 0.432 N the
approach measured against a true drag of 0.447 N, and the loop held the contact 0.046 N high. The
intercept takes them all, since ĉ is the reading at no cut: its error is F_0's (the contact when the
window opened against the held readings' mean) and the fit's own, δĉ. So D̂ comes from the intercept
whenever it lies strictly inside the physics (0, ``SHEATH_FRICTION_MAX``·F_0), with the approach's
measured drag as the fallback: an intercept at a bound of the physics says F_0 was off, by more than
what the drag can explain (the contact moved between the held readings and the window, as when the
engagement loop was still moving at 0.56 mm/s when the approach began: envelope dog 0.2 seed 1053's
intercept gave 0.44 N against 0.83 N; and dog 0.2 seed 1091's 0.81 N, at the bound, against a drag of
0.44 N the approach measured as 0.46 N). Without either the clamped intercept stands. Measured on the
envelope's fifteen worst vertical runs (seeds 1000–1099): worst true vertical RMSE 7.23 → 5.05 %.

Bounds and fail-safe. |k| ≤ ``safety.limits.CUT_VERTICAL_FRACTION_MAX`` (0.3, the axial pull of a
real spiral burr; derived there). The controllers then hold F_sensed − k̂·|F_feed| at the set-point,
so the contact is F_d + (k̂ − k)·|F_feed|: an under-estimate pushes toward the dura, an over-estimate
presses harder on the bone. So an identification whose k̂ lies outside the bound (a lying sensor, a
contact that moved), or that has no fit at all when ``MAX_WINDOW_S`` ends it, falls back to +the bound:
the contact is then at least its set-point for every burr within it (at the cost of pressing the bone
harder, up to F_d + 2·bound·|F_feed| for a burr that pulls down), never a larger push toward the dura.
A fit that is there but not yet as tight as ``MAX_STANDARD_ERROR`` when the window ends closes on its
upper confidence limit k̂ + 2σ_k (within the bound): toward the bone too, by what the data allow.
The safety layer does not rely on any of this: its vertical limit holds for the contact floor
F_sensed − bound·|F_feed| (``safety.limits.contact_floor_n``).

Both controllers (the hybrid and the PID baseline) own one of these with the same constants and see
the same kind of estimate of the same quantity, so their comparison stays fair.

Pure: time and readings in, an estimate out; no I/O, no clock reads.
"""

from __future__ import annotations

import math
from enum import StrEnum

from safety.limits import CUT_VERTICAL_FRACTION_MAX

MIN_WINDOW_S = 1.0
"""The shortest identification window (s): several cut time constants (≤ 0.5 s in the envelope)."""
MAX_WINDOW_S = 4.0
"""The longest (s). The hybrid's start ramp is 0.8–1.7 s (``feed_physics.start_ramp_s``) and the cut's
lag ≤ 0.5 s, so an honest start has built up well within; and the axis held still must not be held
long, since a lower surface sloping under the path moves the contact meanwhile (0.2 N/s on the steepest
envelope skulls). At its end the window closes on the conservative side (``ContactState.CONSERVATIVE``)."""
END_FRACTION = 0.9
"""The window ends once |F_feed| ≥ this fraction of |F_feed,d| (the force has built up)."""
SPREAD_FRACTION = 0.6
"""... and the |F_feed| seen in it spans at least this fraction of |F_feed,d|: the slope's lever arm."""
MAX_STANDARD_ERROR = 0.002
"""σ_k above this is no estimate yet: 0.002·15 N = 0.03 N of contact, 1.5 % of the 2 N set-point. The
envelope's sensors (0.01–0.08 N noise, 1/16 N steps) reach it 1–2 s into milling; a noisier one holds
the axis longer, up to ``MAX_WINDOW_S``."""
CONFIDENCE_SIGMAS = 2.0
"""A window that ends without σ_k ≤ ``MAX_STANDARD_ERROR`` closes on k̂ + this·σ_k (97.7 % one-sided):
the contact is then at least its set-point with that confidence, and the price is 2σ_k·|F_feed| more
press on the bone, not the bound's (0.3 − k)·|F_feed| (a 5 N contact for a 0.1 burr at 15 N)."""
MIN_TRAVEL_MM = 0.01
"""Below this travel the fit leaves the path term out: 0.01 mm at a 0.1 slope and 5 N/mm is 0.005 N."""
SHEATH_FRICTION_MAX = 0.4
"""μ of metal sliding on wet bone, at most (0.1–0.4): the sheath's drag is at most this times its contact."""
HELD_MEAN_S = 0.1
"""The time constant (s) of the held contact's mean (``held``): 20 samples at 200 Hz, σ/√40 of the
sensor's noise (0.013 N at the envelope's noisiest 0.08 N), short against the loop's slow wander."""
MIN_DRAG_FRACTION = 0.01
"""Below this |k̂| the intercept does not tell the drag (k̂·D ≤ 0.01·0.8 N = 0.008 N: nothing to take)."""
FALLBACK_FRACTION = CUT_VERTICAL_FRACTION_MAX
"""k̂ when the identification fails: the bound's upper end (module docstring: the side away from the
dura)."""

CUT_VERTICAL_FRACTION_EVENT = "cut_vertical_fraction"
"""The event the milling phase logs when the controller's k̂ changes, ``{"fraction": k̂}``: the run's
table and its recording carry it, so the summary's measured vertical force is the contact the
controller saw (``cranifsm.results.summary.measured_contact_n``)."""


class ContactState(StrEnum):
    WAITING = "waiting"
    """Milling has not started: k̂ = 0 (no feed force, no cut component)."""
    IDENTIFYING = "identifying"
    """The window is open: the vertical axis is held still."""
    IDENTIFIED = "identified"
    CONSERVATIVE = "conservative"
    """The window ended before σ_k reached its bound: k̂ + 2σ_k, within the bound."""
    FALLBACK = "fallback"
    """No usable fit (none determined, or k̂ beyond the physical bound): +the bound."""


class CutComponentEstimator:
    """The cut's vertical component per N of |F_feed| (k̂) and the sheath's contact it hides.

    ``start(t_s)`` opens the identification window (the first milling tick); ``update(t_s, feed_n,
    vertical_n)`` adds one tick's readings and returns whether the vertical axis must still be held
    (the window is open). ``fraction`` is k̂ (0 before the window closes), ``contact_n(feed_n,
    vertical_n)`` the contact it implies. Non-finite readings are skipped.
    """

    __slots__ = (
        "_count",
        "_drag_n",
        "_feed_magnitude_n",
        "_fraction",
        "_held_contact_n",
        "_held_last_s",
        "_held_mean_n",
        "_last_t_s",
        "_max_abs_n",
        "_min_abs_n",
        "_ss",
        "_sss",
        "_ssy",
        "_started_s",
        "_state",
        "_sx",
        "_sxs",
        "_sxx",
        "_sxy",
        "_sy",
        "_syy",
        "_travel_mm",
        "closed_s",
        "standard_error",
    )

    def __init__(self, feed_magnitude_n: float, held_contact_n: float | None = None) -> None:
        if not (math.isfinite(feed_magnitude_n) and feed_magnitude_n > 0.0):
            raise ValueError(f"feed_magnitude_n must be positive and finite, got {feed_magnitude_n!r}")
        self._feed_magnitude_n = float(feed_magnitude_n)
        self._held_contact_n = (
            float(held_contact_n) if held_contact_n is not None and math.isfinite(held_contact_n) else None
        )
        self._state = ContactState.WAITING
        self._fraction = 0.0
        self._drag_n = 0.0
        self._held_mean_n: float | None = None
        self._held_last_s = 0.0
        self.closed_s: float | None = None
        """When the window closed (s), identified or fallen back; None while it is open or unopened."""
        self.standard_error: float | None = None
        """σ_k of the last fit (None before one)."""
        self._clear()
        self._started_s = 0.0

    def _clear(self) -> None:
        self._count = 0
        self._sx = self._sy = self._sxx = self._sxy = self._syy = 0.0
        self._ss = self._sss = self._sxs = self._ssy = 0.0
        self._travel_mm = 0.0
        self._last_t_s: float | None = None
        self._min_abs_n = math.inf
        self._max_abs_n = -math.inf

    @property
    def state(self) -> ContactState:
        return self._state

    @property
    def fraction(self) -> float:
        """k̂, within ±``CUT_VERTICAL_FRACTION_MAX``: 0 until the window closes."""
        return self._fraction

    @property
    def holding(self) -> bool:
        """Whether the vertical axis must be held still (the window is open)."""
        return self._state is ContactState.IDENTIFYING

    @property
    def drag_n(self) -> float:
        """D̂: the sheath's sliding drag in the feed reading (N), 0 until ``sheath_drag`` tells it."""
        return self._drag_n

    def sheath_drag(self, drag_n: float) -> None:
        """The sheath's sliding drag the approach measured (N, ≥ 0; non-finite: 0, no drag known)."""
        self._drag_n = max(float(drag_n), 0.0) if math.isfinite(drag_n) else 0.0

    def held(self, t_s: float, vertical_n: float) -> None:
        """A reading the vertical loop held before milling (its ``engage`` ticks; no cut in it): its
        mean over ``HELD_MEAN_S`` is F_0 for the drag from the intercept (module docstring). Ignored
        once the window has opened, and for non-finite readings."""
        if self._state is not ContactState.WAITING or not math.isfinite(vertical_n):
            return
        mean = self._held_mean_n
        if mean is None:
            self._held_mean_n = float(vertical_n)
        else:
            gain = min(max(t_s - self._held_last_s, 0.0) / HELD_MEAN_S, 1.0)
            self._held_mean_n = mean + gain * (vertical_n - mean)
        self._held_last_s = t_s

    @property
    def held_contact_n(self) -> float | None:
        """F_0: the held readings' mean (``held``), else the set-point given; None without either."""
        return self._held_mean_n if self._held_mean_n is not None else self._held_contact_n

    def contact_n(self, feed_n: float, vertical_n: float) -> float:
        """The sheath's contact force (N) the readings imply: ``vertical_n − k̂·(|feed_n| − D̂)``."""
        return vertical_n - self._fraction * (abs(feed_n) - self._drag_n)

    def running_contact_n(self, feed_n: float, vertical_n: float) -> float:
        """As ``contact_n`` with the window's fit so far (``running_fraction``): for a bumpless resume."""
        return vertical_n - self.running_fraction() * (abs(feed_n) - self._drag_n)

    def start(self, t_s: float) -> None:
        """Open the window at ``t_s`` unless one has opened already (a closed estimate is kept: the burr
        and the bone are the same)."""
        if self._state is ContactState.WAITING:
            self._state = ContactState.IDENTIFYING
            self._started_s = t_s
            self._clear()

    def fit(self) -> tuple[float, float] | None:
        """(k̂, σ_k) of eq. (2) over the window so far (unbounded), or None while it is not determined;
        without the travel term while the travel spans less than ``MIN_TRAVEL_MM``."""
        fitted = self._fit()
        return None if fitted is None else (fitted[0], fitted[1])

    def _fit(self) -> tuple[float, float, float] | None:
        """(k̂, σ_k, ĉ): ``fit`` and the intercept c of eq. (2), the reading at |F_feed| = 0, s = 0."""
        n = self._count
        if n < 4:
            return None
        sxx = self._sxx - self._sx * self._sx / n
        sxy = self._sxy - self._sx * self._sy / n
        syy = self._syy - self._sy * self._sy / n
        if not sxx > 0.0:
            return None
        if self._travel_mm >= MIN_TRAVEL_MM:
            sss = self._sss - self._ss * self._ss / n
            sxs = self._sxs - self._sx * self._ss / n
            ssy = self._ssy - self._ss * self._sy / n
            det = sxx * sss - sxs * sxs
            if det > 1e-12 * sxx * sss:
                slope = (sss * sxy - sxs * ssy) / det
                path = (sxx * ssy - sxs * sxy) / det
                residual = max(syy - slope * sxy - path * ssy, 0.0) / (n - 3)
                intercept = (self._sy - slope * self._sx - path * self._ss) / n
                return slope, math.sqrt(residual * sss / det), intercept
        slope = sxy / sxx
        residual = max(syy - slope * sxy, 0.0) / (n - 2)
        return slope, math.sqrt(residual / sxx), (self._sy - slope * self._sx) / n

    def update(self, t_s: float, feed_n: float, vertical_n: float, feed_velocity_mm_s: float = 0.0) -> bool:
        """Add one tick's readings; returns ``holding`` after them. ``feed_velocity_mm_s`` is the feed
        velocity the controller commanded in the previous tick (its integral is the travel s)."""
        if self._state is not ContactState.IDENTIFYING:
            return False
        if self._last_t_s is not None and math.isfinite(feed_velocity_mm_s):
            self._travel_mm += max(feed_velocity_mm_s, 0.0) * max(t_s - self._last_t_s, 0.0)
        self._last_t_s = t_s
        if math.isfinite(feed_n) and math.isfinite(vertical_n):
            x = abs(feed_n)
            travel = self._travel_mm
            self._ss += travel
            self._sss += travel * travel
            self._sxs += x * travel
            self._ssy += travel * vertical_n
            self._count += 1
            self._sx += x
            self._sy += vertical_n
            self._sxx += x * x
            self._sxy += x * vertical_n
            self._syy += vertical_n * vertical_n
            self._min_abs_n = min(self._min_abs_n, x)
            self._max_abs_n = max(self._max_abs_n, x)
        elapsed_s = t_s - self._started_s
        if elapsed_s >= MIN_WINDOW_S and self._built_up(feed_n):
            fitted = self.fit()
            if fitted is not None:
                slope, error = fitted
                self.standard_error = error
                if not abs(slope) <= CUT_VERTICAL_FRACTION_MAX:
                    self._close(t_s, FALLBACK_FRACTION, ContactState.FALLBACK)
                elif error <= MAX_STANDARD_ERROR:
                    self._close(t_s, slope, ContactState.IDENTIFIED)
        if self._state is ContactState.IDENTIFYING and elapsed_s >= MAX_WINDOW_S:
            fraction = self._conservative()
            state = ContactState.FALLBACK if fraction == FALLBACK_FRACTION else ContactState.CONSERVATIVE
            self._close(t_s, fraction, state)
        return self.holding

    def _conservative(self) -> float:
        """k̂ + ``CONFIDENCE_SIGMAS``·σ_k within the bound when the window's fit is determined and its k̂
        within the bound, else the bound (``FALLBACK_FRACTION``): the side away from the dura."""
        fitted = self.fit()
        if fitted is None:
            return FALLBACK_FRACTION
        slope, error = fitted
        self.standard_error = error
        if not (abs(slope) <= CUT_VERTICAL_FRACTION_MAX and math.isfinite(error)):
            return FALLBACK_FRACTION
        return min(slope + CONFIDENCE_SIGMAS * error, CUT_VERTICAL_FRACTION_MAX)

    def _built_up(self, feed_n: float) -> bool:
        d = self._feed_magnitude_n
        return abs(feed_n) >= END_FRACTION * d and self._max_abs_n - self._min_abs_n >= SPREAD_FRACTION * d

    def _close(self, t_s: float, fraction: float, state: ContactState) -> None:
        if state is not ContactState.FALLBACK:
            self._drag_n = self._chosen_drag()
        self._fraction = fraction
        self._state = state
        self.closed_s = t_s

    def _chosen_drag(self) -> float:
        """D̂ at the window's close (module docstring, *Which drag*): the intercept's when it lies
        strictly inside the physics, else the approach's measured drag when there is one, else the
        intercept's clamped to the physics."""
        intercept = self._drag_from_intercept()
        if intercept is None:
            return self._drag_n
        drag_n, inside = intercept
        if inside or not self._drag_n > 0.0:
            return drag_n
        return self._drag_n

    def _drag_from_intercept(self) -> tuple[float, bool] | None:
        """D̂ from the window's intercept (module docstring: the drag from the intercept): (F_held −
        ĉ)/k̂ within [0, ``SHEATH_FRICTION_MAX``·F_held], F_held the contact the vertical loop held
        when the window opened (``held_contact_n``), and whether it lay strictly inside that range
        before the clamp; None without F_held, a fit or a k̂ that tells it."""
        held_n = self.held_contact_n
        fitted = self._fit()
        if held_n is None or fitted is None:
            return None
        slope, _, intercept = fitted
        if not (abs(slope) >= MIN_DRAG_FRACTION and math.isfinite(intercept)):
            return None
        bound_n = SHEATH_FRICTION_MAX * max(held_n, 0.0)
        drag_n = (held_n - intercept) / slope
        return min(max(drag_n, 0.0), bound_n), 0.0 < drag_n < bound_n

    def running_fraction(self) -> float:
        """The window's fit so far, within the bound (0 while undetermined): for a bumpless resume."""
        fitted = self.fit()
        if fitted is None or not math.isfinite(fitted[0]):
            return 0.0
        return min(max(fitted[0], -CUT_VERTICAL_FRACTION_MAX), CUT_VERTICAL_FRACTION_MAX)
