"""Loop clocks. Loop time is always ``tick × period``; the clock only decides how long a tick lasts in
wall time.

``SimClock`` runs as fast as the CPU allows; an injected overrun (extra compute) makes the tick last
longer than its period, so whole periods pass with no new command, exactly as on a late real loop.
``WallClock`` paces ticks to the wall clock with ``time.perf_counter`` and counts the overruns it sees.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod

from cranifsm.loop.realtime import RealtimeReport, apply_realtime, lock_memory

SIMULATED_WATCHDOG_TIMEOUT_S = 5.0
"""The watchdog's timeout on the fast simulated clock. There the world moves only when the loop steps
it, so a silent loop exposes nothing: the watchdog only has to end a hung run. The timeout is the
host's longest stall it must ride through, not physics: a campaign worker on a 2-vCPU VM at load 20
was seen silent for 1.2–2 s, which the former 1 s turned into ``loop_overrun`` faults of honest
worlds. A real-time run's watchdog is the gap limit's (tens of ms)."""

SPIN_BEFORE_DEADLINE_S = 0.0001
"""The wall clock sleeps until this close to a deadline and then spins, for sub-millisecond jitter:
the SCHED_FIFO thread's wake-up from its sleep came 17 µs (p50), 35 µs (p99) and 124 µs (p99.9) after
the time asked for (5,000 sleeps, pinned, on this 2-vCPU VM at load 6.6), so 0.1 ms absorbs all but the
rarest wake-up. The spin is CPU time the thread holds under SCHED_FIFO, which the kernel's real-time
throttle counts (``rt_throttle``: 950,000 of every 1,000,000 µs by default): the former 0.5 ms held the
thread at 75–95 % of a CPU per second at 1 kHz, the throttle stopped it for the rest of each second that
passed 95 % ("sched: RT throttling activated"), and 5 of 10 whole 1 kHz procedures on a quiet host
(load 0.8) had a gap of 17–41 ms, one of them a ``loop_overrun``; with 0.1 ms the thread used 35–46 %."""
SPIN_FRACTION_MAX = 0.1
"""The spin never takes more than this fraction of a period (``spin_margin_s``), so that at any rate
the thread's share of its CPU is its compute plus at most 10 %, well below the throttle's 95 %."""
DUTY_WINDOW_S = 1.0
"""The window of the loop thread's CPU share (``WallClock.duty_max``): the real-time throttle's own
period (``kernel.sched_rt_period_us``, 1 s by default)."""


def spin_margin_s(period_s: float) -> float:
    """How long before each deadline the wall clock stops sleeping and spins (s):
    ``SPIN_BEFORE_DEADLINE_S``, at most ``SPIN_FRACTION_MAX`` of the period."""
    return min(SPIN_BEFORE_DEADLINE_S, SPIN_FRACTION_MAX * period_s)


class Clock(ABC):
    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.overruns = 0
        self.missed_periods = 0

    @abstractmethod
    def start(self) -> None:
        """Call once before the first tick."""

    @abstractmethod
    def end_tick(self, extra_compute_s: float = 0.0) -> tuple[int, float]:
        """Finish a tick; returns (periods that passed, ≥ 1, and how late the tick finished in s)."""


class SimClock(Clock):
    def start(self) -> None:
        pass

    def end_tick(self, extra_compute_s: float = 0.0) -> tuple[int, float]:
        # Simulated compute takes no time of its own; only an injected overrun makes a tick late.
        late_s = extra_compute_s - self.period_s
        if late_s <= 0.0:
            return 1, 0.0
        self.overruns += 1
        skipped = math.floor(late_s / self.period_s)
        self.missed_periods += skipped
        return 1 + skipped, late_s


class WallClock(Clock):
    """``realtime``: the hardware profile's ``[loop] realtime`` policy (``cranifsm.loop.realtime``;
    ``RealtimeNotPermittedError`` under "enforce"). The constructor locks the memory (slow, process-wide:
    before the loop starts its watchdog), ``start()`` applies the thread's measures (after the watchdog's
    thread has started, so that it keeps ordinary scheduling on every CPU).

    A tick is late when its compute ends after its deadline, a period after the previous one's. The
    first tick has none before it: no command of the run is in force while it runs (the arm is at
    rest, holding), so its own compute, which carries the run's start (the procedure's first events and
    their log lines: 1.1 ms measured at 1 kHz, load 17), is not counted late; the schedule starts at its
    end. An injected overrun (``extra_compute_s``) in the first tick is counted as in any other."""

    def __init__(self, period_s: float, realtime: str = "off") -> None:
        super().__init__(period_s)
        self.tick_starts_s: list[float] | None = None
        """Set to a list (the benchmark does) to collect the wall time (perf_counter, s) each tick starts."""
        self.realtime = realtime
        self.realtime_report: RealtimeReport | None = None
        """What ``start()`` applied (None before it)."""
        self.duty_max: float | None = None
        """The largest share of one CPU (0–1) the loop's thread used over a whole ``DUTY_WINDOW_S``
        (its compute, its spin and the world's step on a simulated world: the time the real-time
        throttle counts); None before the first window ends."""
        self._spin_s = spin_margin_s(period_s)
        self._window_end_s = 0.0
        self._window_cpu_s = 0.0
        lock_memory(realtime)

    def start(self) -> None:
        self.realtime_report = apply_realtime(self.realtime)
        self._deadline = time.perf_counter() + self.period_s
        self._window_end_s = self._deadline - self.period_s + DUTY_WINDOW_S
        self._window_cpu_s = time.thread_time()
        self._first_tick = True
        if self.tick_starts_s is not None:
            self.tick_starts_s.append(self._deadline - self.period_s)

    def end_tick(self, extra_compute_s: float = 0.0) -> tuple[int, float]:
        if extra_compute_s > 0.0:
            busy_until = time.perf_counter() + extra_compute_s
            while time.perf_counter() < busy_until:  # a real overrun: burn the time
                pass
        now = time.perf_counter()
        if now >= self._window_end_s:
            self._close_duty_window(now)
        if self._first_tick:
            self._first_tick = False
            if extra_compute_s <= 0.0 and now > self._deadline:
                self._deadline = now  # the schedule starts at the first tick's end (class docstring)
        late_s = now - self._deadline
        periods = 1
        if late_s > 0.0:
            # Deadlines already missed are skipped, not caught up, so the loop never runs in a burst.
            self.overruns += 1
            skipped = math.floor(late_s / self.period_s)
            self.missed_periods += skipped
            periods += skipped
            self._deadline += periods * self.period_s
            if self.tick_starts_s is not None:
                self.tick_starts_s.append(now)
            return periods, late_s
        remaining = self._deadline - now
        if remaining > self._spin_s:
            time.sleep(remaining - self._spin_s)
        while (woke := time.perf_counter()) < self._deadline:
            pass
        if self.tick_starts_s is not None:
            self.tick_starts_s.append(woke)
        self._deadline += self.period_s
        return 1, 0.0

    def _close_duty_window(self, now_s: float) -> None:
        """End the CPU-share window that ended by ``now_s`` (one ``thread_time`` read a second)."""
        cpu_s = time.thread_time()
        span_s = now_s - (self._window_end_s - DUTY_WINDOW_S)
        if span_s > 0.0:
            duty = (cpu_s - self._window_cpu_s) / span_s
            self.duty_max = duty if self.duty_max is None else max(self.duty_max, duty)
        self._window_cpu_s = cpu_s
        self._window_end_s = now_s + DUTY_WINDOW_S
