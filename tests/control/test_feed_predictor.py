"""The feed loop's Smith predictor (``cranifsm.control.feed_predictor``): the phase margin it leaves at
``PREDICTOR_HEADROOM`` (3) times the plain loop's ceiling, what it predicts, and the loop it makes on the
feed plant of the simulated world's laws (a slow arm, a late sensor, the resolved-rate tracking, a hard
spot's two edges).

Why a predictor and not a phase lead: with a lead (1 + s·T)/(1 + s·T/α) on the measured force the
30° ceiling on the 0.05 s arm with a 15 ms sensor rises only 1.11/1.16/1.20× for α = 2/3/4 (T chosen
best, 0.03–0.035 s): the arm's resonance under the resolved rate takes back the gain the lead adds
(derived with ``feed_physics.feed_loop_phase_margin_deg`` times the lead; not kept in code).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from feedplant import TICK_S, VERTICAL_N, FeedPlant

from cranifsm.control import feed_physics
from cranifsm.control.base import ForceSetpoints
from cranifsm.control.feed_physics import RESOLVED_RATE_GAIN_PER_S, FeedLoopLags
from cranifsm.control.feed_predictor import (
    PREDICTOR_HEADROOM,
    FeedPredictor,
    predicted_loop_phase_margin_deg,
)
from cranifsm.control.hybrid import HybridController, HybridSettings
from drivers.world import ArmParams, SensorParams

KF = 0.02
KI = feed_physics.integral_gain_mm_s_per_n_s(4.0e7, -300.0, 1.0, TICK_S)
DOG_02 = ForceSetpoints(vertical_n=VERTICAL_N, feed_magnitude_n=10.0, vref_mm_s=0.2)


@pytest.mark.parametrize("arm_s", [0.01, 0.02, 0.035, 0.05])
@pytest.mark.parametrize("pipeline_ticks", [0, 2])
def test_the_predicted_loop_keeps_its_margin_at_its_headroom(arm_s: float, pipeline_ticks: int) -> None:
    """At ``PREDICTOR_HEADROOM`` (3×) the plain ceiling (the envelope's arms, the latest sensor, the
    arm fit's pipeline delays): the plain loop is unstable; the predicted loop with the exact model
    keeps > 35°, with the world's sensitivity 1.4× the model's > 25°, with 0.7× more than exact, with
    a sensor 15 ms earlier than designed for more than exact; at 2× the model's it is still stable."""
    lags = FeedLoopLags(arm_time_constant_s=arm_s, pipeline_delay_s=pipeline_ticks * TICK_S)
    ceiling = feed_physics.sensitivity_ceiling(KF, KI, lags)
    gain = PREDICTOR_HEADROOM * ceiling

    def margin(world_ratio: float, world: FeedLoopLags = lags, predicted: bool = True) -> float:
        return predicted_loop_phase_margin_deg(world_ratio * gain, KF, KI, world, gain, lags, predicted)

    plain_at_ceiling = predicted_loop_phase_margin_deg(ceiling, KF, KI, lags, ceiling, lags, False)
    assert plain_at_ceiling == pytest.approx(feed_physics.FEED_PHASE_MARGIN_DEG, abs=0.5)
    assert margin(1.0, predicted=False) < 0.0
    exact = margin(1.0)
    assert exact > 35.0
    assert margin(1.4) > 25.0
    assert margin(0.7) > exact
    early = FeedLoopLags(arm_s, sensor_latency_s=0.0, pipeline_delay_s=pipeline_ticks * TICK_S)
    assert margin(1.0, world=early) > exact
    assert margin(2.0) > 5.0


def test_the_prediction_is_the_force_without_the_arm_and_the_delay() -> None:
    """A feed step on the feed plant (0.05 s arm, 3 samples late, the resolved rate): the measured force
    plus the correction follows the force the cut would give if the arm followed at once and the sensor
    were not late (the cut's lag alone) several times more closely than the measured force does; with
    the feed held still the correction is 0."""
    plant = FeedPlant(
        ((0.0, 5.0), (50.0, 5.0)),
        arm=ArmParams(time_constant_s=0.05),
        sensor=SensorParams(latency_ticks=3, resolution_n=1.0e-6),  # no quantisation: the dynamics alone
        position_gain_per_s=RESOLVED_RATE_GAIN_PER_S,
    )
    lags = FeedLoopLags(arm_time_constant_s=0.05)
    predictor = FeedPredictor(TICK_S, 0.05, RESOLVED_RATE_GAIN_PER_S, lags.dead_time_s)
    for _ in range(800):  # settle at 0.1 mm/s
        plant.step(0.1)
        predictor.step(0.1)
    assert predictor.correction_n(40.0) == pytest.approx(0.0, abs=1e-9)
    before_n = -plant.force_n
    after_n = before_n * 1.2**plant.cutting.velocity_exponent  # the cutting law at 0.12 mm/s
    sensitivity = (after_n - before_n) / 0.02  # the secant: the law's curvature is not the test
    ideal, measured, predicted = before_n, [], []
    cut_step = 1.0 - math.exp(-TICK_S / feed_physics.CUT_LAG_S)
    for _ in range(200):  # a step to 0.12 mm/s
        correction = predictor.correction_n(sensitivity)
        sample = -plant.measure()
        measured.append(sample - ideal)
        predicted.append(sample + correction - ideal)
        plant.step(0.12)
        predictor.step(0.12)
        ideal += (after_n - ideal) * cut_step
    measured_err = float(np.sum(np.abs(measured)))
    predicted_err = float(np.sum(np.abs(predicted)))
    assert predicted_err < 0.3 * measured_err  # 0.24: the model holds 4 ticks of dead time, the plant 5


def spot_edges_rmse_pct(predictor: bool) -> tuple[float, float]:
    """Dog at 0.2 mm/s on a 4.2 mm skull with a 1.9× spot (envelope seed 1095's kind), the envelope's
    slowest arm (0.05 s, measured while positioning) and latest sensor (3 samples): true feed RMSE after
    the first 3 s, % of |F_d|, and the force's std over the last second (N, the loop settled or ringing)."""
    settings = HybridSettings(feed_predictor=predictor)
    controller = HybridController(settings, DOG_02, TICK_S)
    arm = ArmParams(time_constant_s=0.05)
    alpha = 1.0 - math.exp(-TICK_S / arm.time_constant_s)
    measured = 0.0
    for k in range(400):  # the arm moving as positioning moves it, for the lag's fit
        command = 0.2 * min(k * TICK_S / 0.5, 1.0)
        controller.observe_arm(k * TICK_S, (command,), (measured,))
        measured += alpha * (command - measured)
    plant = FeedPlant(
        ((0.0, 4.2), (10.0, 4.2)),
        hard_spots=((1.2, 2.0, 1.9),),
        arm=arm,
        sensor=SensorParams(latency_ticks=3),
        position_gain_per_s=RESOLVED_RATE_GAIN_PER_S,
    )
    t, errors, tail = 0.0, [], []
    while plant.s_mm < 3.0 and t < 60.0:
        out = controller.mill(t, plant.measure(), VERTICAL_N)
        plant.step(out.feed_velocity_mm_s)
        t += TICK_S
        if t >= 3.0:
            errors.append(-plant.force_n - DOG_02.feed_magnitude_n)
            tail.append(-plant.force_n)
    rmse = 100.0 * math.sqrt(float(np.mean(np.square(errors)))) / DOG_02.feed_magnitude_n
    return rmse, float(np.std(tail[-200:]))


def test_the_predicted_loop_rejects_a_spots_edges_faster_and_settles() -> None:
    plain_pct, _ = spot_edges_rmse_pct(predictor=False)
    predicted_pct, tail_std_n = spot_edges_rmse_pct(predictor=True)
    assert predicted_pct < 0.8 * plain_pct
    assert tail_std_n < 0.01  # settled after the spot (0.04 N plain), no ring at 3× its ceiling
