"""The tick's whole outcome, one frozen record (what it read and commanded are the procedure's
``io.TickInputs`` and ``io.Command``)."""

from __future__ import annotations

from typing import NamedTuple

from cranifsm.procedure.io import Command, TickInputs
from drivers.world import GroundTruth
from safety.codes import FaultCode
from safety.gate import GateMode, GateResult
from safety.monitor import Verdict


class TickOutcome(NamedTuple):
    """One tick's whole outcome, frozen: what was read, what the procedure commanded, what the gate
    let through and wrote, and what state the procedure and the safety monitor were in after it. The
    run's table (``results.table.RunRecord``), the recording's tick message
    (``recording.tick_message``) and so the summary are all built from it.

    ``state`` and ``stage`` are the procedure's after the tick's step; ``verdict`` is the monitor's
    check of this tick's inputs (stage 2); ``latched`` the monitor's latched code after the step (its
    own reported faults included); ``truth`` the simulated world's ground truth (None with real
    hardware). A ``NamedTuple``: immutable, and built in the tick for a fraction of a frozen
    dataclass's cost (measured: the record stage 19.7 -> 23.7 µs p50 with a frozen dataclass).
    """

    tick: int
    inputs: TickInputs
    command: Command
    mode: GateMode
    result: GateResult
    verdict: Verdict
    state: str
    """A ``State``'s text (the machine's own ``state``: no conversion in the tick)."""
    stage: str
    """A ``Stage``'s text."""
    latched: FaultCode | None
    truth: GroundTruth | None
