"""A watchdog trip is the run's fault, reported before the monitor checks the tick's inputs: the
watchdog's own stop (the cutter's quick stop sets its spindle set-point to 0) must not be read first as
a spindle below its set-point (``spindle_fault``) while milling."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from cranifsm.runtime.execute import Run
from cranifsm.runtime.request import RunRequest, prepare
from safety.watchdog import Watchdog

DOG = Path(__file__).resolve().parents[2] / "profiles" / "dog.toml"
STALL_AT_KICK = 4200
"""21 s at 200 Hz: 2.8 s into milling (it starts at 18.2 s on the dog at 0.2 mm/s, after insertion's
slide under the edge)."""


def _zero_target(cutter_stop: Callable[[], None]) -> Callable[[], None]:
    """After the simulated cutter's quick stop, its set-point 0 rpm as a CiA 402 drive's quick stop
    leaves it (``drivers.cia402.driver``: target velocity 0); the simulated drive keeps it."""
    spindle = cutter_stop.__self__._world.spindle  # type: ignore[attr-defined]

    def zero() -> None:
        spindle.command = (False, 0.0)

    return zero


class StallingWatchdog(Watchdog):
    """A watchdog on a fake clock that sees the loop silent once, right after kick ``STALL_AT_KICK``
    (as its thread would between two ticks): its stop actions run then, before the next tick."""

    def __init__(self, timeout_s: float, stop_actions: Sequence[Callable[[], None]]) -> None:
        self.now_s = 0.0
        super().__init__(timeout_s, [*stop_actions, _zero_target(stop_actions[-1])], clock=lambda: self.now_s)
        self.kicks = 0

    def start(self) -> None:
        """No thread: ``kick`` steps the check."""

    def kick(self) -> None:
        super().kick()
        self.kicks += 1
        if self.kicks == STALL_AT_KICK:
            self.now_s += 2.0 * self.timeout_s
            self.check()


def test_a_watchdog_trip_in_milling_latches_loop_overrun_first() -> None:
    run = Run(prepare(RunRequest(DOG, 0.2)))
    run.hooks.watchdog = StallingWatchdog
    summary = run.execute().summary
    first = summary["faults"][0]
    assert (first["code"], first["state"]) == ("loop_overrun", "milling"), summary["faults"]
    assert "watchdog" in first["detail"]
    assert all(f["code"] != "spindle_fault" for f in summary["faults"]), summary["faults"]
