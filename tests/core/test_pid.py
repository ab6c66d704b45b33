"""The PID baseline (cranifsm.control.pid), with hand-worked numbers."""

from __future__ import annotations

import math

import pytest

from cranifsm.control.pid import (
    DERIVATIVE_FILTER_TIME_CONSTANT_S,
    KD_TABLE_II_S,
    KI_TABLE_II_PER_S,
    KP_TABLE_II,
    Pid,
    PidGains,
)

TICK_S = 0.005
"""200 Hz."""
DESIRED_N = 2.0
"""The paper's vertical set-point."""
EXACT = 1e-12
"""Hand-worked values are exact up to a few roundings of numbers of order 1."""


def wide_pid(gains: PidGains, scale_mm_s: float = 1.0) -> Pid:
    """A PID whose output never saturates in these tests."""
    return Pid(output_scale_mm_s=scale_mm_s, output_min_mm_s=-100.0, output_max_mm_s=100.0, gains=gains)


def test_defaults_are_table_ii() -> None:
    gains = PidGains()
    assert (gains.kp, gains.ki_per_s, gains.kd_s) == (0.8, 0.3, 0.2)
    assert (KP_TABLE_II, KI_TABLE_II_PER_S, KD_TABLE_II_S) == (0.8, 0.3, 0.2)
    assert DERIVATIVE_FILTER_TIME_CONSTANT_S == 0.05


def test_proportional_step() -> None:
    pid = wide_pid(PidGains(kp=0.8, ki_per_s=0.0, kd_s=0.0), scale_mm_s=0.5)
    # ê = (2.0 − 1.5) / 2.0 = 0.25 → 0.5 · 0.8 · 0.25 = 0.1 mm/s, every tick while the error holds.
    for k in range(5):
        assert pid.update(k * TICK_S, DESIRED_N, 1.5) == pytest.approx(0.1, abs=EXACT)
    # Too much force: ê = (2.0 − 3.0) / 2.0 = −0.5 → −0.2 mm/s.
    assert pid.update(5 * TICK_S, DESIRED_N, 3.0) == pytest.approx(-0.2, abs=EXACT)


def test_negative_set_point_uses_its_magnitude() -> None:
    pid = wide_pid(PidGains(kp=1.0, ki_per_s=0.0, kd_s=0.0))
    # ê = (−5 − (−6)) / 5 = +0.2
    assert pid.update(0.0, -5.0, -6.0) == pytest.approx(0.2, abs=EXACT)


def test_integral_accumulates_over_known_steps() -> None:
    pid = wide_pid(PidGains(kp=0.0, ki_per_s=0.3, kd_s=0.0), scale_mm_s=2.0)
    # First update: no dt yet, nothing integrated.
    assert pid.update(0.00, DESIRED_N, 1.5) == 0.0
    # ê = 0.25 over 0.01 s: 0.3 · 0.25 · 0.01 = 0.00075 → 2 · 0.00075 = 0.0015 mm/s.
    assert pid.update(0.01, DESIRED_N, 1.5) == pytest.approx(0.0015, abs=EXACT)
    # ê = 0.5 over 0.02 s: + 0.3 · 0.5 · 0.02 = 0.003 → 0.00375 → 0.0075 mm/s.
    assert pid.update(0.03, DESIRED_N, 1.0) == pytest.approx(0.0075, abs=EXACT)
    # ê = −0.25 over 0.01 s: − 0.00075 → 0.003 → 0.006 mm/s.
    assert pid.update(0.04, DESIRED_N, 2.5) == pytest.approx(0.006, abs=EXACT)
    assert pid.integral == pytest.approx(0.003, abs=EXACT)


def test_derivative_on_a_ramp_after_the_filter_settles() -> None:
    pid = wide_pid(PidGains(kp=0.0, ki_per_s=0.0, kd_s=0.2))
    ramp_n_s = 0.5
    output = math.nan
    # 2 s is 40 filter time constants: the start-up transient has decayed as 0.909^400 ≈ 3e-17.
    for k in range(401):
        t_s = k * TICK_S
        output = pid.update(t_s, DESIRED_N, 1.0 + ramp_n_s * t_s)
    # dê/dt = −0.5 N/s / 2 N = −0.25 /s → 0.2 s · −0.25 /s = −0.05 mm/s.
    assert output == pytest.approx(-0.05, abs=1e-9)


