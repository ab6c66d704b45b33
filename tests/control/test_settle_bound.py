"""Why ``feed.settle_s`` ≤ 3 s cannot be met on a skull with a hard spot after the first 3 s of milling.

``settle_s`` (DESIGN.md section 5) is the time after which the *measured* error stays within 5 % for
good, so one excursion at a hard spot's edge late in the path sets it. These tests compute, with the
simulated world's own cutting law and lags (drivers/sim/physics.py: F* = −k·h·hard·v^a through a
0.15 s lag; the arm's 0.02 s velocity lag), how far the feed force leaves the set-point when the bone
turns 1.5× harder (the dog profile's default spot) under the *best possible* reaction: the instant the
reaction starts, the feed is commanded to stop until the arm's velocity has fallen to exactly the
velocity that restores the set-point in the harder bone, then held there (a bang-bang with perfect
knowledge of the new hardness, which no controller has).

- With preview (reaction at the edge itself) the excursion stays inside 5 %: the arm and the bone could
  follow, the limit is information.
- A force-feedback controller learns of the edge from the force. The 200 Hz sensor's samples arrive one
  tick late (``latency_ticks`` = 1); confirming a change against the sample noise takes at least two
  samples (a single sample's rise, ~0.08 N at 5 ms, is within three standard deviations of the measured
  noise, ~0.05 N with cutting noise), so the reaction starts 15 ms after the edge at the earliest, and the
  force is then already past 5 %. Even reacting on the very first sample (10 ms) leaves almost no margin.
"""

from __future__ import annotations

import pytest

from drivers.sim.physics import cutting_force_target_n, lag_fraction
from drivers.world import ArmParams, CuttingParams, SensorParams

BAND = 0.05
HARDNESS = 1.5
FEED_MM_S = 0.1
THICKNESS_MM = 1.0
STEP_S = 1e-5
HORIZON_S = 0.5
TICK_S = 0.005


def peak_relative_excursion(reaction_s: float) -> float:
    """max (F − F0)/F0 after the edge at t = 0 for the ideal reaction starting at ``reaction_s``."""
    cut, arm = CuttingParams(), ArmParams()

    def target(v_mm_s: float, hardness: float) -> float:
        return -cutting_force_target_n(cut.k_n_per_mm, THICKNESS_MM, hardness, v_mm_s, cut.velocity_exponent)

    f0 = target(FEED_MM_S, 1.0)
    restore_mm_s = FEED_MM_S * (1.0 / HARDNESS) ** (1.0 / cut.velocity_exponent)
    v, force, peak, t = FEED_MM_S, f0, 0.0, 0.0
    arm_step, cut_step = lag_fraction(STEP_S, arm.time_constant_s), lag_fraction(STEP_S, cut.time_constant_s)
    while t < HORIZON_S:
        command = FEED_MM_S if t < reaction_s else (0.0 if v > restore_mm_s else restore_mm_s)
        v += (command - v) * arm_step
        force += (target(v, HARDNESS) - force) * cut_step
        peak = max(peak, (force - f0) / f0)
        t += STEP_S
    return peak


def test_the_world_has_the_lags_and_latency_this_bound_assumes() -> None:
    assert CuttingParams().time_constant_s == pytest.approx(0.15)
    assert ArmParams().time_constant_s == pytest.approx(0.02)
    assert SensorParams().latency_ticks == 1


def test_with_preview_the_ideal_reaction_stays_inside_the_band() -> None:
    assert peak_relative_excursion(0.0) < BAND


def test_reacting_after_two_samples_leaves_the_band() -> None:
    # Samples at 5 and 10 ms after the edge, the second seen one tick later: 15 ms.
    earliest_confirmed_s = 2 * TICK_S + SensorParams().latency_ticks * TICK_S
    assert peak_relative_excursion(earliest_confirmed_s) > BAND


def test_reacting_on_the_first_sample_leaves_almost_no_margin() -> None:
    first_sample_s = TICK_S + SensorParams().latency_ticks * TICK_S
    assert BAND - 0.01 < peak_relative_excursion(first_sample_s) < BAND
