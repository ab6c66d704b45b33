"""The simulated force sensor's hardware-profile options (``[force_sensor] rate_hz``, ``latency_s``):
they set the sample rate and latency, a scenario's own ``[sensor]`` values win, and a configuration
that changes nothing changes no sample."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import pytest

from drivers.errors import DriverConfigError
from drivers.registry import DriverSession
from drivers.sim import SimFamily
from drivers.world import Scenario, SensorParams


def _sensor_world(session: DriverSession, options: dict[str, Any], scenario: Scenario | None = None) -> Any:
    if scenario is not None:
        assert session.world is not None
        session = replace(session, world=replace(session.world, scenario=scenario))
    family = SimFamily(session)
    sensor = family.open("force_sensor", options)
    return family.world, sensor


def _samples(world: Any, sensor: Any, dt_s: float, steps: int) -> list[tuple[float, int, float]]:
    out = []
    for _ in range(steps):
        world.step(dt_s)
        s = sensor.read()
        out.append((s.t_s, s.sequence, s.fx_n))
    return out


def test_rate_and_latency_come_from_the_options(session: DriverSession) -> None:
    world, sensor = _sensor_world(session, {"rate_hz": 1000.0, "latency_s": 0.005})
    assert sensor.rate_hz == 1000.0
    assert world.sensor.period_s == pytest.approx(0.001)
    assert world.sensor._history.maxlen == 5 + 1  # 5 ms = 5 samples of latency, plus the newest
    samples = _samples(world, sensor, 0.001, 10)
    assert [round(t * 1000) for t, _, _ in samples] == list(range(1, 11))  # one sample per 1 ms step


def test_no_options_change_no_sample(session: DriverSession) -> None:
    plain_world, plain = _sensor_world(session, {})
    same_world, same = _sensor_world(session, {"rate_hz": 200.0, "latency_s": 0.005})
    assert same_world.sensor is not plain_world.sensor  # rebuilt ...
    assert _samples(plain_world, plain, 0.005, 50) == _samples(same_world, same, 0.005, 50)  # ... identically


def test_a_scenario_sets_its_own_sensor_values(session: DriverSession) -> None:
    scenario = Scenario(sensor=SensorParams(rate_hz=500.0, latency_ticks=2))
    world, sensor = _sensor_world(session, {"rate_hz": 1000.0, "latency_s": 0.005}, scenario)
    assert sensor.rate_hz == 500.0 and world.sensor._history.maxlen == 3
    only_rate = Scenario(sensor=SensorParams(rate_hz=500.0))
    world, sensor = _sensor_world(session, {"rate_hz": 1000.0, "latency_s": 0.006}, only_rate)
    assert sensor.rate_hz == 500.0 and world.sensor._history.maxlen == 3 + 1  # 6 ms at 500 Hz


@pytest.mark.parametrize(
    ("options", "key"),
    [
        ({"rate_hz": 0.0}, "force_sensor.rate_hz"),
        ({"rate_hz": "fast"}, "force_sensor.rate_hz"),
        ({"rate_hz": True}, "force_sensor.rate_hz"),
        ({"latency_s": -0.001}, "force_sensor.latency_s"),
        ({"latency_s": float("nan")}, "force_sensor.latency_s"),
        ({"latency_s": 1.0}, "force_sensor"),  # 200 samples: beyond MAX_LATENCY_TICKS
        ({"noise_n": 0.1}, "force_sensor.noise_n"),
    ],
)
def test_bad_options_are_a_config_error(session: DriverSession, options: dict[str, Any], key: str) -> None:
    with pytest.raises(DriverConfigError) as err:
        _sensor_world(session, options)
    assert err.value.key == key


def test_the_sensor_cannot_be_reconfigured_once_the_world_runs(session: DriverSession) -> None:
    world, _ = _sensor_world(session, {})
    world.step(0.005)
    with pytest.raises(ValueError, match="before the world's first step"):
        world.configure_sensor(1000.0, None)