def test_full_pid_on_a_ramp() -> None:
    pid = wide_pid(PidGains())  # Table II
    ramp_n_s = 0.1
    output = math.nan
    ticks = 400
    for k in range(ticks + 1):
        t_s = k * TICK_S
        output = pid.update(t_s, DESIRED_N, 1.0 + ramp_n_s * t_s)
    t_end = ticks * TICK_S
    error_end = (DESIRED_N - (1.0 + ramp_n_s * t_end)) / DESIRED_N  # 0.4
    # Rectangle rule over ticks 1..400 of ê_k = 0.5 − 0.05 t_k: Σ ê_k · dt.
    integral = sum((0.5 - 0.05 * k * TICK_S) * TICK_S for k in range(1, ticks + 1))
    expected = 0.8 * error_end + 0.3 * integral + 0.2 * (-ramp_n_s / DESIRED_N)
    assert output == pytest.approx(expected, abs=1e-9)


def test_no_derivative_kick_at_the_first_update() -> None:
    pid = wide_pid(PidGains(kp=0.8, ki_per_s=0.3, kd_s=0.2))
    # Any measurement at the first update gives the proportional term only.
    assert pid.update(10.0, DESIRED_N, -3.0) == pytest.approx(0.8 * 2.5, abs=EXACT)
    # The filter started at −3.0 N: an unchanged measurement gives no derivative either.
    assert pid.update(10.0 + TICK_S, DESIRED_N, -3.0) == pytest.approx(2.0 + 0.3 * 2.5 * TICK_S, abs=EXACT)


def test_quantisation_step_is_filtered() -> None:
    pid = wide_pid(PidGains(kp=0.0, ki_per_s=0.0, kd_s=0.2))
    pid.update(0.0, DESIRED_N, 2.0)
    # One 1/16 N step: the filter moves by α = 0.005 / 0.055 of it, a rate of 0.0625 / 0.055 N/s.
    kick = pid.update(TICK_S, DESIRED_N, 2.0625)
    assert kick == pytest.approx(-0.2 * (0.0625 / 0.055) / DESIRED_N, abs=EXACT)
    unfiltered = Pid(
        output_scale_mm_s=1.0,
        output_min_mm_s=-100.0,
        output_max_mm_s=100.0,
        gains=PidGains(kp=0.0, ki_per_s=0.0, kd_s=0.2),
        derivative_filter_time_constant_s=0.0,
    )
    unfiltered.update(0.0, DESIRED_N, 2.0)
    raw = unfiltered.update(TICK_S, DESIRED_N, 2.0625)
    assert raw == pytest.approx(-0.2 * (0.0625 / TICK_S) / DESIRED_N, abs=EXACT)
    assert abs(kick) < abs(raw) / 10.0


