"""What makes the controllers' discrete-time parameters mean the same at any loop period.

The controllers were designed and tuned at 200 Hz, and some of their parameters are per tick: the
MFAC's λ, μ and ε (its output u is a feed displacement per tick), and the fuzzy PID's range of the
error change ΔF_total_e (N between two samples). A per-tick value means something else at 1 kHz: the
same λ would make the MFAC's integral action 25× stronger. Each such parameter is therefore given *at
the reference period* ``REFERENCE_PERIOD_S`` (one 200 Hz tick, 5 ms: the period the shipped values were
tuned at) and scaled at construction to the loop's period T by the power of T its unit carries (each
controller's docstring derives the power). At T = ``REFERENCE_PERIOD_S`` the ratio is exactly 1.0 (both
are the double nearest 0.005), so the scaled value is the given one, bit for bit, and a 200 Hz run
behaves exactly as before these parameters were made period-invariant.

Differences, rates of change, are taken over a fixed *time* window rather than one tick where the
sensor's quantisation would otherwise grow with the rate: a 1/16 N step between adjacent samples is
12.5 N/s at 200 Hz but 62.5 N/s at 1 kHz. ``CHANGE_WINDOW_S`` keeps it at 12.5 N/s.

Pure: arithmetic on periods only.
"""

from __future__ import annotations

import math

REFERENCE_PERIOD_S = 1.0 / 200.0
"""The period at which the per-tick parameters are given (s): the 200 Hz loop they were tuned at."""

CHANGE_WINDOW_S = REFERENCE_PERIOD_S
"""Rates of change of a measured force are taken over this window (s). Over 5 ms one quantisation
step of the sensor (1/16 N) is 12.5 N/s, an eighth of the fuzzy PID's ±100 N/s input range: a rate
over one 1 ms tick would put one step at 62.5 N/s and let the sensor's last bit drive the gains."""


def check_period(period_s: float) -> float:
    """``period_s`` as a float; ``ValueError`` unless it is positive and finite."""
    if not (math.isfinite(period_s) and period_s > 0.0):
        raise ValueError(f"period_s must be positive, got {period_s!r}")
    return float(period_s)


def reference_ratio(period_s: float) -> float:
    """T_ref / T (dimensionless): 1.0 exactly at 200 Hz, 5.0 at 1 kHz."""
    return REFERENCE_PERIOD_S / check_period(period_s)


def window_ticks(window_s: float, period_s: float) -> int:
    """The whole number of ticks nearest to ``window_s`` (at least one)."""
    return max(1, round(window_s / check_period(period_s)))
