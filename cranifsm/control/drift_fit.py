"""The F/T drift since the tare as a fitted line, one force axis (``cranifsm.control.drift``).

The difference d = F_ft − F_arm of the two channels (path frame, one axis) holds no true force. What
it holds, after the tare at t = 0:

    d(u) = b + ρ·u + κ·x(u) + n(u)                                                          (1)

b the arm's bias less the tare's error (constant), ρ the F/T's drift rate, u = t − t_tare, x the other
axis' F/T reading (|F_feed| for the vertical axis, the vertical reading for the feed axis) and κ what
the sensor's residual tilt reads of it that the arm does not (the calibration's up to 0.2°: 0.0035 of
|F_feed| read as vertical force), n white noise of std σ_d (≈ 0.5 N per pair, the arm's). The drift
since the tare is ρ·u; κ·x is no drift (the contact estimate's k̂ holds it, ``control.contact``).

Least squares over every pair since the tare, with a prior on ρ only: ρ ~ N(0, σ_ρ0²), σ_ρ0 =
ρ_max/√3 (a rate anywhere within the sensor's rating ±ρ_max), and a weak one on κ (σ_κ0 =
``TILT_PRIOR``, three times the tilt's bound) so that it is determined before x has varied. In the
data's units the priors add σ_d²/σ_ρ0² and σ_d²/σ_κ0² to the diagonal of the normal equations (b is
free). The posterior mean ρ̂ is the least-squares slope shrunk toward 0 by its own uncertainty: with u
spanning T since the tare at r pairs/s the slope's variance is 12σ_d²/(r·T³), so

    Var(ρ̂·T) = T² / (1/σ_ρ0² + r·T³/(12·σ_d²))                                              (2)

0.017 N at T = 10 s, 0.021 N at 30 s, 0.016 N at 60 s and 0.013 N at 90 s (σ_d 0.5 N, 200 pairs/s,
ρ_max 0.2 N/min); ``line_error_n``. An exponential average against a reference taken at the tare
(the observer before this fit) carries both its own noise and the reference's, each σ_d/√(2rτ) and
σ_d/√(rT), 0.028 N root-sum-square at every time, and a lag ρ(τ + T/2).

**Free air.** Where the sensor is known to touch nothing (the insertion's descent in the burr hole,
above where the dura can be), its tared reading is the drift itself, without the arm's noise:

    z(u) = e + ρ·u + n_a(u)                                                                 (3)

e the tare's own error (free: eliminated with the rows' own mean), n_a the F/T's noise and
quantisation. The drift since the tare is then ê + ρ̂·u (``offset_n``). Each row weighs
σ_d²/(σ_a² + N_a·b_q²) of an arm pair, N_a the free-air rows so far:

- σ_a² is the larger of the stated σ_ft² + q²/12 and the rows' own scatter about their line (from
  ``AIR_SCATTER_ROWS`` rows on): a sensor noisier than stated (the envelope's 0.08 N against the
  stated 0.02 N) would otherwise count nine times what it knows;
- b_q is the quantiser's bias bound (``quantiser_bias_n``) at the smaller of the stated noise and that
  scatter: a quiet sensor sits on one quantisation level for seconds, and its mean does not average
  below b_q however many readings it has (envelope goat seed 1016, 0.010 N against the stated 0.02 N:
  b_q 0.012 N, not 0.0026 N). The N_a·b_q² term keeps the rows' total weight under σ_d²/b_q².

Over a 10 s descent at 200 samples/s with σ_a 0.03 N this pins ρ to about 0.01 N/min, where the arm's
pairs take a minute (eq. 2): the shrinkage toward 0 that (2) applies early, which left a sensor
drifting at the rated rate 0.02–0.04 N under-corrected at the start of milling, is gone.

Pure: sums in, an estimate out; no I/O, no clock reads.
"""

from __future__ import annotations

import math

