"""The simulated F/T sensor: sampling on the world's clock, latency, offsets, bias, drift, noise,
quantisation and overrange."""

from __future__ import annotations

import math
import statistics

import numpy as np
import pytest
from simrig import IDEAL_SENSOR, make_rig, scenario

from drivers.sim.faults import FaultSchedule
from drivers.sim.sensor import (
    SENSOR_BIAS_MAX_N,
    SENSOR_STATUS_OVERRANGE,
    TOOL_WEIGHT_FZ_N,
    SensorModel,
    quantise,
)
from drivers.types import WrenchSample
from drivers.world import SensorParams

NO_FAULTS = FaultSchedule([])
PERIOD_S = 0.005
AWAY = {"start_s_mm": -20.0, "start_height_mm": 50.0}  # far from the skull: no true force at all


def ideal_sensor(**params: float) -> SensorModel:
    settings: dict[str, float] = dict(IDEAL_SENSOR)
    settings.update(params)
    return SensorModel(
        SensorParams.model_validate(settings), np.random.default_rng(1), np.random.default_rng(2)
    )


def test_quantise_by_hand() -> None:
    assert quantise(0.03, 0.0625) == 0.0  # 0.48 counts
    assert quantise(0.04, 0.0625) == 0.0625  # 0.64 counts
    assert quantise(-0.1, 0.0625) == -0.125  # −1.6 counts
    assert quantise(0.1234, 0.0) == 0.1234


def test_latency_in_samples() -> None:
    sensor = ideal_sensor(latency_ticks=3)
    seen: list[float] = []
    for k in range(30):
        sensor.advance(k * PERIOD_S, 1.0 if k >= 10 else 0.0, 0.0, NO_FAULTS)
        assert sensor.latest is not None and sensor.latest.sequence == k + 1
        seen.append(sensor.latest.fx_n)
    offset = seen[0]  # the seeded bias
    steps = [k for k in range(30) if seen[k] - offset > 0.5]
    assert steps[0] == 13  # the true step at sample 10, reported 3 samples later
    assert all(seen[k] - offset == pytest.approx(1.0) for k in range(13, 30))


def test_samples_between_world_steps_interpolate() -> None:
    # The world steps 10 ms, the sensor samples every 5 ms; with one sample of latency the newest
    # sample (t = 10 ms) reports the true force at 5 ms, halfway between 0 and 2 N.
    sensor = ideal_sensor(latency_ticks=1)
    sensor.advance(0.0, 0.0, 0.0, NO_FAULTS)
    first = sensor.latest
    assert first is not None
    sensor.advance(0.010, 2.0, 0.0, NO_FAULTS)
    latest = sensor.latest
    assert latest is not None
    assert latest.sequence == first.sequence + 2
    assert latest.t_s == pytest.approx(0.010)
    assert latest.fx_n - first.fx_n == pytest.approx(1.0)


def test_world_latency_matches_ground_truth() -> None:
    latency = 2
    rig = make_rig(scenario=scenario(sensor={**IDEAL_SENSOR, "latency_ticks": latency}), start_s_mm=2.0)
    truths: list[float] = []
    samples: list[WrenchSample] = []
    for tick in range(120):
        truths.append(rig.world.truth().vertical_force_n)
        sample = rig.sensor.read()
        assert sample is not None
        samples.append(sample)
        if tick >= 20:
            rig.move(2.0, 1.0)  # rise through the dura into the sheath: the force changes every tick
        rig.step()
    offset = samples[10].fz_n - truths[10]
    assert offset == pytest.approx(TOOL_WEIGHT_FZ_N, abs=SENSOR_BIAS_MAX_N)
    for k in range(30, 120):
        assert samples[k].fz_n - offset == pytest.approx(truths[k - latency], abs=1e-9)
    assert any(abs(samples[k].fz_n - offset - truths[k - latency + 1]) > 1e-3 for k in range(30, 120))


def test_quantisation_of_samples() -> None:
    rig = make_rig(**AWAY)  # defaults: 0.02 N noise, 1/16 N resolution
    for _ in range(200):
        rig.step()
        s = rig.sensor.read()
        assert s is not None
        for force in (s.fx_n, s.fy_n, s.fz_n):
            assert force / 0.0625 == pytest.approx(round(force / 0.0625), abs=1e-9)
        for torque in (s.tx_nm, s.ty_nm, s.tz_nm):
            assert torque / 0.000125 == pytest.approx(round(torque / 0.000125), abs=1e-6)


