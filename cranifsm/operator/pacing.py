"""Device time for the scripts that run no procedure (tare check, self-test).

``DeviceClock`` does what the control loop does between two ticks: it ends the tick on a clock (the
wall clock, paced like a real loop, or the fast simulated clock) and advances a simulated world by
the periods that passed. Device time is ``tick × period``, as in the loop. A safety watchdog on its own
thread holds the arm and stops the spindle if the script stops ticking (a hang), as in a run.
"""

from __future__ import annotations

from cranifsm.loop.clock import SIMULATED_WATCHDOG_TIMEOUT_S, Clock, SimClock, WallClock
from drivers.registry import Hardware
from safety.watchdog import Watchdog

REALTIME_WATCHDOG_PERIODS = 20
"""As a real-time run: the watchdog fires after this many periods without a tick."""


class DeviceClock:
    """Ticks device time at ``rate_hz``. Use as a context manager: it starts the watchdog on entry and
    stops it on exit. ``tick()`` waits out the period (on the wall clock) and steps the world."""

    def __init__(self, hardware: Hardware, rate_hz: float, realtime: bool) -> None:
        self.hardware = hardware
        self.period_s = 1.0 / rate_hz
        self.realtime = realtime
        self._clock: Clock = WallClock(self.period_s) if realtime else SimClock(self.period_s)
        self.ticks = 0
        timeout_s = REALTIME_WATCHDOG_PERIODS * self.period_s if realtime else SIMULATED_WATCHDOG_TIMEOUT_S
        self.watchdog = Watchdog(timeout_s, (hardware.arm.hold, hardware.cutter.stop))

    @property
    def t_s(self) -> float:
        """Device time: ticks × period."""
        return self.ticks * self.period_s

    def __enter__(self) -> DeviceClock:
        self.watchdog.start()
        self._clock.start()
        return self

    def __exit__(self, *_: object) -> None:
        self.watchdog.stop()

    def tick(self) -> None:
        """End this tick: kick the watchdog, wait for the next period, step the world."""
        self.watchdog.kick()
        periods, _late_s = self._clock.end_tick()
        world = self.hardware.world
        if world is not None:
            for _ in range(periods):
                world.step(self.period_s)
        self.ticks += periods

    @property
    def watchdog_tripped(self) -> bool:
        return self.watchdog.tripped