AIR_SCATTER_ROWS = 20
"""The free-air rows' scatter about their own line replaces the stated noise in b_q from this many on."""

TILT_PRIOR = 0.01
"""σ_κ0: the prior std of κ, three times the calibration's 0.2° tilt (sin 0.2° = 0.0035)."""


def quantiser_bias_n(noise_n: float, resolution_n: float) -> float:
    """The bound on a quantised reading's mean error at one true force (N): (q/π)·exp(−2π²σ²/q²), the
    first harmonic of a quantiser's error averaged over Gaussian noise σ (q the step). It does not
    average out over samples of one force: 0.0026 N for σ 0.02 N on a 1/16 N step, 0.012 N at 0.01 N,
    under 1e-5 N from 0.05 N."""
    if not (resolution_n > 0.0):
        return 0.0
    ratio = noise_n / resolution_n
    return (resolution_n / math.pi) * math.exp(-2.0 * math.pi * math.pi * ratio * ratio)


def line_error_n(elapsed_s: float, noise_n: float, pair_rate_hz: float, prior_rate_n_s: float) -> float:
    """√ of eq. (2): the std of ρ̂·T at T = ``elapsed_s`` after the tare (N), ignoring κ;
    ``prior_rate_n_s`` σ_ρ0 (> 0; inf for none)."""
    if not elapsed_s > 0.0:
        return 0.0
    information = elapsed_s**3 * pair_rate_hz / (12.0 * noise_n * noise_n)
    prior = 1.0 / (prior_rate_n_s * prior_rate_n_s)  # inf: no prior (0)
    return elapsed_s / math.sqrt(prior + information)


