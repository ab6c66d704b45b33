"""The cutting noise in the feed loop (issue 15, the 0.2 mm/s feed tail): what part of it a controller
can remove at all, and the predicted loop's proportional gain at the cut's pole.

**What the tail is.** The worst feed run of main's 1,000-run envelope, seed 1201 at 0.2 mm/s (goat
3.81 %, dog 3.79 % true feed RMSE), is the cutting noise alone: the same world without it gives 0.22 %.
The noise is an output disturbance on the true force, band-limited (``noise_correlation_s`` θ = 0.3 s)
with a std of ``noise_fraction`` × |F| × v/0.2 mm/s: 1201 has the envelope's largest fraction (3 %), a
6 mm goat skull fed at V̂ = 1.64·V_ref (so 4.9 % of |F_d|), and over its 16 s window a draw 1.26× that
(6.2 %). The loop removed the slow part (below 10 rad/s, 75 % of the noise's variance, to < 5 %) and
amplified 15–30 rad/s by 1.3–1.6× in amplitude, where the slow arm's resonance √(K_p/τ_arm) lies (23
rad/s on its 0.037 s arm): 69 % of the error's variance sat there.

**The floor.** Whatever the controller, the force at t moves with commands sent a dead time T_d before
(the sensor's latency, the loop's delay, the command pipeline) computed from samples older still, so the
part of the noise that is unpredictable over T_d stays: for θ's band-limited noise at least
√(1 − e^(−2·T_d/θ)) of its std (0.43 at 1201's 30 ms, 0.37 at the design's 22.5 ms). Reaching it needs
the inverse of the arm's and the cut's lags, a gain that grows without bound with frequency (the
sensor's noise and quantisation fed to the arm); in the linear model an IMC controller with that inverse
rolled off by a third-order 10 ms filter leaves 0.53 (0.48 with 5 ms, at a gain of 2 mm/s per N at high
frequency). 1201's 3 % target (0.49 of its draw) lies between the floor and that controller's 0.53.

**What the controller left.** With the predictor the loop is the delay-free K(s)·S·C(s), K = K_f + K_I/s
the PI of the MFAC and (16), C = 1/(1 + s·τ_cut); the noise leaves it as |1 − T_0·A·e^(−s·T_d)|. The
paper's K_f puts K's zero at K_I/K_f = 15 rad/s, 2.2× above the cut's pole, which makes T_0 second order
with more phase lag where the arm's resonance and the dead time lag too. At the cut's pole
(``feed_predictor.proportional_gain_at_cut_pole``, K_f = τ_cut·K_I) the delay-free loop is a pure
integrator and T_0 first order; the noise's residual falls (1201's loop: 0.63 → 0.57 of its std in the
linear model), and the phase margins the predictor is held to rise, but at twice the model's
sensitivity on the fastest arms (``test_the_cut_pole_gain_rejects_more_noise_and_keeps_the_margins``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from feedplant import COMMAND_DELAY_TICKS, TICK_S, VERTICAL_N, FeedPlant

from cranifsm.control import feed_physics
from cranifsm.control.base import ForceSetpoints
from cranifsm.control.feed_physics import RESOLVED_RATE_GAIN_PER_S, FeedLoopLags
from cranifsm.control.feed_predictor import (
    PREDICTOR_HEADROOM,
    predicted_loop_phase_margin_deg,
    proportional_gain_at_cut_pole,
)
from cranifsm.control.hybrid import HybridController, HybridSettings
from drivers.world import ArmParams, CuttingParams, SensorParams

KF = 0.02
KI = feed_physics.integral_gain_mm_s_per_n_s(4.0e7, -300.0, 1.0, TICK_S)
GOAT_02 = ForceSetpoints(vertical_n=VERTICAL_N, feed_magnitude_n=15.0, vref_mm_s=0.2)
NOISE_CORRELATION_S = CuttingParams().noise_correlation_s
SEED_1201_ARM_S = 0.0374
SEED_1201_NOISE_FRACTION = 0.03
LOOP_DELAY_S = feed_physics.LOOP_DELAY_S
FREQUENCIES_RAD_S = np.linspace(0.01, math.pi / TICK_S, 100_000)


def dead_time_floor(dead_time_s: float, correlation_s: float = NOISE_CORRELATION_S) -> float:
    """√(1 − e^(−2·T_d/θ)): the std of band-limited noise (correlation θ) left unpredictable over T_d,
    a fraction of its own: no causal controller leaves less (module docstring)."""
    return math.sqrt(1.0 - math.exp(-2.0 * dead_time_s / correlation_s))


def noise_residual(
    kf: float, sensitivity_ratio: float, lags: FeedLoopLags, unmodelled_delay_s: float = 0.0
) -> tuple[float, float]:
    """The linear predicted loop's answer to the cutting noise, (residual std over the noise's, the
    largest |E(jω)|): E = 1/(1 + L), L = K·P/(1 + K·(M_0 − M)) as ``predicted_loop_phase_margin_deg``
    breaks it, the model exact, the gains at the predictor's headroom over the plain ceiling (the
    schedule puts them there on every bone), weighted by θ's spectrum 1/(1 + ω²θ²) up to the Nyquist
    rate. ``sensitivity_ratio`` is only the scale the schedule takes back out (S·r fixed);
    ``unmodelled_delay_s`` is dead time the world has beyond the model's."""
    ceiling = feed_physics.sensitivity_ceiling(KF, KI, lags)
    gain = PREDICTOR_HEADROOM * ceiling  # S·r: the loop's gain on every bone
    s = 1j * FREQUENCIES_RAD_S
    k = (kf + KI / s) * gain / sensitivity_ratio
    arm = feed_physics.arm_feed_response(s, lags.arm_time_constant_s, lags.position_gain_per_s)  # type: ignore[arg-type]
    cut = 1.0 / (1.0 + s * lags.cut_lag_s)
    model = sensitivity_ratio * arm * cut * np.exp(-s * lags.dead_time_s)
    plant = model * np.exp(-s * unmodelled_delay_s)
    loop = k * plant / (1.0 + k * (sensitivity_ratio * cut - model))
    error = np.abs(1.0 / (1.0 + loop))
    spectrum = 1.0 / (1.0 + (FREQUENCIES_RAD_S * NOISE_CORRELATION_S) ** 2)
    ratio = math.sqrt(
        float(
            np.trapezoid(error**2 * spectrum, FREQUENCIES_RAD_S) / np.trapezoid(spectrum, FREQUENCIES_RAD_S)
        )
    )
    return ratio, float(error.max())