@pytest.mark.parametrize("direction", [1.0, -1.0], ids=["upper limit", "lower limit"])
def test_anti_windup_stops_integrating_while_saturated(direction: float) -> None:
    pid = Pid(
        output_scale_mm_s=1.0,
        output_min_mm_s=-1.0,
        output_max_mm_s=1.0,
        gains=PidGains(kp=0.8, ki_per_s=0.3, kd_s=0.0),
        integral_limit=100.0,  # out of the way: conditional integration alone must stop the windup
    )
    k = 0
    measured_n = DESIRED_N - direction  # 1.0 N below the set-point (or above it)
    pid.update(0.0, DESIRED_N, measured_n)
    # ê = ±0.5: P = ±0.4, and the integral gains ±0.3 · 0.5 · 0.005 = ±0.00075 per tick, so the output
    # reaches its ±1.0 mm/s limit after 0.6 / 0.00075 = 800 ticks (4 s).
    while not pid.saturated:
        k += 1
        pid.update(k * TICK_S, DESIRED_N, measured_n)
        assert k <= 800
    assert k == 800
    frozen = pid.integral
    assert frozen == pytest.approx(direction * 0.6, abs=EXACT)  # exactly up to the limit, not beyond
    for _ in range(2000):  # ten more seconds, saturated all along
        k += 1
        assert pid.update(k * TICK_S, DESIRED_N, measured_n) == pytest.approx(direction, abs=EXACT)
        assert pid.saturated
    assert pid.integral == frozen
    # The error reverses: the output leaves the limit at once (no wound-up integral to unwind).
    k += 1
    output = pid.update(k * TICK_S, DESIRED_N, DESIRED_N + direction * 0.2)  # ê = ∓0.1
    assert output == pytest.approx(direction * (-0.8 * 0.1 - 0.3 * 0.1 * TICK_S) + frozen, abs=EXACT)
    assert not pid.saturated


def test_integral_is_clamped_to_its_limit() -> None:
    pid = Pid(
        output_scale_mm_s=1.0,
        output_min_mm_s=-100.0,
        output_max_mm_s=100.0,
        gains=PidGains(kp=0.0, ki_per_s=0.3, kd_s=0.0),
        integral_limit=0.1,
    )
    for k in range(1000):  # 5 s at ê = 1: unclamped the integral would reach 1.5
        pid.update(k * TICK_S, DESIRED_N, 0.0)
    assert pid.integral == 0.1
    assert pid.update(1000 * TICK_S, DESIRED_N, 0.0) == pytest.approx(0.1, abs=EXACT)


def test_output_is_clamped_to_asymmetric_limits() -> None:
    pid = Pid(
        output_scale_mm_s=0.1,
        output_min_mm_s=-0.1,
        output_max_mm_s=0.05,
        gains=PidGains(kp=0.8, ki_per_s=0.0, kd_s=0.0),
    )
    assert pid.update(0.0, 5.0, 0.0) == 0.05  # ê = 1 → 0.08, above 0.05
    assert pid.saturated
    assert pid.update(TICK_S, 5.0, 30.0) == -0.1  # ê = −5 → −0.4
    assert pid.update(2 * TICK_S, 5.0, 5.0) == 0.0
    assert not pid.saturated


def test_reset_forgets_everything() -> None:
    pid = wide_pid(PidGains())
    for k in range(100):
        pid.update(k * TICK_S, DESIRED_N, 1.0 + 0.01 * k)
    assert pid.integral != 0.0
    pid.reset()
    assert pid.integral == 0.0
    assert not pid.saturated
    # Time may start over after a reset, and the first update is proportional only.
    assert pid.update(0.0, DESIRED_N, 1.5) == pytest.approx(0.8 * 0.25, abs=EXACT)


def test_time_must_advance() -> None:
    pid = wide_pid(PidGains(kp=0.0, ki_per_s=0.3, kd_s=0.0))
    pid.update(1.0, DESIRED_N, 1.0)
    with pytest.raises(ValueError):
        pid.update(1.0, DESIRED_N, 1.0)
    with pytest.raises(ValueError):
        pid.update(0.5, DESIRED_N, 1.0)
    # The rejected calls changed nothing: 0.3 · 0.5 · 0.01.
    assert pid.update(1.01, DESIRED_N, 1.0) == pytest.approx(0.0015, abs=EXACT)


@pytest.mark.parametrize(
    ("desired_n", "measured_n", "t_s"),
    [(0.0, 1.0, 0.0), (math.nan, 1.0, 0.0), (2.0, math.nan, 0.0), (2.0, math.inf, 0.0), (2.0, 1.0, math.nan)],
)
def test_bad_inputs_raise_and_change_nothing(desired_n: float, measured_n: float, t_s: float) -> None:
    pid = wide_pid(PidGains())
    with pytest.raises(ValueError):
        pid.update(t_s, desired_n, measured_n)
    assert pid.update(0.0, DESIRED_N, 1.5) == pytest.approx(0.2, abs=EXACT)  # still a first update


