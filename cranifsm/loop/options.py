"""What a run's ``ControlLoop`` is given besides its pipeline: how the run ends (``LoopOptions``) and
what takes each tick's outcome (``TickSink``, ``TickRecorder``). Apart from ``loop`` so that the loop's
module holds the tick alone; ``cranifsm.loop.loop`` re-exports all three."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

from cranifsm.loop.clock import SIMULATED_WATCHDOG_TIMEOUT_S
from cranifsm.loop.tick import TickOutcome


class TickSink(Protocol):
    """Takes every tick's outcome: the run's table (``results.table.RunRecord``), a recording."""

    def tick(self, outcome: TickOutcome) -> None: ...


class TickRecorder(TickSink, Protocol):
    """A recording: every tick's outcome and every event (``recording.writer.Recorder``)."""

    def event(self, t_s: float, event: str, procedure_state: str, values: dict[str, Any]) -> None: ...


@dataclass
class LoopOptions:
    """How a run ends, fixed for the run (stopping a run from outside is ``ControlLoop.request_stop``)."""

    stop_after_fault_s: float | None = 1.0
    """End the run this long after entering fault (simulate has no operator to acknowledge); None:
    stay in fault until an acknowledgement or a stop request."""
    max_duration_s: float = 600.0
    end_at_s: float | None = None
    """End the run at this loop time whatever the state (the benchmark's fixed-length runs)."""
    watchdog_timeout_s: float = SIMULATED_WATCHDOG_TIMEOUT_S
    """Wall time without a tick after which the watchdog stops arm and spindle by itself. Simulated runs
    use ``SIMULATED_WATCHDOG_TIMEOUT_S``; under ``--realtime`` the pipeline sets it from the profile's gap
    limit (``safety.watchdog.realtime_timeout_s``)."""
