"""How many bit-exact repeats make a force sensor frozen: derived from its resolution and noise.

**What it protects.** A frozen sensor (a stuck driver, a firmware that resends its last sample with a
new sequence number) reports a constant wrench while the true one changes: every force limit then acts
on a stale value. The monitor calls the sensor frozen when N new samples in a row repeat the one before
them on all six channels, bit for bit.

**Why a live sensor repeats.** Its samples are quantised to a resolution Δ. A channel whose true value
sits still (at rest, in free air: the case of positioning, insertion and the spin-up) and whose noise
σ is small against Δ lands in the same quantisation bin again and again. With the true value at an
offset u (in bins) from a bin's centre, one sample lands in bin k with probability

    P_k(u) = Φ((k + ½ − u)/s) − Φ((k − ½ − u)/s),   s = σ/Δ,

and N repeats in a row (N + 1 samples, each equal to the one before) are N + 1 samples in one bin:

    r_N(u) = Σ_k P_k(u)^(N+1).

(Not q(u)^N with q = Σ_k P_k² the chance of one repeat: successive repeats are not independent, a
channel that repeated is known to sit in its likely bin. Near a bin's centre r_N ≈ P_0^(N+1) ≈
q^((N+1)/2), so q^N squares the true chance and asks for half the samples: the former derivation's
N = 271 kept a 0.01 N sensor at about 10⁻² false trips per run, not 10⁻⁴.) At s = 0.16 (0.01 N on
1/16 N, issue 15's quieter sensor) P_0 reaches 0.998 at a bin's centre; at s = 0.32 (the stated
0.02 N) 0.88.

**N.** The channels' offsets against the grid are arbitrary (a tare offset, a bias, the tool's weight),
so they are taken as independent and uniform over a bin. Then the chance that some window of N repeats
within M samples at rest shows on all six channels is at most M · (E_u[r_N(u)])⁶ (a union bound over the
windows' starts; M · (E_u r_N)⁶ is the expected number of such windows, which
``tests/safety/unit/test_safety_frozen.py`` checks against a simulated quantised sensor). N is the
smallest integer that keeps this below ``NUISANCE_PROBABILITY`` for a sensor as quiet as
``QUIETEST_NOISE_FRACTION`` of its stated noise, with M = ``REST_S`` × the sample rate. Defaults (stated
0.02 N on 1/16 N, so s = 0.16 at the quietest; 200 Hz, M = 12,000): N = 540 (2.7 s): 2·10⁻⁴ at N = 500,
10⁻⁴ at 540, 10⁻² at the former 271; the value is ``monitor.FROZEN_SAMPLES``. Below s ≈ 0.157 (a
quietest 0.0098 N on 1/16 N) no N within ``MAX_FROZEN_S`` separates a live sensor at rest from a frozen
one; N is then capped, and the cross-check against the arm's estimate (``safety.plausibility``) is what
catches a frozen reading whose truth moves. A channel whose true value sits exactly on a bin's centre (a
torque that reads exactly 0) repeats more often than the uniform offset assumes: one such channel among
the six raises the 0.01 N sensor's chance at N = 540 to about 8·10⁻⁴ per run.

**What N costs.** A frozen sensor is called frozen N sample periods after it froze. Meanwhile the
cross-check sees any hidden change beyond its tolerance (5.3 N by default) within its window, and the
kinematic dura floor and the travel limits bound the cutter's vertical motion whatever the sensor
reads; so a freeze is caught within N periods, and what it can hide until then is bounded by them.
"""

from __future__ import annotations

import math
from functools import lru_cache

SIX_CHANNELS = 6

QUIETEST_NOISE_FRACTION = 0.5
"""The quietest live sensor the frozen test must not mistake for a frozen one, as a fraction of the
stated noise: issue 15's envelope goes down to 0.01 N against the stated 0.02 N."""

NUISANCE_PROBABILITY = 1e-4
"""The most often a live sensor at rest may read as frozen, per run (once in 10,000 procedures)."""

REST_S = 60.0
"""The time a run's sensor spends at rest (free air: positioning, insertion, spin-up; a minute covers
them with room to spare)."""

MAX_FROZEN_S = 3.0
"""The longest N is allowed to be, in sensor time: a frozen sensor is called frozen within 3 s however
quiet the live sensor is said to be (below s ≈ 0.157 the cap decides, and the nuisance bound is not met:
docs/safety.md states the window). 3 s: the 0.01 N sensor's 540 samples at 200 Hz fit; what a freeze
hides meanwhile is bounded by the cross-check's window and the geometric limits (see the module)."""

MIN_FROZEN_SAMPLES = 5
"""The fewest repeats ever called frozen: a sensor whose noise is far above its resolution repeats all
six channels almost never, and 5 bit-exact repeats then say frozen with certainty."""