class DriftLine:
    """Eq. (1) fitted with its priors over the pairs added since ``clear``; ``rate_n_s()`` is ρ̂."""

    __slots__ = (
        "_air_n",
        "_air_noise_n",
        "_air_resolution_n",
        "_air_su",
        "_air_suu",
        "_air_suz",
        "_air_sz",
        "_air_szz",
        "_air_variance",
        "_n",
        "_ridge_kappa",
        "_ridge_rate",
        "_sd",
        "_su",
        "_sud",
        "_suu",
        "_sux",
        "_sx",
        "_sxd",
        "_sxx",
        "_variance",
    )

    def __init__(
        self,
        noise_n: float,
        prior_rate_n_s: float,
        air_noise_n: float = math.inf,
        air_resolution_n: float = 0.0,
        stated_noise_n: float = 0.0,
    ) -> None:
        """``noise_n`` σ_d, ``prior_rate_n_s`` σ_ρ0; of the free-air rows (eq. 3): ``air_noise_n`` σ_a
        (inf: they carry no weight), ``air_resolution_n`` the F/T's step q and ``stated_noise_n`` its
        stated noise (b_q's σ until the rows tell their own)."""
        variance = noise_n * noise_n
        if not prior_rate_n_s > 0.0:
            raise ValueError(f"prior_rate_n_s must be positive (inf: no prior), got {prior_rate_n_s!r}")
        if not (air_noise_n > 0.0 and air_resolution_n >= 0.0 and stated_noise_n >= 0.0):
            raise ValueError(
                f"air_noise_n must be positive, air_resolution_n and stated_noise_n ≥ 0, got "
                f"{air_noise_n!r}, {air_resolution_n!r}, {stated_noise_n!r}"
            )
        self._variance = variance
        self._ridge_rate = variance / (prior_rate_n_s * prior_rate_n_s)
        self._ridge_kappa = variance / (TILT_PRIOR * TILT_PRIOR)
        # Free-air rows in the arm pairs' units: each weighs σ_d² / (σ_a² + N_a·b_q²).
        self._air_variance = air_noise_n * air_noise_n / variance
        self._air_resolution_n = air_resolution_n
        self._air_noise_n = stated_noise_n
        self.clear()

    def clear(self) -> None:
        self._n = 0
        self._su = self._sx = self._sd = 0.0
        self._suu = self._sux = self._sxx = self._sud = self._sxd = 0.0
        self._air_n = 0
        self._air_su = self._air_suu = self._air_sz = self._air_suz = self._air_szz = 0.0

    @property
    def air_count(self) -> int:
        """The free-air rows added since ``clear``."""
        return self._air_n

    def add_free_air(self, u_s: float, z_n: float) -> None:
        """One tared reading ``z_n`` at ``u_s`` after the tare, taken touching nothing (eq. 3)."""
        self._air_n += 1
        self._air_su += u_s
        self._air_suu += u_s * u_s
        self._air_sz += z_n
        self._air_suz += u_s * z_n
        self._air_szz += z_n * z_n

    def air_scatter_n(self) -> float:
        """The free-air rows' std about their own least-squares line (N); inf below
        ``AIR_SCATTER_ROWS`` rows."""
        na = self._air_n
        if na < AIR_SCATTER_ROWS:
            return math.inf
        su, sz = self._air_su, self._air_sz
        suu = self._air_suu - su * su / na
        suz = self._air_suz - su * sz / na
        szz = self._air_szz - sz * sz / na
        residual = szz - (suz * suz / suu if suu > 0.0 else 0.0)
        return math.sqrt(max(residual, 0.0) / (na - 2))

    def air_bias_n(self) -> float:
        """b_q: the quantiser's bias bound at the smaller of the stated noise and the rows' scatter."""
        return quantiser_bias_n(min(self._air_noise_n, self.air_scatter_n()), self._air_resolution_n)

    def _air_weight(self) -> float:
        bias = self.air_bias_n()
        scatter = self.air_scatter_n()
        # A sensor noisier than its statement (its rows scatter more): each row is worth that much less.
        variance = self._air_variance
        if math.isfinite(scatter):
            variance = max(variance, scatter * scatter / self._variance)
        return 1.0 / (variance + self._air_n * bias * bias / self._variance)

    @property
    def count(self) -> int:
        return self._n

    def add(self, u_s: float, x_n: float, d_n: float) -> None:
        """One pair's difference ``d_n`` at ``u_s`` after the tare, with the other axis' reading ``x_n``."""
        self._n += 1
        self._su += u_s
        self._sx += x_n
        self._sd += d_n
        self._suu += u_s * u_s
        self._sux += u_s * x_n
        self._sxx += x_n * x_n
        self._sud += u_s * d_n
        self._sxd += x_n * d_n

    def rate_n_s(self) -> float:
        """ρ̂ (N/s): the posterior mean of eq. (1)'s slope with the free-air rows of (3), b and e
        eliminated (centred sums); 0 with fewer than two rows of either kind."""
        n, na = self._n, self._air_n
        a = self._ridge_rate
        c = self._ridge_kappa
        bb = gu = gx = 0.0
        if n >= 2:
            mu, mx, md = self._su / n, self._sx / n, self._sd / n
            a += self._suu - n * mu * mu
            c += self._sxx - n * mx * mx
            bb = self._sux - n * mu * mx
            gu = self._sud - n * mu * md
            gx = self._sxd - n * mx * md
        elif na < 2:
            return 0.0
        if na >= 2:
            w = self._air_weight()
            ma = self._air_su / na
            a += w * (self._air_suu - na * ma * ma)
            gu += w * (self._air_suz - ma * self._air_sz)
        det = a * c - bb * bb
        if not det > 0.0:
            return 0.0
        return (c * gu - bb * gx) / det

    def offset_n(self, u_s: float) -> float:
        """The drift ``u_s`` after the tare (N): ê + ρ̂·u with ê from the free-air rows (eq. 3), or ρ̂·u
        without them (e unseen: the tare taken as exact)."""
        rate = self.rate_n_s()
        na = self._air_n
        if na < 2:
            return rate * u_s
        return (self._air_sz - rate * self._air_su) / na + rate * u_s
