"""The frozen-sensor count derived from the sensor's resolution and noise (``safety.frozen``), and the
monitor using it: a quieter live sensor than stated (issue 15: 0.01 N) must not read as frozen at
rest, a frozen one must still be caught. These tests import only ``safety`` and numpy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from safety_unit_rig import MonitorRig

from safety.codes import FaultCode
from safety.frozen import (
    MAX_FROZEN_S,
    MIN_FROZEN_SAMPLES,
    QUIETEST_NOISE_FRACTION,
    channel_repeat_probability,
    channel_run_probability,
    frozen_samples_for,
    nuisance_probability,
)
from safety.monitor import FROZEN_SAMPLES, MonitorConfig, MonitorInputs, SafetyMonitor
from safety.plausibility import ChannelAccuracy

RESOLUTION_N = 1.0 / 16.0
RATE_HZ = 200.0


def test_a_channel_near_its_bins_centre_repeats_almost_always_when_quiet() -> None:
    """s = σ/Δ = 0.16 (0.01 N on 1/16 N): q = 0.996 at a bin's centre; at s = 0.32 (0.02 N) 0.78."""
    assert channel_repeat_probability(0.0, 0.16) == pytest.approx(0.9964, abs=1e-4)
    assert channel_repeat_probability(0.0, 0.32) == pytest.approx(0.7846, abs=1e-3)
    assert channel_repeat_probability(0.5, 0.16) < 0.6  # on a bin's edge half the samples cross it


def test_n_repeats_are_n_plus_one_samples_in_one_bin_not_n_independent_repeats() -> None:
    """r_N = Σ P_k^(N+1): at a bin's centre (s = 0.16) P_0 = 0.99822, so 100 repeats happen with
    probability 0.84, where q^100 (the former formula) says 0.70."""
    assert channel_run_probability(0.0, 0.16, 0) == pytest.approx(1.0)
    assert channel_run_probability(0.0, 0.16, 1) == pytest.approx(channel_repeat_probability(0.0, 0.16))
    assert channel_run_probability(0.0, 0.16, 100) == pytest.approx(0.99822**101, rel=1e-3)
    assert channel_repeat_probability(0.0, 0.16) ** 100 < 0.71


def all_six_windows(values: np.ndarray, repeats: int) -> np.ndarray:
    """Per run (first axis): how many windows of ``repeats`` repeats in a row on all six channels (a
    window per start: the count the union bound sums)."""
    same = np.all(values[:, 1:] == values[:, :-1], axis=2)
    counts = np.cumsum(np.concatenate((np.zeros((same.shape[0], 1)), same), axis=1), axis=1)
    return np.sum(counts[:, repeats:] - counts[:, :-repeats] == repeats, axis=1)


def test_the_run_probability_is_what_a_simulated_quantised_sensor_shows() -> None:
    """200 runs of 2,000 samples, six channels at 0.25 bin from their centres, s = 0.16: the mean count
    of 8-repeat windows is (M − N)·Π r_N(u) within 4 standard errors (measured 74.0 against 74.3);
    the former q^N formula predicts 7.0, ten times too few."""
    rng = np.random.default_rng(1715)
    s, repeats, samples, runs = 0.16, 8, 2000, 200
    offsets = np.full(6, 0.25)
    counts = all_six_windows(np.round(offsets + rng.normal(0.0, s, (runs, samples, 6))), repeats)
    predicted = (samples - repeats) * math.prod(channel_run_probability(u, s, repeats) for u in offsets)
    former = (samples - repeats) * math.prod(channel_repeat_probability(u, s) ** repeats for u in offsets)
    standard_error = float(np.std(counts)) / math.sqrt(runs)
    assert abs(float(np.mean(counts)) - predicted) <= 4.0 * standard_error
    assert former < predicted / 5.0


def test_the_mean_over_uniform_offsets_is_what_a_simulated_quiet_channel_shows() -> None:
    """E_u[r_N], the factor the bound raises to the sixth power (six independent channels, checked
    above): one quiet channel (0.01 N on 1/16 N) at 400 offsets spread evenly over a bin, 2,000
    samples each; the mean count of 60-repeat windows is (M − N)·E_u[r_N] within 4 standard errors,
    and the former E_u[q^N] is 30 % short of it (measured 498 predicted, 349 by q^N)."""
    rng = np.random.default_rng(1716)
    s, repeats, samples, runs = 0.01 / RESOLUTION_N, 60, 2000, 400
    offsets = -0.5 + (np.arange(runs) + 0.5) / runs
    raw = offsets[:, None, None] + rng.normal(0.0, s, (runs, samples, 1))
    counts = all_six_windows(np.round(raw), repeats)
    windows = samples - repeats
    predicted = windows * float(np.mean([channel_run_probability(u, s, repeats) for u in offsets]))
    former = windows * float(np.mean([channel_repeat_probability(u, s) ** repeats for u in offsets]))
    standard_error = float(np.std(counts)) / math.sqrt(runs)
    assert abs(float(np.mean(counts)) - predicted) <= 4.0 * standard_error
    assert former < 0.75 * predicted


