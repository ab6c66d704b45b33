"""The kernel's real-time throttle, as one line for the real-time report and the benchmark.

Linux lets SCHED_FIFO threads run at most ``kernel.sched_rt_runtime_us`` of every
``kernel.sched_rt_period_us`` (by default 950,000 of 1,000,000 µs); a real-time thread that has used
that much in a period is stopped until the period ends, so that a runaway real-time thread cannot lock
the machine. For a control loop it is a stall of up to the period's rest: measured here, a thread
busy all the time lost 50 ms every second, and a 1 kHz loop that spun 0.5 ms before each deadline
(74–95 % of its CPU a second) was stopped for up to 41 ms; the clock's spin is now bounded
(``loop.clock.spin_margin_s``: 35–46 % at 1 kHz), and stolen time still counts against it. A
dedicated controller usually sets ``sched_rt_runtime_us = -1`` (no throttle) with the loop on an
isolated CPU; cranifsm only reports the setting and never changes it (docs/benchmark.md).
"""

from __future__ import annotations

from pathlib import Path

RT_RUNTIME_PATH = Path("/proc/sys/kernel/sched_rt_runtime_us")
RT_PERIOD_PATH = Path("/proc/sys/kernel/sched_rt_period_us")


def rt_throttle(runtime_path: Path = RT_RUNTIME_PATH, period_path: Path = RT_PERIOD_PATH) -> str:
    """ "950000 of 1000000 us" (real-time threads may run that much of each period), "off" (runtime
    -1: no throttle), or "unknown" (not Linux, or the files unreadable)."""
    try:
        runtime_us = int(runtime_path.read_text().strip())
        period_us = int(period_path.read_text().strip())
    except (OSError, ValueError):
        return "unknown"
    if runtime_us < 0:
        return "off"
    return f"{runtime_us} of {period_us} us"