def test_the_cut_pole_gain_makes_the_delay_free_loop_an_integrator() -> None:
    kf = proportional_gain_at_cut_pole(KF, KI)
    assert kf == pytest.approx(feed_physics.CUT_LAG_S * KI)
    assert kf > KF  # the paper's K_f puts the zero 2.2× above the cut's pole
    s = 1j * FREQUENCIES_RAD_S
    delay_free = (kf + KI / s) / (1.0 + s * feed_physics.CUT_LAG_S)
    assert np.allclose(delay_free, KI / s, rtol=1e-12)
    assert proportional_gain_at_cut_pole(1.0, KI) == 1.0  # never below the admittance's own K_f


def wrapped_margin_deg(world_gain: float, kf: float, lags: FeedLoopLags, model_gain: float) -> float:
    """The predicted loop's phase margin (deg) as ``predicted_loop_phase_margin_deg`` breaks it, each
    crossover's phase taken as its distance to the nearest −180° (mod 360): with the dead time the
    unwrapped phase passes −360° before a second crossover near 140 rad/s, where the unwrapped figure
    reads −213° for a phase of −33°, far from −1."""
    s = 1j * np.logspace(-0.5, 2.7, 4000)
    k = kf + KI / s

    def plant(gain: float) -> np.ndarray:
        arm = feed_physics.arm_feed_response(s, lags.arm_time_constant_s, lags.position_gain_per_s)  # type: ignore[arg-type]
        return gain * arm * np.exp(-s * lags.dead_time_s) / (1.0 + s * lags.cut_lag_s)

    loop = k * plant(world_gain) / (1.0 + k * (model_gain / (1.0 + s * lags.cut_lag_s) - plant(model_gain)))
    magnitude = np.abs(loop)
    crossings = np.flatnonzero((magnitude[:-1] >= 1.0) & (magnitude[1:] < 1.0))
    margins = np.mod(180.0 + np.degrees(np.angle(loop[crossings])), 360.0)
    return float(np.min(np.where(margins > 180.0, margins - 360.0, margins)))


