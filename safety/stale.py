"""The staleness bound: how old the newest force sample may be before the sensor is stale
(``sensor_stale``), as a time from the physics the overrun policy protects (``safety.overrun``).

What a stale sample risks is what a loop gap risks. While no new sample arrives the loop goes on
commanding, but blind: every command is computed from a force that is one tick older, and the gate
lets through at most the feed-velocity limit v. If the cutter stops cutting as the samples stop (a
hard spot, a stalled spindle), the feed force climbs at k·v unseen, and the longest the arm may go on
so is the gap limit

    G = (F_lim − F_set) / (k · v) / GAP_SAFETY_FACTOR

(``safety.overrun.unsafe_gap_s``: 40 ms dog, 30 ms goat, 30 ms without a profile; a profile's
``[limits] loop_gap_limit_ms`` tightens it, and the bound below follows it).

The blind time of a stale sample. A tick that finds the newest sample ``age`` old acts on a force
measured L + age ago: L is the sensor's stated latency (``ChannelAccuracy.ft_latency_s``), the age
the sample already had when it arrived. The check runs once a tick and the age is counted in whole
ticks, so the age passes a bound A by up to one loop period T before a tick finds it; that tick trips
and the gate holds the arm before anything is written. Up to the hold the loop was blind for at most
L + A + T. Setting that to the gap limit:

    A = G − L − T                                                     (stale_limit_s)

dog at 200 Hz: 40 − 5 − 5 = 30 ms; goat and no profile: 20 ms; at 1 kHz (the sensor's latency still
5 ms): 34 and 24 ms. The count it replaces (3 sensor periods) was 15 ms at 200 Hz and 3 ms at 1 kHz.

The whole gap limit, not a share of it, for three reasons:

1. The gap limit's factor 5 is for bone twice as stiff as k and for the reaction that follows the
   blind time (2.5: the latency to see the breach, the tick that sees it, the arm's deceleration). A
   stale trip is its own stop: nothing has to be seen first, so of that reaction only the arm's
   deceleration follows it. The latency and the tick are counted inside G here, so a stale sample at
   its bound is blind for G in all, shorter than a loop gap at its limit (which follows a sample up to
   L + one sensor period old and is then blind for G more).
2. A loop gap that coincides with a stale sample is seen as one when no sample arrives in the gap:
   the age is counted in ticks, the ticks the gap skipped included, so the sum is held to this bound.
   When samples do arrive during the gap (the sensor alive, the loop stalled), the gap's command was
   computed from a sample up to A old: two faults at once, each within its bound, blind for up to
   L + A + G = 2G − T. With the reaction after it (L + one sensor period + T + τ_a/a, 40 ms at 200 Hz)
   that stays within the time the force needs to reach its limit at the stiffness k (5 G: dog 200 ms,
   against 75 + 40), not within the factor's twice-as-stiff bone. The monitor bounds each fault, as it
   does everywhere, and does not sum independent ones.
3. A share would make a real sensor unusable: half of it leaves the goat 5 ms at 200 Hz, one sample, so
   that every datagram lost on a loopback link would abort the procedure.

The bound is refused (``StaleLimitError``) when it is shorter than one sensor period: the newest sample
is up to a period old between two samples, so such a bound trips in normal operation; the sensor is
then too slow for the gap limit (a 50 Hz sensor under the dog's 40 ms: 40 − 5 − 20 = 15 ms < 20 ms).

Pure functions: no I/O, no clock.
"""

from __future__ import annotations

import math


class StaleLimitError(ValueError):
    """No staleness bound of at least one sensor period fits in the gap limit: the sensor is too slow
    (or too late) for the set-up's gap limit."""


def stale_limit_s(
    gap_limit_s: float, sensor_latency_s: float, loop_period_s: float, sensor_period_s: float
) -> float:
    """The longest age of the newest force sample that is not ``sensor_stale`` (s):
    ``gap_limit_s − sensor_latency_s − loop_period_s`` (module docstring). Raises ``StaleLimitError``
    when an input is not finite, a period is not positive or the latency is negative, or when the
    bound is shorter than ``sensor_period_s``."""
    values = (gap_limit_s, sensor_latency_s, loop_period_s, sensor_period_s)
    if not (all(map(math.isfinite, values)) and loop_period_s > 0.0 and sensor_period_s > 0.0):
        raise StaleLimitError(f"no staleness bound from {values!r}: finite values and positive periods")
    if sensor_latency_s < 0.0:
        raise StaleLimitError(f"a sensor latency must be ≥ 0, got {sensor_latency_s!r} s")
    # Rounded to the nanosecond: 30 − 5 − 5 ms is 0.019999999999999997 in binary, and the loop counts
    # the age in whole periods (4 × 0.005 = 0.02), which must compare equal to a bound of whole periods.
    limit_s = round(gap_limit_s - sensor_latency_s - loop_period_s, 9)
    if limit_s < round(sensor_period_s, 9):
        raise StaleLimitError(
            f"the staleness bound {limit_s * 1000:.1f} ms (the {gap_limit_s * 1000:.1f} ms gap limit less "
            f"the sensor's {sensor_latency_s * 1000:.1f} ms latency and the {loop_period_s * 1000:.1f} ms "
            f"loop period) is shorter than the sensor's {sensor_period_s * 1000:.1f} ms period: the sensor "
            "is too slow for the gap limit"
        )
    return limit_s


def is_stale(sample_age_s: float, limit_s: float, has_sample: bool) -> bool:
    """True when there is no sample at all, or the newest one is older than ``limit_s`` (a NaN age is
    stale)."""
    return not has_sample or not sample_age_s <= limit_s
