"""Loop clocks: the simulated clock's overrun accounting and the wall clock's pacing and overrun count.

These check behaviour (periods skipped, overruns counted, never early), not speed: the only wall-time
bound asserted is a lower one (a paced loop cannot finish early), which a loaded machine cannot break.
"""

from __future__ import annotations

import time

import pytest

from cranifsm.loop.clock import (
    DUTY_WINDOW_S,
    SPIN_BEFORE_DEADLINE_S,
    SPIN_FRACTION_MAX,
    SimClock,
    WallClock,
    spin_margin_s,
)

PERIOD_S = 0.005


def test_sim_clock_tick_without_overrun() -> None:
    clock = SimClock(PERIOD_S)
    clock.start()
    assert clock.end_tick() == (1, 0.0)
    assert clock.end_tick(extra_compute_s=0.004) == (1, 0.0)  # within its period: on time
    assert clock.overruns == 0


def test_sim_clock_overrun_skips_whole_periods() -> None:
    clock = SimClock(PERIOD_S)
    periods, late_s = clock.end_tick(extra_compute_s=0.050)  # 50 ms of compute in a 5 ms period
    assert late_s == pytest.approx(0.045)
    assert periods == 1 + 9  # 45 ms late: nine more periods pass with no new command
    assert clock.overruns == 1 and clock.missed_periods == 9


def test_wall_clock_paces_ticks() -> None:
    clock = WallClock(PERIOD_S)
    start = time.perf_counter()
    clock.start()
    for _ in range(20):
        clock.end_tick()
    assert time.perf_counter() - start >= 20 * PERIOD_S * 0.999


def test_wall_clock_counts_a_real_overrun() -> None:
    clock = WallClock(PERIOD_S)
    clock.start()
    clock.end_tick()
    periods, late_s = clock.end_tick(extra_compute_s=0.030)  # burns 30 ms of real time
    assert late_s >= 0.030 - PERIOD_S
    assert periods >= 1 + 4
    assert clock.overruns >= 1


def test_wall_clock_collects_one_start_per_tick_late_ones_included() -> None:
    """The benchmark's jitter comes from these: the first tick's start, then one start per tick, on
    time or late, each at or after its deadline (the lower bound again: never early)."""
    clock = WallClock(PERIOD_S)
    starts: list[float] = []
    clock.tick_starts_s = starts
    clock.start()
    first = starts[0]
    clock.end_tick()
    clock.end_tick(extra_compute_s=0.012)  # late: 12 ms of compute in a 5 ms period
    for _ in range(3):
        clock.end_tick()
    assert len(starts) == 1 + 5
    assert starts == sorted(starts)
    assert starts[1] >= first + PERIOD_S
    assert starts[2] >= first + 0.012  # the late tick's start is when it ended, not its deadline


def test_a_long_first_tick_is_not_late_and_the_schedule_starts_at_its_end() -> None:
    """No command is in force before the first tick (the arm holds): its own compute, the run's start,
    has no deadline; the next tick starts at once and keeps the period from there."""
    clock = WallClock(PERIOD_S)
    starts: list[float] = []
    clock.tick_starts_s = starts
    clock.start()
    time.sleep(3 * PERIOD_S)  # a first tick three periods long
    ended = time.perf_counter()
    assert clock.end_tick() == (1, 0.0)
    assert clock.overruns == 0
    clock.end_tick()
    assert starts[2] >= ended + PERIOD_S  # the next deadline is a period after the first tick's end


def test_an_injected_overrun_in_the_first_tick_is_counted() -> None:
    clock = WallClock(PERIOD_S)
    clock.start()
    periods, late_s = clock.end_tick(extra_compute_s=0.012)
    assert clock.overruns == 1 and periods >= 2 and late_s >= 0.012 - PERIOD_S


@pytest.mark.parametrize("rate_hz", [100, 200, 500, 1000, 2000, 4000, 8000])
def test_the_spin_before_a_deadline_is_a_bounded_share_of_any_period(rate_hz: int) -> None:
    """The spin is CPU the thread holds under SCHED_FIFO, which the kernel's real-time throttle counts:
    at most ``SPIN_FRACTION_MAX`` of a period at any rate (the former 0.5 ms was half of a 1 kHz
    period), and never longer than the wake-up it absorbs."""
    period_s = 1.0 / rate_hz
    margin_s = spin_margin_s(period_s)
    assert 0.0 < margin_s <= SPIN_FRACTION_MAX * period_s + 1e-15
    assert margin_s <= SPIN_BEFORE_DEADLINE_S


def test_the_wall_clock_sleeps_all_of_an_idle_period_but_its_spin(monkeypatch: pytest.MonkeyPatch) -> None:
    """What the clock asks to sleep is the period's rest less the spin margin: at 1 kHz, with no
    compute, at least 0.9 ms of every 1 ms."""
    period_s = 0.001
    asked: list[float] = []
    real_sleep = time.sleep

    def recording_sleep(seconds: float) -> None:
        asked.append(seconds)
        real_sleep(seconds)

    clock = WallClock(period_s)
    monkeypatch.setattr("cranifsm.loop.clock.time.sleep", recording_sleep)
    clock.start()
    clock.end_tick()  # the first tick: the schedule starts at its end
    for _ in range(50):
        clock.end_tick()
    # A tick that a loaded machine made late does not sleep; one on time is enough. The former 0.5 ms
    # spin asked for at most 0.5 ms.
    assert asked
    assert max(asked) >= period_s - spin_margin_s(period_s) - 0.0002


def test_the_wall_clock_measures_its_threads_cpu_share_per_second() -> None:
    """``duty_max`` is the loop thread's largest CPU share over a whole window: None until one ends,
    then a share of one CPU. An idle 1 kHz loop holds the CPU only for its spin and its own few
    microseconds of bookkeeping a tick (a thread cannot be charged more CPU than it ran, so a loaded
    machine only lowers the figure: this bounds the measurement, not the spin, which the tests above
    bound)."""
    clock = WallClock(0.001)
    clock.start()
    clock.end_tick()
    assert clock.duty_max is None
    end_s = time.perf_counter() + 1.3 * DUTY_WINDOW_S
    while time.perf_counter() < end_s:
        clock.end_tick()
    assert clock.duty_max is not None
    assert 0.0 <= clock.duty_max < 0.4