def test_the_default_count_is_derived_from_the_stated_accuracy() -> None:
    stated = ChannelAccuracy()
    assert frozen_samples_for(stated.ft_noise_n, stated.ft_resolution_n, RATE_HZ) == FROZEN_SAMPLES
    assert 500 < FROZEN_SAMPLES < MAX_FROZEN_S * RATE_HZ  # 540 at 200 Hz
    assert nuisance_probability(0.01, RESOLUTION_N, RATE_HZ, FROZEN_SAMPLES) <= 1e-4
    assert nuisance_probability(0.01, RESOLUTION_N, RATE_HZ, FROZEN_SAMPLES - 1) > 1e-4
    assert nuisance_probability(0.01, RESOLUTION_N, RATE_HZ, 271) > 5e-3  # the former count: ~10⁻²
    assert SafetyMonitor(MonitorConfig()).frozen_samples == FROZEN_SAMPLES
    assert SafetyMonitor(MonitorConfig(frozen_samples=7)).frozen_samples == 7


def test_a_noisier_or_unquantised_sensor_needs_fewer_repeats_and_a_noiseless_one_the_cap() -> None:
    assert frozen_samples_for(0.04, RESOLUTION_N, RATE_HZ) < FROZEN_SAMPLES
    assert frozen_samples_for(0.02, 0.0, RATE_HZ) == MIN_FROZEN_SAMPLES
    assert frozen_samples_for(0.0, RESOLUTION_N, RATE_HZ) == math.ceil(MAX_FROZEN_S * RATE_HZ)
    for bad in (math.nan, -0.1, math.inf):
        with pytest.raises(ValueError):
            frozen_samples_for(bad, RESOLUTION_N, RATE_HZ)


def longest_all_six_run(values: np.ndarray) -> int:
    """The longest run of consecutive samples equal to the one before on all six channels."""
    same = np.all(values[1:] == values[:-1], axis=1)
    breaks = np.flatnonzero(
        np.concatenate(([False], ~same, [False])) | np.r_[True, np.zeros(len(same), bool), True]
    )
    return int(np.max(np.diff(breaks)) - 1)


def test_a_quiet_live_sensor_at_rest_does_not_read_as_frozen_and_the_former_40_did() -> None:
    """400 simulated minutes of a live sensor as quiet as the derivation allows (0.01 N on 1/16 N),
    at rest, each 30 s with its six channels at fresh random offsets against the grid: no run of
    FROZEN_SAMPLES all-six repeats; the former fixed 40 is reached in several of them."""
    rng = np.random.default_rng(15)
    sigma = QUIETEST_NOISE_FRACTION * ChannelAccuracy().ft_noise_n
    samples = round(30 * RATE_HZ)
    longest = []
    for _ in range(800):
        offsets = rng.uniform(-0.5, 0.5, 6) * RESOLUTION_N
        raw = offsets + rng.normal(0.0, sigma, (samples, 6))
        longest.append(longest_all_six_run(np.round(raw / RESOLUTION_N)))
    assert max(longest) < FROZEN_SAMPLES
    assert sum(run >= 40 for run in longest) >= 3


def test_a_frozen_sensor_is_caught_after_the_derived_count() -> None:
    rig = MonitorRig()
    rig.check()
    rig.sensor = "frozen"
    period_s = rig.config.sensor_period_s
    rig.advance((FROZEN_SAMPLES - 1) * period_s)
    assert rig.monitor.latched is None
    rig.advance(period_s)
    assert rig.monitor.latched == FaultCode.SENSOR_STALE


def test_staleness_is_a_time_not_loop_ticks() -> None:
    """A 200 Hz sensor under a 1 kHz loop: an age of the bound (30 ms gap limit − 5 ms latency − 1 ms
    period = 24 ms, 24 loop ticks) is fine, a millisecond more is stale."""
    config = MonitorConfig(sensor_period_s=0.005, loop_period_s=0.001)
    base = dict(rig_inputs())
    for age_s, stale in ((0.024, False), (0.025, True)):
        verdict = SafetyMonitor(config).check(MonitorInputs(**{**base, "sample_age_s": age_s}))
        assert (verdict.latched == FaultCode.SENSOR_STALE) is stale, age_s


def rig_inputs() -> dict[str, object]:
    inputs = MonitorRig().inputs()
    return {name: getattr(inputs, name) for name in MonitorInputs.__dataclass_fields__}