def test_no_quantisation_at_zero_resolution() -> None:
    rig = make_rig(scenario=scenario(sensor={"resolution_n": 0.0}), **AWAY)
    values = []
    for _ in range(50):
        rig.step()
        s = rig.sensor.read()
        assert s is not None
        values.append(s.fx_n / 0.0625)
    assert any(abs(v - round(v)) > 1e-3 for v in values)


def test_noise_std() -> None:
    noise_n = 0.02
    n = 4000
    rig = make_rig(scenario=scenario(sensor={**IDEAL_SENSOR, "noise_n": noise_n}), **AWAY)
    fx, fy, fz = [], [], []
    for _ in range(n):
        rig.step()
        s = rig.sensor.read()
        assert s is not None
        fx.append(s.fx_n)
        fy.append(s.fy_n)
        fz.append(s.fz_n)
    # The sample std of n normal values has a standard error of σ/√(2n) = 1.1 % of σ: ±5 % is 4.5 SE.
    for values in (fx, fy, fz):
        assert statistics.stdev(values) == pytest.approx(noise_n, rel=0.05)


def test_drift_rate() -> None:
    # 6 N/min = 0.1 N/s per force axis, with a seeded sign.
    rig = make_rig(scenario=scenario(sensor={**IDEAL_SENSOR, "drift_n_per_min": 6.0}), **AWAY)
    first = rig.sensor.read()
    assert first is not None
    rig.run(10.0, lambda t: None)
    last = rig.sensor.read()
    assert last is not None and last.t_s == pytest.approx(10.0)
    for a, b in ((first.fx_n, last.fx_n), (first.fy_n, last.fy_n), (first.fz_n, last.fz_n)):
        assert abs(b - a) / 10.0 == pytest.approx(0.1, abs=1e-9)


def test_drift_signs_and_bias_are_seeded() -> None:
    signs = set()
    biases = set()
    for seed in range(12):
        rig = make_rig(scenario=scenario(sensor={**IDEAL_SENSOR, "drift_n_per_min": 6.0}), seed=seed, **AWAY)
        first = rig.sensor.read()
        assert first is not None
        assert abs(first.fx_n) <= SENSOR_BIAS_MAX_N and abs(first.fy_n) <= SENSOR_BIAS_MAX_N
        biases.add(first.fx_n)
        rig.run(1.0, lambda t: None)
        last = rig.sensor.read()
        assert last is not None
        signs.add(math.copysign(1.0, last.fx_n - first.fx_n))
    assert signs == {-1.0, 1.0}
    assert len(biases) == 12


def test_tool_weight_offset() -> None:
    # 0.5 kg · 9.80665 m/s² = 4.903 N down; the seeded bias (uniform ±0.5 N, std 0.29 N) averages out
    # over 40 seeds to within ±0.046 N (1 SE): ±0.15 N is 3 SE.
    fz = []
    for seed in range(40):
        rig = make_rig(scenario=scenario(sensor=IDEAL_SENSOR), seed=seed, **AWAY)
        s = rig.sensor.read()
        assert s is not None
        assert -4.903 - 0.5 <= s.fz_n <= -4.903 + 0.5
        fz.append(s.fz_n)
    assert statistics.fmean(fz) == pytest.approx(-4.903, abs=0.15)


@pytest.mark.parametrize("loop_rate_hz", [200.0, 1000.0])
def test_sample_rate_independent_of_loop_rate(loop_rate_hz: float) -> None:
    rig = make_rig(loop_rate_hz=loop_rate_hz, **AWAY)
    assert rig.sensor.rate_hz == 200.0
    first = rig.sensor.read()
    assert first is not None and first.t_s == 0.0
    previous = first
    new_samples = 0
    for _ in range(round(loop_rate_hz)):  # one second of world time
        rig.step()
        s = rig.sensor.read()
        assert s is not None
        if s is previous:
            continue
        assert s.sequence == previous.sequence + 1
        assert s.t_s - previous.t_s == pytest.approx(PERIOD_S)
        new_samples += 1
        previous = s
    assert new_samples == 200
    assert previous.t_s == pytest.approx(1.0)


def test_overrange_when_a_force_exceeds_the_range() -> None:
    # Driven 1 mm into uncut bone from above: 200 N/mm · 1 mm = 200 N > 150 N.
    rig = make_rig(start_s_mm=3.0, start_height_mm=4.5)
    assert rig.world.truth().vertical_force_n == pytest.approx(200.0, abs=1e-6)
    s = rig.sensor.read()
    assert s is not None and s.overrange and s.status & SENSOR_STATUS_OVERRANGE
    quiet = make_rig(**AWAY).sensor.read()
    assert quiet is not None and not quiet.overrange and quiet.status == 0