_QUADRATURE_POINTS = 200


def _phi(x: float) -> float:
    return 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))


def channel_repeat_probability(offset_bins: float, noise_bins: float) -> float:
    """q(u): the chance that two independent samples of a still channel land in the same bin, for a true
    value ``offset_bins`` from a bin's centre and noise of ``noise_bins`` bins (s = σ/Δ)."""
    reach = math.ceil(6.0 * noise_bins) + 2
    total = 0.0
    for k in range(-reach, reach + 1):
        p = _phi((k + 0.5 - offset_bins) / noise_bins) - _phi((k - 0.5 - offset_bins) / noise_bins)
        total += p * p
    return total


def bin_probabilities(offset_bins: float, noise_bins: float) -> tuple[float, ...]:
    """P_k(u) for the bins k within reach of a true value ``offset_bins`` from a bin's centre, noise of
    ``noise_bins`` bins (s = σ/Δ): the chance that one sample lands in bin k."""
    reach = math.ceil(6.0 * noise_bins) + 2
    return tuple(
        _phi((k + 0.5 - offset_bins) / noise_bins) - _phi((k - 0.5 - offset_bins) / noise_bins)
        for k in range(-reach, reach + 1)
    )


def channel_run_probability(offset_bins: float, noise_bins: float, repeats: int) -> float:
    """r_N(u): the chance that ``repeats`` + 1 samples of a still channel all land in one bin (N repeats
    in a row), for a true value ``offset_bins`` from a bin's centre and noise of ``noise_bins`` bins."""
    return sum(p ** (repeats + 1) for p in bin_probabilities(offset_bins, noise_bins))


def _mean_run(n: int, table: tuple[tuple[float, ...], ...]) -> float:
    """E_u[r_n(u)] over u uniform in a bin (midpoint quadrature on ``table``: P_k per offset)."""
    return sum(sum(p ** (n + 1) for p in probabilities) for probabilities in table) / len(table)


def nuisance_probability(noise_n: float, resolution_n: float, sample_rate_hz: float, repeats: int) -> float:
    """M · (E_u[r_N])⁶: the bound on a live sensor of noise std ``noise_n`` at rest reading as frozen
    after ``repeats`` repeats, per run (see the module; offsets uniform on the grid)."""
    s = noise_n / resolution_n
    table = _offset_table(s)
    return REST_S * sample_rate_hz * _mean_run(repeats, table) ** SIX_CHANNELS


def _offset_table(noise_bins: float) -> tuple[tuple[float, ...], ...]:
    points = _QUADRATURE_POINTS
    return tuple(bin_probabilities(-0.5 + (i + 0.5) / points, noise_bins) for i in range(points))


@lru_cache(maxsize=32)
def frozen_samples_for(noise_n: float, resolution_n: float, sample_rate_hz: float) -> int:
    """N: the repeats (after the first sample) that make the sensor frozen, for a stated noise std
    ``noise_n`` and resolution ``resolution_n`` (N; 0: not quantised) at ``sample_rate_hz``.

    The smallest N ≥ ``MIN_FROZEN_SAMPLES`` with M · (E_u[r_N])⁶ ≤ ``NUISANCE_PROBABILITY`` for
    σ = ``QUIETEST_NOISE_FRACTION`` · ``noise_n``, at most ``MAX_FROZEN_S`` × the rate (see the module).
    """
    for name, value in (("noise_n", noise_n), ("resolution_n", resolution_n)):
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{name} must be finite and ≥ 0, got {value!r}")
    if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0.0):
        raise ValueError(f"sample_rate_hz must be positive, got {sample_rate_hz!r}")
    most = max(MIN_FROZEN_SAMPLES, math.ceil(MAX_FROZEN_S * sample_rate_hz))
    if resolution_n == 0.0:
        return MIN_FROZEN_SAMPLES  # not quantised: a live channel never repeats bit for bit
    sigma_n = QUIETEST_NOISE_FRACTION * noise_n
    if sigma_n == 0.0:
        return most  # a noiseless live sensor at rest repeats for ever: only the cap can decide
    table = _offset_table(sigma_n / resolution_n)
    windows = REST_S * sample_rate_hz
    # The bound falls monotonically in n: bisect for the smallest n that meets it.
    if windows * _mean_run(most, table) ** SIX_CHANNELS > NUISANCE_PROBABILITY:
        return most
    low, high = MIN_FROZEN_SAMPLES, most
    while low < high:
        mid = (low + high) // 2
        if windows * _mean_run(mid, table) ** SIX_CHANNELS <= NUISANCE_PROBABILITY:
            high = mid
        else:
            low = mid + 1
    return low
