"""The controllers' discrete-time parameters mean the same at any loop period
(``cranifsm.control.discrete``): the per-tick values scale exactly to themselves at 200 Hz, by the
derived powers of T elsewhere, and the hybrid's closed loop on the test plant behaves the same at 200 Hz
and 1 kHz (the same plant: its lags, and the sensor's 5 ms latency, in seconds)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from millplant import MillPlant

from cranifsm.control.base import ForceSetpoints
from cranifsm.control.discrete import CHANGE_WINDOW_S, REFERENCE_PERIOD_S, reference_ratio, window_ticks
from cranifsm.control.fuzzy_pid import FuzzyPid
from cranifsm.control.hybrid import HybridController, HybridSettings

DOG_02 = ForceSetpoints(vertical_n=2.0, feed_magnitude_n=10.0, vref_mm_s=0.2)
SLOW_S, FAST_S = 1.0 / 200.0, 1.0 / 1000.0
SENSOR_LATENCY_S = 0.005


# --------------------------------------------------------------------------- the scaling itself
def test_at_200_hz_every_per_tick_value_is_used_exactly_as_given() -> None:
    settings = HybridSettings(mfac_lambda_n2_per_mm2=3.3e7, mfac_mu_mm2=7.0e-7, mfac_epsilon=3.0e-9)
    assert SLOW_S == REFERENCE_PERIOD_S and reference_ratio(SLOW_S) == 1.0
    p = settings.pfdl_parameters(SLOW_S)
    assert (p.lambda_n2_per_mm2, p.mu_mm2, p.epsilon) == (3.3e7, 7.0e-7, 3.0e-9)  # bit for bit
    assert window_ticks(CHANGE_WINDOW_S, SLOW_S) == 1


def test_at_1_khz_lambda_scales_as_one_over_t_squared_and_mu_epsilon_as_t_squared() -> None:
    p = HybridSettings().pfdl_parameters(FAST_S)
    assert p.lambda_n2_per_mm2 == pytest.approx(4.0e7 * 25.0, rel=1e-12)
    assert p.mu_mm2 == pytest.approx(1.0e-6 / 25.0, rel=1e-12)
    assert p.epsilon == pytest.approx(1.0e-9 / 25.0, rel=1e-12)
    # The integral gain rho_1*|phi_1|/((lambda + phi_1^2)*T^2) on the feed velocity, (mm/s)/(N*s):
    phi = 300.0
    gain_slow = phi / ((4.0e7 + phi * phi) * SLOW_S**2)
    gain_fast = phi / ((p.lambda_n2_per_mm2 + phi * phi) * FAST_S**2)
    assert gain_fast == pytest.approx(gain_slow, rel=0.003)  # phi^2 is 0.2 % of lambda at 200 Hz


def test_the_per_second_spellings_give_the_same_parameters() -> None:
    per_second = HybridSettings(
        mfac_lambda_n2_s2_per_mm2=1000.0,
        mfac_mu_mm2_per_s2=0.04,
        mfac_epsilon_mm_per_s2=4.0e-5,
        total_error_rate_range_n_s=(-100.0, 100.0),
    )
    for period_s in (SLOW_S, 1.0 / 500.0, FAST_S):
        a, b = per_second.pfdl_parameters(period_s), HybridSettings().pfdl_parameters(period_s)
        assert a.lambda_n2_per_mm2 == pytest.approx(b.lambda_n2_per_mm2, rel=1e-12)
        assert a.mu_mm2 == pytest.approx(b.mu_mm2, rel=1e-12)
        assert a.epsilon == pytest.approx(b.epsilon, rel=1e-12)
    assert per_second.change_range_per_window_n == pytest.approx((-0.5, 0.5), rel=1e-12)


@pytest.mark.parametrize(
    ("per_tick", "per_second", "value"),
    [
        ("mfac_lambda_n2_per_mm2", "mfac_lambda_n2_s2_per_mm2", 1000.0),
        ("mfac_mu_mm2", "mfac_mu_mm2_per_s2", 0.04),
        ("mfac_epsilon", "mfac_epsilon_mm_per_s2", 4.0e-5),
        ("total_error_change_range_n", "total_error_rate_range_n_s", (-100.0, 100.0)),
    ],
)
def test_both_spellings_of_one_parameter_are_rejected(per_tick: str, per_second: str, value: object) -> None:
    default = HybridSettings.model_fields[per_tick].default
    with pytest.raises(ValueError, match=f"give {per_tick} or {per_second}, not both"):
        HybridSettings.model_validate({per_tick: default, per_second: value})


def test_the_fuzzy_change_is_taken_over_5_ms_at_any_rate() -> None:
    """A total error rising at 20 N/s: ΔF_total_e is 0.1 N per 5 ms at 200 Hz (one tick) and at 1 kHz
    (five ticks); while the 1 kHz window fills after a restart, the shorter change is rescaled to it."""
    settings = HybridSettings()
    for period_s, ticks in ((SLOW_S, 1), (FAST_S, 5)):
        fuzzy = FuzzyPid(
            settings.fuzzy_parameters(),
            output_scale_mm_s=1.0,
            output_min_mm_s=-2.0,
            output_max_mm_s=2.0,
            period_s=period_s,
            change_window_s=CHANGE_WINDOW_S,
        )
        assert fuzzy.change_window_ticks == ticks
        for k in range(12):
            error_n = 20.0 * k * period_s
            fuzzy.update(k * period_s, 2.0, 2.0, error_n)
            expected = fuzzy.scaled_increments(error_n, 0.0 if k == 0 else 0.1)
            assert fuzzy.increments.kp == pytest.approx(expected.kp, rel=1e-9)
            assert fuzzy.increments.ki == pytest.approx(expected.ki, rel=1e-9)
        # Discriminating: the 1 kHz tick's own change (0.02 N) would give other increments.
        assert fuzzy.scaled_increments(error_n, 0.02).kp != pytest.approx(expected.kp, rel=1e-3)


# --------------------------------------------------------------------------- the closed loop
@dataclass(frozen=True)
class Figures:
    vertical_rmse_pct: float
    feed_rmse_pct: float
    settle_s: float | None
    hard_spot_feed_mm_s: float
    path_s: float


def closed_loop(period_s: float, settings: HybridSettings, seed: int = 4) -> Figures:
    """Dog at 0.2 mm/s on a 5.5 mm bone with a 1.5× hard spot (2.0–2.6 mm): 3 s of engagement, then
    milling the 6 mm path. RMSE of the true forces from 3 s into milling (percent of the set-point);
    settle_s: the first time the feed force then stays within 5 % for 1 s."""
    plant = MillPlant(
        thickness_mm=5.5,
        hard_spots=((2.0, 2.6, 1.5),),
        seed=seed,
        tick_s=period_s,
        latency_ticks=round(SENSOR_LATENCY_S / period_s),
    )
    controller = HybridController(settings, DOG_02, period_s)
    controller.reset(0.0)
    engage_ticks = round(3.0 / period_s)
    for k in range(engage_ticks):
        _, vertical = plant.measure()
        plant.step(0.0, controller.engage(k * period_s, vertical))
    rows = []
    k = 0
    while plant.s_mm < 6.0 and k * period_s < 120.0:
        feed, vertical = plant.measure()
        out = controller.mill((engage_ticks + k) * period_s, feed, vertical)
        true_feed, true_vertical = plant.true_forces()
        rows.append((k * period_s, true_feed, true_vertical, out.feed_velocity_mm_s, plant.s_mm))
        plant.step(out.feed_velocity_mm_s, out.vertical_velocity_mm_s)
        k += 1
    a = np.array(rows)
    t_s, feed_n, vertical_n, feed_mm_s, s_mm = a.T
    after = t_s >= 3.0
    in_band = np.abs(feed_n + 10.0) <= 0.5
    window = round(1.0 / period_s)
    settle = next((float(t_s[i]) for i in range(len(t_s) - window) if in_band[i : i + window].all()), None)
    inside = (s_mm > 2.3) & (s_mm < 2.55)
    return Figures(
        vertical_rmse_pct=float(np.sqrt(np.mean((vertical_n[after] - 2.0) ** 2))) / 2.0 * 100.0,
        feed_rmse_pct=float(np.sqrt(np.mean((feed_n[after] + 10.0) ** 2))) / 10.0 * 100.0,
        settle_s=settle,
        hard_spot_feed_mm_s=float(np.mean(feed_mm_s[inside])),
        path_s=float(t_s[-1]),
    )


@pytest.fixture(scope="module")
def at_200_hz() -> Figures:
    return closed_loop(SLOW_S, HybridSettings())


def test_the_closed_loop_is_the_same_at_200_hz_and_1_khz(at_200_hz: Figures) -> None:
    """Tolerances from what the rate really changes. The plant's lags are discretised as x += T/(τ+T)·…
    and the command is held over a tick, so the loop's effective delay is ≈ 20 + 150 ms of lags, 5 ms of
    latency and T/2 + 2T of discretisation: 185 + 12.5 ms at 200 Hz, 185 + 2.5 ms at 1 kHz, ~5 % apart;
    the noise realisation differs too (±5 % in feed RMSE between seeds at one rate). Hence feed RMSE
    within 15 %, settling within 50 ms (10 ticks at 200 Hz; the delays differ by 10 ms), the path time
    within 1 %. The vertical error is partly the sensor noise fed through the loop: with 5× the samples
    of independent noise in the same loop bandwidth that part falls by up to 1/√5, so at 1 kHz it may be
    down to 0.45× and at most the same 15 % worse (over several seeds: the next test). The hard spot's
    feed velocity is set by the cutting law, not the rate: within 2 % of each other and of
    (10 N/(5.75·5.5·1.5))^(1/0.8) mm/s."""
    slow, fast = at_200_hz, closed_loop(FAST_S, HybridSettings())
    assert fast.feed_rmse_pct == pytest.approx(slow.feed_rmse_pct, rel=0.15)
    assert slow.settle_s is not None and fast.settle_s is not None
    assert fast.settle_s == pytest.approx(slow.settle_s, abs=0.05)
    assert fast.path_s == pytest.approx(slow.path_s, rel=0.01)
    expected_mm_s = (10.0 / (5.75 * 5.5 * 1.5)) ** (1 / 0.8)
    assert fast.hard_spot_feed_mm_s == pytest.approx(slow.hard_spot_feed_mm_s, rel=0.02)
    assert fast.hard_spot_feed_mm_s == pytest.approx(expected_mm_s, rel=0.02)


def test_the_vertical_error_is_no_worse_at_1_khz() -> None:
    """The vertical bound of the test above, on the mean over three noise seeds: one seed's vertical
    RMSE moves by up to 2× with the noise realisation alone (seed 5: 2.04 % at 200 Hz, 0.91 % at 1 kHz
    with the fixed headroom; seed 4: 1.07 and 1.19 %), so a single seed's ratio says little about the
    rate; the mean's does."""
    seeds = (4, 5, 6)
    slow = float(np.mean([closed_loop(SLOW_S, HybridSettings(), seed).vertical_rmse_pct for seed in seeds]))
    fast = float(np.mean([closed_loop(FAST_S, HybridSettings(), seed).vertical_rmse_pct for seed in seeds]))
    assert 0.45 * slow <= fast <= 1.15 * slow


def test_per_tick_values_taken_literally_at_1_khz_do_not_carry_over(at_200_hz: Figures) -> None:
    """The same λ per tick at 1 kHz (what the parameters meant before they were scaled) makes the MFAC's
    integral gain 25× larger: the feed force no longer settles. This is what the scaling prevents, and
    what the test above would catch."""
    # Without the lags' gain ceiling (feed_gains_follow_lags), which would scale the 25× gain down again.
    literal = HybridSettings(mfac_lambda_n2_per_mm2=4.0e7 / 25.0, feed_gains_follow_lags=False)
    fast = closed_loop(FAST_S, literal)
    assert fast.feed_rmse_pct > 3.0 * at_200_hz.feed_rmse_pct
