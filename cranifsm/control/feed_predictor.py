"""A Smith predictor on the feed force: what the loop's own last commands will still do to the force.

The feed loop's phase margin is set by what lies between a feed command and the force sample that shows
its effect (``cranifsm.control.feed_physics``: the loop's lags): the arm's velocity lag with the
resolved-rate tracking, A(s) = (s + K_p)/(τ_arm·s² + s + K_p), and the dead time T_d (the sensor's
latency, the loop's delay, the command pipeline). On the envelope's slowest arm (0.05 s) and latest
sensor (3 samples) the 30° ceiling holds the loop gain at 1.28–1.44·S_0 (crossover 13–14 rad/s); a
phase lead on the measured force buys only 1.10–1.20× more (the arm's resonance lifts the gain that
the lead adds), which is why this is a predictor and not a lead.

The predictor (Smith, 1957) feeds the controller the force the cut *would* show if the arm followed at
once and the sensor were not late,

    F̂ = F_meas + S·C(s)·[u − A(s)·e^(−s·T_d)·u],     C(s) = 1/(1 + s·τ_cut),

u the feed the controller commanded, S the cut's sensitivity dF/dv there (N per mm/s) and τ_cut the
cut's lag: the second term is the force the commands already sent have yet to produce at the sensor.
With the model exact, the loop's characteristic equation is that of the delay-free, arm-free loop
1 + K(s)·S·C(s) (K the PI of the MFAC and (16)), whose phase margin no delay erodes; the dead time and
the arm lag are left only in the disturbance's path. The model is not exact, and the margin with the
errors it can have is what the gain ceiling is designed for (``feed_physics.predicted_loop``):

- S is the cutting law's S = a·|F_d|/V̂ (the set-point's, where the MFAC has adapted V̂): a hard spot
  or a cutting exponent off the assumed one makes the world's S differ, by up to 1.4× while the feed
  adapts (a 2× spot entered at constant feed doubles S, but the MFAC halves the feed within the
  crossover);
- τ_arm and the pipeline's delay are measured while positioning (``control.arm_lag``), τ_cut is the
  cut's nominal; the sensor's latency is the stated one or the latest (15 ms), so the world's may be
  shorter (the envelope's 0–3 samples), which only adds margin (``tests/control/test_feed_predictor.py``).

Linear in u, so only deviations matter and a constant feed adds nothing (both paths settle to u):
the correction decays to 0 whenever the feed holds still, and F̂ = F_meas there, as the set-point's
steady state needs. Pure arithmetic on what it is given; no clock, no I/O.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from cranifsm.control import feed_physics
from cranifsm.control.feed_physics import CUT_LAG_S, FeedLoopLags

PREDICTOR_HEADROOM = 3.0
"""The predicted loop's gains over the plain loop's 30° ceiling (``feed_physics.sensitivity_ceiling``):
K_f and the MFAC's error are scheduled 3× higher. Why 3 (:func:`predicted_loop_phase_margin_deg`; at
the envelope's slowest arm 0.05 s and latest sensor 15 ms the plain ceiling is 1.44·S_0): there the
plain loop at 3× its ceiling is unstable (−28°); the predicted one keeps 38° with the model exact, 29°
(28° with a 2-tick pipeline) with the world's sensitivity 1.4× the model's (a hard spot the feed has
not yet adapted to, a cutting exponent off the assumed one), 51° with a sensor 15 ms earlier than
designed for, and stays stable at 2× (9–15°); on the nominal 0.02 s arm 46° exact, ≥ 35° at 1.4×
(``tests/control/test_feed_predictor.py``). Past 3–4 the margin to the sensitivity's error no longer
grows while the gain does, and the feed's tail improves less (envelope dog 0.2 mm/s seed 1095: true
feed RMSE 3.25 % plain, 2.79 / 2.52 / 2.34 / 2.19 / 2.02 % at 2 / 3 / 4 / 6 / 12×; the plain loop at
2× its ceiling rings, 6.01 %). 4 was measured too and not kept: on ``tests/e2e/test_contact_hold``'s
drift-free goat seed 1005 (a burr with 0.17 of the feed force upward) the vertical true RMSE read
3.05 % against its 3 % bound (plain 2.63 %, 3×: 2.26 %, 2×: 2.59 %: not monotone, the vertical loop's
spread rather than a trend; over 120 envelope runs at 4× the vertical p50/p95 were unchanged)."""


def proportional_gain_at_cut_pole(
    kf_mm_s_per_n: float, integral_gain: float, cut_lag_s: float = CUT_LAG_S
) -> float:
    """K_f of the predicted loop (mm/s per N): max(K_f, τ_cut·K_I), the PI's zero K_I/K_f at the cut's
    pole 1/τ_cut, never below the admittance's own K_f. ``integral_gain`` K_I in (mm/s)/(N·s).

    Why. With the model exact the predicted loop is the delay-free one, K(s)·S·C(s) with
    K = K_f + K_I/s and C = 1/(1 + s·τ_cut) (module docstring). With K's zero at C's pole,
    K·S·C = S·K_I/s: a pure integrator, so the delay-free closed loop T_0 = 1/(1 + s/(S·K_I)) is
    first order, with no overshoot and the least phase lag a loop of that bandwidth can have. The
    paper's K_f = 0.02 puts the zero at K_I/K_f = 15 rad/s, 2.2× above the cut's pole (6.7 rad/s): T_0
    is then second order and lags more where the arm and the dead time lag too, and the cutting noise
    (an output disturbance, the whole of the 0.2 mm/s feed tail) leaves the loop as
    |1 − T_0·A·e^(−s·T_d)|: 1.9× amplified at 25 rad/s on envelope seed 1201's 0.037 s arm, 3 samples
    late (``tests/control/test_feed_noise_bound.py``). Only with the predictor: the plain loop's lags
    make the same zero ring (``feed_physics``, the ceiling)."""
    return max(kf_mm_s_per_n, cut_lag_s * integral_gain)


def cut_sensitivity_n_per_mm_s(nominal_n_per_mm_s: float, step_mm: float, nominal_step_mm: float) -> float:
    """S = S_0·V_ref/V̂ (the cutting law at the set-point on the bone the MFAC has adapted to,
    ``feed_physics``: the sensitivity), V̂/V_ref = ``step_mm``/``nominal_step_mm`` within
    [``MIN_SENSITIVITY_RATIO``, ``MAX_VELOCITY_RATIO``]: the sensitivity the predictor models."""
    x = step_mm / nominal_step_mm
    x = min(max(x, feed_physics.MIN_SENSITIVITY_RATIO), feed_physics.MAX_VELOCITY_RATIO)
    return nominal_n_per_mm_s / x


def _plant(s: np.ndarray, sensitivity_n_per_mm_s: float, lags: FeedLoopLags, delayed: bool) -> np.ndarray:
    arm = feed_physics.arm_feed_response(s, lags.arm_time_constant_s, lags.position_gain_per_s)  # type: ignore[arg-type]
    delay = np.exp(-s * lags.dead_time_s) if delayed else 1.0
    return sensitivity_n_per_mm_s * arm * delay / (1.0 + s * lags.cut_lag_s)


def predicted_loop_phase_margin_deg(
    world_sensitivity_n_per_mm_s: float,
    kf_mm_s_per_n: float,
    integral_gain: float,
    world: FeedLoopLags,
    model_sensitivity_n_per_mm_s: float,
    model: FeedLoopLags,
    predicted: bool = True,
) -> float:
    """The phase margin (deg, the least over the gain crossovers, phase unwrapped from low frequency)
    of the feed loop with the predictor, broken at the plant's input:

        L(s) = K(s)·P(s)/(1 + K(s)·(M_0(s) − M(s))),    K = K_f + K_I/s,

    P the world's plant S·A(s)·e^(−s·T_d)/(1 + s·τ_cut) (``world``'s lags and sensitivity), M the
    predictor's model of it (``model``'s), M_0 = S_model/(1 + s·τ_cut) the model without the arm and the
    delay (module docstring); ``predicted`` False: the plain loop K·P. 180 where |L| never crosses 1."""
    s = 1j * _FREQUENCIES_RAD_S
    k = kf_mm_s_per_n + integral_gain / s
    loop = k * _plant(s, world_sensitivity_n_per_mm_s, world, delayed=True)
    if predicted:
        m = _plant(s, model_sensitivity_n_per_mm_s, model, delayed=True)
        m0 = model_sensitivity_n_per_mm_s / (1.0 + s * model.cut_lag_s)
        loop = loop / (1.0 + k * (m0 - m))
    magnitude = np.abs(loop)
    phase_deg = np.degrees(np.unwrap(np.angle(loop)))
    crossings = np.flatnonzero((magnitude[:-1] >= 1.0) & (magnitude[1:] < 1.0))
    if crossings.size == 0:
        return 180.0
    return float(min(180.0 + phase_deg[i] for i in crossings))


_FREQUENCIES_RAD_S = np.logspace(-0.5, 2.7, 4000)
"""0.3–500 rad/s: the predicted loop crosses over higher than the plain one."""


class FeedPredictor:
    """The correction S·C(s)·(u − A(s)·e^(−s·T_d)·u) of the module docstring, in N, stepped once a tick
    with the feed commanded (mm/s) and the cut's sensitivity (N per mm/s)."""

    __slots__ = (
        "_arm_mm_s",
        "_arm_step",
        "_commands",
        "_correction_mm_s",
        "_cut_step",
        "_lag_mm",
        "_period_s",
        "_position_gain_per_s",
    )

    def __init__(
        self,
        period_s: float,
        arm_time_constant_s: float,
        position_gain_per_s: float,
        dead_time_s: float,
        cut_lag_s: float = CUT_LAG_S,
    ) -> None:
        for name, value in (
            ("period_s", period_s),
            ("arm_time_constant_s", arm_time_constant_s),
            ("cut_lag_s", cut_lag_s),
        ):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a positive time, got {value!r}")
        if not (math.isfinite(dead_time_s) and dead_time_s >= 0.0):
            raise ValueError(f"dead_time_s must be a non-negative time, got {dead_time_s!r}")
        self._period_s = period_s
        self._arm_step = 1.0 - math.exp(-period_s / arm_time_constant_s)
        self._cut_step = 1.0 - math.exp(-period_s / cut_lag_s)
        self._position_gain_per_s = position_gain_per_s
        delay_ticks = max(round(dead_time_s / period_s), 0)
        self._commands: deque[float] = deque([0.0] * delay_ticks)
        self._lag_mm = 0.0
        """How far the model's arm is behind the reference the commands integrate (mm): only the
        difference of the two positions matters, so only it is kept."""
        self._arm_mm_s = 0.0
        self._correction_mm_s = 0.0

    def reset(self, feed_mm_s: float) -> None:
        """Settled at ``feed_mm_s``: the model's arm moves at it and the correction is 0."""
        self._commands = deque([feed_mm_s] * len(self._commands))
        self._lag_mm = 0.0
        self._arm_mm_s = feed_mm_s
        self._correction_mm_s = 0.0

    def correction_n(self, sensitivity_n_per_mm_s: float) -> float:
        """S·(the feed the cut will yet see change, filtered by its lag): N to add to the measured |F|."""
        return sensitivity_n_per_mm_s * self._correction_mm_s

    def step(self, feed_mm_s: float) -> None:
        """One tick of the model with the feed commanded this tick (mm/s)."""
        self._commands.append(feed_mm_s)
        applied = self._commands.popleft()
        # The resolved rate: the reference integrates the command, K_p pulls the arm onto it.
        command = applied + self._position_gain_per_s * self._lag_mm
        self._lag_mm += applied * self._period_s
        self._arm_mm_s += (command - self._arm_mm_s) * self._arm_step
        self._lag_mm -= self._arm_mm_s * self._period_s
        self._correction_mm_s += (feed_mm_s - self._arm_mm_s - self._correction_mm_s) * self._cut_step
