"""The monitor's verdict and its one decision: the faults a tick (or a report) shows, ordered by
severity (``codes.SEVERITY``), the most severe latched when the monitor is clear.

Pure: ``decide`` takes the trips and the latch held so far and returns the verdict; the monitor keeps
the latch (``Verdict.latched``). ``safety.monitor`` re-exports every public name.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from safety.codes import SEVERITY, FaultCode


@dataclass(frozen=True, slots=True)
class Trip:
    code: FaultCode
    detail: str
    values: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class Verdict:
    """``trips``: faults that showed in this check (or this report), most severe first. ``latched``:
    the code held until acknowledged (None when clear); when the monitor was clear it is
    ``trips[0].code``, and the other trips are further faults. ``stop``: motion must stop this tick."""

    trips: tuple[Trip, ...]
    latched: FaultCode | None

    @property
    def stop(self) -> bool:
        return self.latched is not None


CLEAR = Verdict((), None)


def decide(trips: list[Trip], latched: FaultCode | None) -> Verdict:
    """The one decision: order ``trips`` by severity (in place, most severe first; equal severities
    keep the order they were found in), latch the most severe when ``latched`` is None (clear)."""
    if not trips:
        return CLEAR if latched is None else Verdict((), latched)
    trips.sort(key=lambda t: SEVERITY[t.code], reverse=True)
    if latched is None:
        latched = trips[0].code
    return Verdict(tuple(trips), latched)
