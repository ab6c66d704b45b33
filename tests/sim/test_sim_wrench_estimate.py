"""The simulated arm's own force estimate (DESIGN.md section 4): the second, independent force channel.

It reports the true force on the tool in the arm's base frame, with a seeded per-axis bias of std
``[arm] wrench_bias_n`` and per-axis noise of std ``[arm] wrench_noise_n``; injected sensor faults never
act on it, and its random draws come from its own stream, so the F/T sensor reads the same with it and
without it.
"""

from __future__ import annotations

import numpy as np
import pytest
from simrig import FEED_DIRECTION, IDEAL_SENSOR, make_rig, scenario

from drivers.sim.world import SimWorld


def _estimates(world: SimWorld, steps: int, dt_s: float = 0.005) -> np.ndarray:
    rows = []
    for _ in range(steps):
        world.step(dt_s)
        assert world.wrench_estimate is not None
        rows.append(world.wrench_estimate.force_n)
    return np.array(rows)


def test_an_idle_arm_reports_its_bias_plus_noise_in_the_base_frame() -> None:
    rig = make_rig(scenario=scenario(arm={"wrench_noise_n": 0.5, "wrench_bias_n": 1.0}))
    rows = _estimates(rig.world, 4000)
    state = rig.arm.read_state()
    assert state.external_force_n == tuple(rows[-1])
    # In free air the true force is 0: the mean is the bias, the spread the stated noise.
    assert np.std(rows, axis=0) == pytest.approx([0.5, 0.5, 0.5], rel=0.06)
    assert np.all(np.abs(np.mean(rows, axis=0)) < 4.5)


def test_the_bias_has_the_stated_spread_over_seeds() -> None:
    biases = []
    for seed in range(200):
        rig = make_rig(scenario=scenario(arm={"wrench_noise_n": 0.0, "wrench_bias_n": 2.0}), seed=seed)
        biases.append(_estimates(rig.world, 1)[0])
    assert np.std(biases, axis=0) == pytest.approx([2.0, 2.0, 2.0], rel=0.15)


def test_the_true_force_is_rotated_into_the_base_frame() -> None:
    rig = make_rig(scenario=scenario(arm={"wrench_noise_n": 0.0, "wrench_bias_n": 0.0}))
    estimate = rig.world.wrench_estimate
    assert estimate is not None
    estimate.update(-8.0, 2.0)
    x = np.asarray(FEED_DIRECTION, dtype=float) / np.linalg.norm(FEED_DIRECTION)
    assert np.allclose(estimate.force_n, -8.0 * x + np.array([0.0, 0.0, 2.0]))


def test_an_arm_without_an_estimate_reports_none() -> None:
    rig = make_rig(scenario=scenario(arm={"wrench_estimate": False}))
    rig.world.step(0.005)
    assert rig.world.wrench_estimate is None
    assert rig.arm.read_state().external_force_n is None


def test_sensor_faults_act_on_the_force_sensor_only() -> None:
    faults = [{"kind": "sensor_bias", "phase": "milling", "magnitude": 10.0}]
    biased, honest = (make_rig(scenario=scenario(sensor=IDEAL_SENSOR, faults=f)) for f in (faults, []))
    for rig in (biased, honest):
        rig.world.enter_phase("milling", 0.0)
    rows = [_estimates(rig.world, 10) for rig in (biased, honest)]
    a, b = biased.sensor.read(), honest.sensor.read()
    assert a is not None and b is not None and a.fx_n - b.fx_n == pytest.approx(10.0)
    assert np.array_equal(rows[0], rows[1])


def test_the_estimate_leaves_the_worlds_other_draws_unchanged() -> None:
    with_it, without = (
        make_rig(scenario=scenario(arm={"wrench_estimate": flag}), seed=7) for flag in (True, False)
    )
    for _ in range(500):
        with_it.world.step(0.005)
        without.world.step(0.005)
    a, b = with_it.sensor.read(), without.sensor.read()
    assert a is not None and b is not None
    assert (a.fx_n, a.fy_n, a.fz_n, a.tx_nm) == (b.fx_n, b.fy_n, b.fz_n, b.tx_nm)
