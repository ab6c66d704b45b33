"""The F/T sensor's drift since the tare, observed against the arm's own force estimate (issue 15).

The F/T sensor's zero drifts (warming up: up to 0.2 N/min per axis, and a procedure mills for
minutes). The drift moves the reading and every estimate built on it alike (the contact estimate of
``cranifsm.control.contact`` too), so no controller that holds the measured force can see it: on the
envelope's worlds it was most of the true force error (true vertical RMSE p95 11.4 % against 1.8 %
measured). The arm's own external-force estimate (``JointState.external_force_n``: a UR e-series'
flange sensor, Franka's estimate from joint torques) is a second, absolute channel: far noisier, and
biased, but its bias does not move with the F/T's drift. So the difference of the two, in the path
frame, per force axis,

    d(t) = F_ft(t) − F_arm(t) = [drift(t) − drift(t_tare)] − b_arm + n_ft − n_arm          (1)

holds the true force on neither side: the contact, the cut and the sheath's drag are in both
readings and cancel. The drift since the tare is the slope of d's line (the arm's bias is its
constant):

    D̂(t) = ρ̂·(t − t_tare),   ρ̂ the slope of d = b + ρ·(t − t_tare) + κ·x fitted since the tare     (2)

(``cranifsm.control.drift_fit``: least squares with a prior on ρ, a rate within the sensor's rating,
and the tilt's share κ·x of the other axis' reading x, which is no drift), and the controllers hold
F_ft − D̂ (``held_feed_n``, ``held_vertical_n`` of ``procedure.io.TickInputs``). Its error is the least
any estimate from these two channels can have in mean square (the posterior mean of a linear-Gaussian
model): 0.017 N 10 s after the tare, 0.021 N at 30 s, 0.016 N at 60 s (``DriftSettings.fit_error_n``;
``tests/control/test_drift_bound.py``).

**What it replaced, and the time constant still used.** The observer was an exponential average
LP_τ[d] less a reference d_ref (d's mean over T after the tare). d's per-sample noise is
σ_d = √(σ_arm² + σ_ft² + q²) (q = resolution/√12), dominated by the arm's (0.5 N against
0.02–0.08 N); one pair is formed per tick with a new sample, at r pairs/s. A low-pass of τ on white
noise leaves a std of σ_d/√(2rτ) and follows a drift ramp of rate ρ a lag ρ·τ behind; the reference
window of length T adds a constant error of std σ_d/√(rT) and a bias of ρ·T/2. The mean square error

    E(τ, T) = ρ²·(τ + T/2)² + σ_d²/(2rτ) + σ_d²/(rT)

is least where ∂E/∂τ = ∂E/∂T = 0: T = 2τ and

    τ = (σ_d² / (8·r·ρ²))^(1/3)                                                             (3)

With the stated accuracies of the simulated world's arm (σ_arm 0.5 N, ``[channels]`` of the hardware
profile), 200 pairs/s and ρ = 0.2 N/min (``RATED_DRIFT_N_PER_MIN``): τ = 2.41 s, T = 4.82 s, 0.028 N
root-sum-square at every time (``expected_error_n``), and the milling phase's hold around k̂'s
identification added a third and a fourth such term (true vertical RMSE 5.3 % on envelope dog seed
1007, whose correction sat 0.043 N off the drift). τ and T remain as timings: until T after the tare
the correction is 0 (the drift is then at most ρ·T = 0.016 N), and the milling phase releases the
correction 3τ after k̂ is known (at 1 kHz, ``sim-1khz``: τ = 1.41 s).

**Free air.** Where the procedure says the sensor touches nothing (``Procedure.in_free_air``: the
insertion's descent above where the dura can be), each new tared sample is also a reading of the drift
itself (``free_air``; ``control.drift_fit`` eq. 3), with the F/T's noise instead of the arm's: the
descent pins the line before milling, where the arm's pairs alone still shrink it toward 0. The
correction is then ê + ρ̂·(t − t_tare), the tare's own error ê included, and the clamp allows that
error (``DriftSettings.tare_error_n``) on top of the rate's share.

**Timing.** The F/T's sample is older than the arm's estimate by the channels' stated latency
difference; the arm's estimate is delayed by it (whole samples) so that both see the same force. An
unstated latency (the envelope's 0–3 samples against the stated 1) leaves d a transient −Ḟ·L while the
force changes: the start of milling's build-up of 15 N over about a second with 2 samples unstated is
0.15 N for that second, which the low-pass passes as 0.15·(1 − e^(−1/τ)) = 0.05 N, decaying with τ.

**The clamp (fail-safe).** The correction is the F/T's drift, and a drift is bounded by what the
sensor's rating lets it produce since the tare: |D̂| ≤ ρ_max·(t − t_tare), ρ_max the larger of the
hardware profile's stated ``ft_drift_n_per_min`` and ``RATED_DRIFT_N_PER_MIN``. Whatever the arm's
channel does (a bias that moves, a scale error, a drift of its own), the held force moves by at most
that: 0.2 N after a minute, 1 N after five. The safety layer never sees the correction: its checks
(force limits, the cross-check against the arm, the contact floor) stay on the tared reading and the
arm's raw estimate (``loop.monitor_inputs``), so a wrong correction cannot hide a lie from them.

**Off.** Without an arm estimate there is nothing to observe: an arm that reports none (no finite
estimate within the reference window), or whose estimate the safety layer set aside in its free-air
check (``safety.plausibility.ChannelCheck``, told by ``disable``), leaves the correction at 0. An
estimate that fails once the correction is in use (a non-finite value) freezes the correction at its
last value for the rest of the run (no step in the held force; the clamp still holds). Either way
``note`` says why, once (the loop logs it as ``ft_drift_observer_off``).

**What it assumes of the arm's channel.** That its error (b_arm in (1)) is constant over the
procedure: a payload or torque-model error that changes only slowly with the arm's pose, and over a
milling path of a few cm the pose barely changes. A real arm's estimate from joint torques also has a
scale error (gear friction, torque constants: several % of the force) and errors that change with
the joints' speed and direction; those do not cancel in (1), the observer reads them as drift, and
the held force moves by them, never by more than the clamp. Its noise is taken as white at the loop's
rate; an estimate filtered in the arm (correlated samples) averages less well than (3) assumes.

Pure: time and readings in, a correction out; no I/O, no clock reads.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import StrEnum

from cranifsm.control.drift_fit import DriftLine, line_error_n, quantiser_bias_n

SECONDS_PER_MINUTE = 60.0

RATED_DRIFT_N_PER_MIN = 0.2
"""The fastest an F/T sensor of a craniotomy robot drifts, per force axis (N/min): the warm-up drift
of the ATI Mini40/45 and Bota's SensONE, the lab envelope's upper end (``campaign.envelope.LAB``). The
observer is made to follow it (eq. 3) and its correction is clamped to it (the profile's stated
``ft_drift_n_per_min`` if that is higher)."""

DRIFT_OFF_EVENT = "ft_drift_observer_off"
"""The event the loop logs once when the observer is off, ``{"reason": note}``."""

FREE_AIR_SIGMAS = 4.0
"""A free-air sample is taken only within what the drift since the tare, the tare's error and this many
σ_a of noise can read (``DriftObserver.free_air``): beyond, the sensor touches something (the burr
hole's rim) and the sample is no reading of the drift."""

DEFAULT_PAIR_RATE_HZ = 200.0
"""Pairs per second when nothing else is said: the default loop's rate."""


class DriftState(StrEnum):
    WAITING = "waiting"
    """No tare yet (or a new one under way): no reference, correction 0."""
    REFERENCING = "referencing"
    """Averaging d over the reference window after the tare: correction 0."""
    TRACKING = "tracking"
    """The correction follows the low-passed difference, within the clamp."""
    OFF = "off"
    """No usable arm estimate: correction 0, or frozen at its last value (``note`` says which)."""


@dataclass(frozen=True, slots=True)
class DriftSettings:
    """What the observer is derived from: the channels' stated accuracies (the hardware profile's
    ``[channels]``), the rate at which pairs are formed, and the drift rate it must follow."""

    pair_rate_hz: float = DEFAULT_PAIR_RATE_HZ
    arm_noise_n: float = 0.5
    ft_noise_n: float = 0.02
    ft_resolution_n: float = 0.0625
    ft_drift_n_per_min: float = 0.03
    """The F/T's stated drift; the clamp's rate is the larger of it and ``RATED_DRIFT_N_PER_MIN``."""
    ft_latency_s: float = 0.005
    arm_latency_s: float = 0.0

    def __post_init__(self) -> None:
        for name in self.__slots__:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and ≥ 0, got {value!r}")
        if not self.pair_rate_hz > 0.0:
            raise ValueError(f"pair_rate_hz must be positive, got {self.pair_rate_hz!r}")

    @property
    def difference_noise_n(self) -> float:
        """σ_d: one pair's difference noise, √(σ_arm² + σ_ft² + q²) (N)."""
        q = self.ft_resolution_n / math.sqrt(12.0)
        return math.sqrt(self.arm_noise_n**2 + self.ft_noise_n**2 + q**2)

    @property
    def air_noise_n(self) -> float:
        """σ_a: one free-air reading's stated noise, √(σ_ft² + q²), q = resolution/√12 (N;
        ``drift_fit`` eq. 3)."""
        q = self.ft_resolution_n / math.sqrt(12.0)
        return math.sqrt(self.ft_noise_n**2 + q**2)

    @property
    def air_bias_n(self) -> float:
        """b_q: the quantiser's bias bound on a mean of free-air readings (N; ``drift_fit``)."""
        return quantiser_bias_n(self.ft_noise_n, self.ft_resolution_n)

    @property
    def tare_error_n(self) -> float:
        """The most the tare's own error can be (N): 3σ_a and the quantiser's bias, what one sample at
        rest is off by. The clamp allows it on top of the rate's share once
        free-air readings estimate it (``DriftObserver.clamp_n``)."""
        return 3.0 * self.air_noise_n + self.air_bias_n

    @property
    def drift_rate_n_s(self) -> float:
        """ρ_max: the drift rate followed and the clamp's rate (N/s)."""
        return max(self.ft_drift_n_per_min, RATED_DRIFT_N_PER_MIN) / SECONDS_PER_MINUTE

    @property
    def time_constant_s(self) -> float:
        """τ of eq. (3): (σ_d² / (8·r·ρ²))^(1/3), at least one pair's period (channels stated
        noiseless would give 0)."""
        rho = self.drift_rate_n_s
        tau = (self.difference_noise_n**2 / (8.0 * self.pair_rate_hz * rho * rho)) ** (1.0 / 3.0)
        return max(tau, 1.0 / self.pair_rate_hz)

    @property
    def reference_s(self) -> float:
        """T = 2τ: the reference window after the tare."""
        return 2.0 * self.time_constant_s

    @property
    def arm_delay_samples(self) -> int:
        """How many pairs the arm's estimate is delayed by: the stated latency difference."""
        lag_s = max(0.0, self.ft_latency_s - self.arm_latency_s)
        return round(lag_s * self.pair_rate_hz)

    @property
    def prior_rate_n_s(self) -> float:
        """σ_ρ0 of ``control.drift_fit``: a rate anywhere within ±ρ_max, ρ_max/√3 (N/s)."""
        return self.drift_rate_n_s / math.sqrt(3.0)

    def fit_error_n(self, elapsed_s: float) -> float:
        """The std of the fitted drift ``elapsed_s`` after the tare (N; ``drift_fit.line_error_n``)."""
        return line_error_n(elapsed_s, self.difference_noise_n, self.pair_rate_hz, self.prior_rate_n_s)

    def expected_error_n(self) -> float:
        """The root-sum-square error of eq. (3)'s terms at ρ_max (N): 0.028 N with the defaults."""
        tau, r, s = self.time_constant_s, self.pair_rate_hz, self.difference_noise_n
        bias = self.drift_rate_n_s * (tau + self.reference_s / 2.0)
        return math.sqrt(bias * bias + s * s / (2.0 * r * tau) + s * s / (r * self.reference_s))


class DriftObserver:
    """The F/T's drift since the tare per force axis (see the module): ``tared(t_s)`` when a tare has
    been taken, ``update`` with each new pair of readings (path frame, N; NaN for a missing one),
    ``correction(t_s)`` the (feed, vertical) drift to subtract from the reading."""

    __slots__ = (
        "_arm_delay",
        "_arm_delay_n",
        "_frozen",
        "_line_feed",
        "_line_vertical",
        "_tared_s",
        "free_air_rejected",
        "note",
        "settings",
        "state",
    )

    def __init__(self, settings: DriftSettings | None = None) -> None:
        self.settings = settings or DriftSettings()
        noise_n, prior_n_s = self.settings.difference_noise_n, self.settings.prior_rate_n_s
        air = (self.settings.air_noise_n, self.settings.ft_resolution_n, self.settings.ft_noise_n)
        self._line_feed = DriftLine(noise_n, prior_n_s, *air)
        self._line_vertical = DriftLine(noise_n, prior_n_s, *air)
        self._arm_delay_n = self.settings.arm_delay_samples + 1
        self._arm_delay: deque[tuple[float, float]] = deque(maxlen=self._arm_delay_n)
        self.state = DriftState.WAITING
        self.note = ""
        """Why the observer is off ("" while it is not)."""
        self._tared_s = math.nan
        self.free_air_rejected = 0
        """Free-air samples set aside as a touch (``FREE_AIR_SIGMAS``)."""
        self._frozen: tuple[float, float] | None = None
        self._restart()

    def _restart(self) -> None:
        self._line_feed.clear()
        self._line_vertical.clear()
        self._arm_delay.clear()

    @property
    def active(self) -> bool:
        """Whether the correction follows the readings now."""
        return self.state is DriftState.TRACKING

    def tared(self, t_s: float) -> None:
        """A tare has just been taken at ``t_s``: the reference window opens (a new tare restarts)."""
        if self.state is DriftState.OFF:
            return
        self._restart()
        self._tared_s = t_s
        self.state = DriftState.REFERENCING

    def disable(self, reason: str, t_s: float) -> None:
        """Set the arm's channel aside (``reason`` for the log): the correction is frozen at its value
        at ``t_s`` (0 before tracking) for the rest of the run."""
        if self.state is DriftState.OFF:
            return
        self._frozen = self._tracked(t_s) if self.state is DriftState.TRACKING else (0.0, 0.0)
        self.state = DriftState.OFF
        held = "held at its last value" if self._frozen != (0.0, 0.0) else "0"
        self.note = f"{reason}; the F/T drift correction is off ({held})"

    def update(
        self, t_s: float, ft_feed_n: float, ft_vertical_n: float, arm_feed_n: float, arm_vertical_n: float
    ) -> None:
        """One new F/T sample (tared, path frame) and the arm's estimate this tick (path frame)."""
        state = self.state
        if state is DriftState.WAITING or state is DriftState.OFF:
            return
        if not (math.isfinite(arm_feed_n) and math.isfinite(arm_vertical_n)):
            if state is DriftState.TRACKING:
                self.disable("the arm's force estimate failed (not finite)", t_s)
            elif t_s - self._tared_s >= self.settings.reference_s:
                self.disable("the arm reports no force estimate", t_s)
            return
        delay = self._arm_delay
        delay.append((arm_feed_n, arm_vertical_n))
        if len(delay) < self._arm_delay_n:
            return
        arm_feed, arm_vertical = delay[0]
        if not (math.isfinite(ft_feed_n) and math.isfinite(ft_vertical_n)):
            return
        d_feed, d_vertical = ft_feed_n - arm_feed, ft_vertical_n - arm_vertical
        u_s = t_s - self._tared_s
        # Each axis against the other's reading: the tilt's share (eq. 1 of control.drift_fit).
        self._line_feed.add(u_s, ft_vertical_n, d_feed)
        self._line_vertical.add(u_s, abs(ft_feed_n), d_vertical)
        if state is DriftState.REFERENCING and u_s >= self.settings.reference_s:
            self.state = DriftState.TRACKING

    def free_air(self, t_s: float, ft_feed_n: float, ft_vertical_n: float) -> None:
        """One new F/T sample (tared, path frame) taken where the sensor touches nothing (the
        procedure says where: ``Procedure.in_free_air``): a reading of the drift itself, eq. (3) of
        ``control.drift_fit``. Ignored untared, off, or not finite."""
        state = self.state
        if state is DriftState.WAITING or state is DriftState.OFF:
            return
        if not (math.isfinite(ft_feed_n) and math.isfinite(ft_vertical_n)):
            return
        u_s = t_s - self._tared_s
        settings = self.settings
        limit = settings.drift_rate_n_s * u_s + settings.tare_error_n + FREE_AIR_SIGMAS * settings.air_noise_n
        if abs(ft_feed_n) > limit or abs(ft_vertical_n) > limit:
            self.free_air_rejected += 1  # more than drift, tare and noise make: a touch, not free air
            return
        self._line_feed.add_free_air(u_s, ft_feed_n)
        self._line_vertical.add_free_air(u_s, ft_vertical_n)

    @property
    def free_air_count(self) -> int:
        """The free-air samples taken since the tare."""
        return self._line_vertical.air_count

    def clamp_n(self, t_s: float) -> float:
        """The most the correction may be (N): ρ_max·(t − t_tare), what the sensor can have drifted
        since the tare, and the tare's own error (``DriftSettings.tare_error_n``) once free-air
        samples estimate it; 0 untared."""
        elapsed_s = t_s - self._tared_s
        if not elapsed_s > 0.0:
            return 0.0
        limit = self.settings.drift_rate_n_s * elapsed_s
        if self._line_vertical.air_count >= 2:
            limit += self.settings.tare_error_n
        return limit

    def _tracked(self, t_s: float) -> tuple[float, float]:
        limit = self.clamp_n(t_s)
        elapsed_s = t_s - self._tared_s
        feed = self._line_feed.offset_n(elapsed_s)
        vertical = self._line_vertical.offset_n(elapsed_s)
        return min(max(feed, -limit), limit), min(max(vertical, -limit), limit)

    def correction(self, t_s: float) -> tuple[float, float]:
        """The (feed, vertical) drift since the tare to subtract from the reading (N): 0 until the
        reference window has closed, within ±``clamp_n(t_s)``; frozen once off."""
        if self.state is DriftState.TRACKING:
            return self._tracked(t_s)
        if self.state is DriftState.OFF and self._frozen is not None:
            return self._frozen
        return (0.0, 0.0)
