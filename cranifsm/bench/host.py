"""The host's own stalls: how long this machine takes a real-time thread away when no loop runs on it.

``cranifsm bench --procedures`` judges whole real-time procedures by their late ticks and their longest
gap between two ticks. Those figures are the loop's and the machine's together: a virtual machine's
vCPU can be descheduled by its hypervisor (steal), the kernel runs interrupts and its own threads on
the loop's CPU, and Linux's real-time throttling (``kernel.sched_rt_runtime_us``, by default 950 ms of
every 1 s) stops a SCHED_FIFO thread that has run for that long, however important. None of it is the
loop's code, and a loop cannot be faster than the CPU it is given. So that a procedure's late ticks can
be told apart from the host's, :func:`probe_stalls` measures the host alone, before and after the
procedures: a thread with the loop's scheduling (SCHED_FIFO at ``LOOP_PRIORITY``, pinned to the CPU a
loop would take) works ``PROBE_BUSY_SHARE`` of each period and sleeps the rest, like a 1 kHz loop, and
counts every stretch in which it lost the CPU: a step of its own clock longer than ``STALL_MS`` while it
worked, or a wake-up later than ``STALL_MS`` after its deadline.

Measured on the development VM (2 vCPUs, idle, root, SCHED_FIFO applied): 20 s at 50 % busy saw
20–57 stalls above 2 ms and a longest of 7–10 ms; the same thread busy 100 % of the time saw a 50 ms
stall every second, the real-time throttle's. A host with stalls longer than the gap limit (tens of
ms) will end some real-time procedures in ``loop_overrun``, whatever the loop does: the benchmark's
``host`` figures say whether the host was such a machine while it ran.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass
from typing import Any, Final

from cranifsm.loop.realtime import LOOP_PRIORITY, cpu_preference, system_calls
from cranifsm.loop.rt_throttle import rt_throttle

PROBE_S: Final = 10.0
"""How long each probe runs (s): long enough to meet the real-time throttle's period (1 s) ten times
and a host's stalls of a few per second dozens of times, short beside the procedures (~100 s each)."""

PROBE_PERIOD_S: Final = 0.001
"""The probe's period (s): the fastest loop's (1 kHz)."""

PROBE_BUSY_SHARE: Final = 0.5
"""The share of each period the probe works: a 1 kHz loop's compute (about 0.3 ms) and its spin before
the deadline (0.5 ms) together, less than the 95 % the real-time throttle allows, so that the probe sees
the host's stalls, not the throttle it would itself provoke by spinning without a pause."""

STALL_MS: Final = 1.0
"""A stall is a loss of the CPU longer than this (ms): one period of the 1 kHz loop, the shortest that
makes one of its ticks late."""

MS_PER_S: Final = 1000.0


@dataclass(frozen=True)
class HostStalls:
    """One probe's figures: how long it ran, how it was scheduled, and the stalls it met."""

    probe_s: float
    scheduling: str
    """"SCHED_FIFO priority P on CPU N", or why not (the probe then measures an ordinary thread)."""
    rt_throttle: str
    """The kernel's real-time throttle (``realtime.rt_throttle``), "off", or "unknown"."""
    stalls: int
    """Stalls longer than ``STALL_MS``."""
    max_stall_ms: float
    stalled_ms: float
    """The time lost to those stalls, summed (ms)."""

    def as_dict(self) -> dict[str, Any]:
        return {
            "probe_s": self.probe_s,
            "scheduling": self.scheduling,
            "rt_throttle": self.rt_throttle,
            "stalls_over_1ms": self.stalls,
            "stalls_per_min": round(self.stalls * 60.0 / self.probe_s, 1) if self.probe_s else None,
            "max_stall_ms": round(self.max_stall_ms, 2),
            "stalled_ms": round(self.stalled_ms, 2),
        }


def probe_stalls(probe_s: float = PROBE_S) -> HostStalls:
    """Run the probe (module docstring) for ``probe_s`` on a thread of its own and return its figures.
    The calling thread's scheduling and CPU set are untouched: the probe's die with its thread."""
    if not probe_s > 0.0:
        raise ValueError(f"probe_s must be positive, got {probe_s!r}")
    out: list[HostStalls] = []
    thread = threading.Thread(target=lambda: out.append(_probe(probe_s)), name="cranifsm-host-probe")
    thread.start()
    thread.join()
    return out[0]


def _probe(probe_s: float) -> HostStalls:
    scheduling = _schedule_like_a_loop()
    stall_s = STALL_MS / MS_PER_S
    busy_s = PROBE_BUSY_SHARE * PROBE_PERIOD_S
    now = time.perf_counter
    stalls: list[float] = []
    start = deadline = now()
    end = start + probe_s
    while deadline < end:
        busy_until = deadline + busy_s
        t = now()
        while t < busy_until:
            t_next = now()
            if t_next - t > stall_s:
                stalls.append(t_next - t)
            t = t_next
        deadline += PROBE_PERIOD_S
        remaining = deadline - now()
        if remaining > 0.0:
            time.sleep(remaining)
        late = now() - deadline
        if late > stall_s:
            stalls.append(late)
            deadline = now()  # a missed deadline is skipped, as the loop's clock skips it
    return HostStalls(
        probe_s=round(now() - start, 2),
        scheduling=scheduling,
        rt_throttle=rt_throttle(),
        stalls=len(stalls),
        max_stall_ms=max(stalls, default=0.0) * MS_PER_S,
        stalled_ms=sum(stalls) * MS_PER_S,
    )


def _schedule_like_a_loop() -> str:
    """SCHED_FIFO at the loop's priority, pinned to the CPU a loop would take first; what was done."""
    calls = system_calls()
    notes = []
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(LOOP_PRIORITY))
        notes.append(f"SCHED_FIFO priority {LOOP_PRIORITY}")
    except OSError as exc:
        notes.append(f"ordinary scheduling (SCHED_FIFO refused: {exc.strerror})")
    allowed = os.sched_getaffinity(0)
    cpu = cpu_preference(set(allowed), calls.isolated_cpus())[0]
    try:
        os.sched_setaffinity(0, {cpu})
        notes.append(f"on CPU {cpu}")
    except OSError as exc:
        notes.append(f"unpinned ({exc.strerror})")
    return " ".join(notes)


def format_host(label: str, stalls: HostStalls) -> str:
    """One line for the benchmark's text output."""
    d = stalls.as_dict()
    return (
        f"  host {label}: {d['stalls_over_1ms']} stalls > {STALL_MS:g} ms in {d['probe_s']} s "
        f"({d['stalls_per_min']}/min), longest {d['max_stall_ms']} ms; {d['scheduling']}; "
        f"real-time throttle {d['rt_throttle']}"
    )