def test_bad_configuration_is_rejected() -> None:
    with pytest.raises(ValueError):
        PidGains(kp=-0.1)
    with pytest.raises(ValueError):
        PidGains(ki_per_s=math.nan)
    with pytest.raises(ValueError):
        Pid(output_scale_mm_s=0.0, output_min_mm_s=-1.0, output_max_mm_s=1.0)
    with pytest.raises(ValueError):
        Pid(output_scale_mm_s=1.0, output_min_mm_s=1.0, output_max_mm_s=1.0)
    with pytest.raises(ValueError):
        Pid(output_scale_mm_s=1.0, output_min_mm_s=-1.0, output_max_mm_s=1.0, integral_limit=-1.0)
    for low, high in ((-math.inf, 1.0), (-1.0, math.inf), (math.nan, 1.0), (-1.0, math.nan)):
        with pytest.raises(ValueError, match="output limits must be finite"):
            Pid(output_scale_mm_s=1.0, output_min_mm_s=low, output_max_mm_s=high)
    # An integral limit of 0 is allowed: it switches the integral term off.
    no_integral = Pid(
        output_scale_mm_s=1.0,
        output_min_mm_s=-1.0,
        output_max_mm_s=1.0,
        gains=PidGains(kp=0.8, ki_per_s=0.3, kd_s=0.0),
        integral_limit=0.0,
    )
    no_integral.update(0.0, DESIRED_N, 1.0)
    assert no_integral.update(TICK_S, DESIRED_N, 1.0) == pytest.approx(0.4, abs=EXACT)
    assert no_integral.integral == 0.0
    with pytest.raises(ValueError):
        Pid(
            output_scale_mm_s=1.0,
            output_min_mm_s=-1.0,
            output_max_mm_s=1.0,
            derivative_filter_time_constant_s=-0.1,
        )


def test_gain_change_keeps_the_integral_term() -> None:
    pid = wide_pid(PidGains(kp=0.0, ki_per_s=0.3, kd_s=0.0))
    pid.update(0.0, DESIRED_N, 1.0)
    pid.update(0.01, DESIRED_N, 1.0)
    before = pid.integral
    pid.gains = PidGains(kp=0.0, ki_per_s=0.6, kd_s=0.0)
    # Only the new integration uses the new gain: 0.0015 + 0.6 · 0.5 · 0.01.
    assert pid.update(0.02, DESIRED_N, 1.0) == pytest.approx(before + 0.003, abs=EXACT)


def test_docstring_worked_examples() -> None:
    pid = Pid(output_scale_mm_s=1.0, output_min_mm_s=-2.0, output_max_mm_s=2.0)
    assert pid.update(0.000, 2.0, 1.5) == pytest.approx(0.2, abs=EXACT)
    assert pid.update(0.005, 2.0, 1.5) == pytest.approx(0.200375, abs=EXACT)
    assert pid.update(0.010, 2.0, 2.5) < 0.0
    feed = Pid(output_scale_mm_s=0.1, output_min_mm_s=-0.1, output_max_mm_s=0.1)
    feed_force_n = -6.0
    assert 0.1 + feed.update(0.0, 5.0, -feed_force_n) == pytest.approx(0.084, abs=EXACT)


def test_no_windup_while_the_proportional_term_alone_saturates() -> None:
    pid = Pid(
        output_scale_mm_s=1.0,
        output_min_mm_s=-0.5,
        output_max_mm_s=0.5,
        gains=PidGains(kp=0.8, ki_per_s=0.3, kd_s=0.0),
        integral_limit=100.0,
    )
    for k in range(1000):  # ê = 1: P = 0.8 > 0.5 for 5 s
        assert pid.update(k * TICK_S, DESIRED_N, 0.0) == 0.5
    assert pid.integral == 0.0
    # Back at the set-point the output is zero at once: nothing to unwind.
    assert pid.update(1000 * TICK_S, DESIRED_N, DESIRED_N) == pytest.approx(0.0, abs=EXACT)