@pytest.mark.parametrize("arm_s", [0.01, 0.02, SEED_1201_ARM_S, 0.05])
@pytest.mark.parametrize("pipeline_ticks", [0, 2])
def test_the_cut_pole_gain_rejects_more_noise_and_keeps_the_margins(
    arm_s: float, pipeline_ticks: int
) -> None:
    """Over the envelope's arms and the arm fit's pipeline delays, at the latest sensor: the noise's
    residual falls by 7–10 % (never below the dead time's floor; its peak |E| falls too on arms of
    0.015 s and slower, 1.90 → 1.74 on 1201's, and rises 1.78 → 1.82 on the fastest, 0.01 s, where the
    residual is lowest). The margins ``test_feed_predictor`` holds the predictor to: with the model
    exact, the world's sensitivity 1.4× or 0.7× the model's, and a sensor 15 ms earlier than designed
    for, at least the paper's K_f's; at 2× the model's (a 2× spot entered before the feed adapts) still
    > 5°, as there, but lower on the fastest arms (0.01 s: 21.3 → 19.4°, 18.4 → 14.6° with a two-tick
    pipeline; 0.015 s with two ticks 16.6 → 15.3°; higher than the paper's on every slower arm)."""
    lags = FeedLoopLags(arm_time_constant_s=arm_s, pipeline_delay_s=pipeline_ticks * TICK_S)
    kf = proportional_gain_at_cut_pole(KF, KI)
    paper, _ = noise_residual(KF, 1.0, lags)
    pole, _ = noise_residual(kf, 1.0, lags)
    assert pole < 0.95 * paper
    assert pole > dead_time_floor(lags.dead_time_s)
    gain = PREDICTOR_HEADROOM * feed_physics.sensitivity_ceiling(KF, KI, lags)
    early = FeedLoopLags(arm_s, sensor_latency_s=0.0, pipeline_delay_s=pipeline_ticks * TICK_S)
    for world_ratio, world in ((1.0, lags), (1.4, lags), (0.7, lags), (1.0, early)):
        margins = [
            predicted_loop_phase_margin_deg(world_ratio * gain, k, KI, world, gain, lags) for k in (KF, kf)
        ]
        assert margins[1] >= margins[0] - 0.5, (world_ratio, world, margins)
    assert wrapped_margin_deg(2.0 * gain, kf, lags, gain) > 5.0


def noisy_run(seed: int) -> tuple[float, float]:
    """Goat at 0.2 mm/s on a 6.2 mm skull (V̂ ≈ 1.6·V_ref, envelope seed 1201's kind), its 0.037 s arm
    (measured while positioning), 3 samples of sensor latency and the envelope's largest cutting noise:
    (true feed RMSE, the noise's rms) over 3–20 s of milling, both in % of |F_d|."""
    controller = HybridController(HybridSettings(), GOAT_02, TICK_S)
    arm = ArmParams(time_constant_s=SEED_1201_ARM_S)
    alpha = 1.0 - math.exp(-TICK_S / arm.time_constant_s)
    measured = 0.0
    for k in range(400):  # the arm moving as positioning moves it, for the lag's fit
        command = 0.2 * min(k * TICK_S / 0.5, 1.0)
        controller.observe_arm(k * TICK_S, (command,), (measured,))
        measured += alpha * (command - measured)
    plant = FeedPlant(
        ((0.0, 6.2), (10.0, 6.2)),
        arm=arm,
        sensor=SensorParams(latency_ticks=3),
        position_gain_per_s=RESOLVED_RATE_GAIN_PER_S,
        noise_fraction=SEED_1201_NOISE_FRACTION,
        noise_seed=seed,
    )
    t, errors, noise = 0.0, [], []
    while t < 20.0:
        out = controller.mill(t, plant.measure(), VERTICAL_N)
        plant.step(out.feed_velocity_mm_s)
        t += TICK_S
        if t >= 3.0:
            errors.append(-plant.force_n - GOAT_02.feed_magnitude_n)
            noise.append(plant.noise_n)
    scale = 100.0 / GOAT_02.feed_magnitude_n
    return scale * math.sqrt(float(np.mean(np.square(errors)))), scale * math.sqrt(
        float(np.mean(np.square(noise)))
    )


def test_the_loop_leaves_less_of_the_cutting_noise_than_the_papers_gain_can() -> None:
    """On the world's feed laws with the world's cutting noise (four draws): the closed loop's true
    feed error over the noise's rms is above the dead time's floor (the plant's: 15 ms of latency, the
    loop's order and its two-tick command pipeline) and below what the paper's K_f leaves in the linear
    model, even granting that model one tick less dead time than the plant has (its command path is
    a tick slower than the design's 1.5 ticks). Measured 0.64; the paper's K_f in the same closed loop
    0.70, its linear model 0.68 (0.63 without the tick), the cut's pole's 0.62."""
    runs = [noisy_run(seed) for seed in range(4)]
    ratio = math.sqrt(sum(e * e for e, _ in runs) / sum(n * n for _, n in runs))
    lags = FeedLoopLags(arm_time_constant_s=SEED_1201_ARM_S)
    plant_dead_time_s = 3 * TICK_S + (1 + COMMAND_DELAY_TICKS) * TICK_S
    paper, _ = noise_residual(KF, 1.0, lags, unmodelled_delay_s=TICK_S)
    assert ratio > dead_time_floor(plant_dead_time_s)
    assert ratio < paper


def test_a_proportional_gain_of_zero_stays_zero() -> None:
    """K_f = 0 is the closed low end of its profile range: the cut's pole's factor cannot raise it (a
    factor on 0), so the controller keeps the proportional action off and builds (it divided by zero)."""
    controller = HybridController(HybridSettings(admittance_kf_mm_s_per_n=0.0), GOAT_02, TICK_S)
    controller.use_sensor_latency(None)
    assert controller._kf_factor == 1.0
    assert controller._kf_factor_now() == 1.0
