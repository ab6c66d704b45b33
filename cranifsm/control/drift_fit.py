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

Pure: sums in, an estimate out; no I/O, no clock reads.
"""

from __future__ import annotations

import math

TILT_PRIOR = 0.01
"""σ_κ0: the prior std of κ, three times the calibration's 0.2° tilt (sin 0.2° = 0.0035)."""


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
    )

    def __init__(self, noise_n: float, prior_rate_n_s: float) -> None:
        variance = noise_n * noise_n
        if not prior_rate_n_s > 0.0:
            raise ValueError(f"prior_rate_n_s must be positive (inf: no prior), got {prior_rate_n_s!r}")
        self._ridge_rate = variance / (prior_rate_n_s * prior_rate_n_s)
        self._ridge_kappa = variance / (TILT_PRIOR * TILT_PRIOR)
        self.clear()

    def clear(self) -> None:
        self._n = 0
        self._su = self._sx = self._sd = 0.0
        self._suu = self._sux = self._sxx = self._sud = self._sxd = 0.0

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
        """ρ̂ (N/s): the posterior mean of eq. (1)'s slope, b eliminated (centred sums); 0 without pairs."""
        n = self._n
        if n < 2:
            return 0.0
        mu, mx, md = self._su / n, self._sx / n, self._sd / n
        a = self._suu - n * mu * mu + self._ridge_rate
        c = self._sxx - n * mx * mx + self._ridge_kappa
        bb = self._sux - n * mu * mx
        gu = self._sud - n * mu * md
        gx = self._sxd - n * mx * md
        det = a * c - bb * bb
        if not det > 0.0:
            return 0.0
        return (c * gu - bb * gx) / det
