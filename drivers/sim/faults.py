"""The fault schedule: which injected faults are active at a world time.

A scenario's fault counts from the *first* entry into its phase: it is active for
``at_s ≤ t − t_entry < end_s`` (``end_s`` infinite when the duration is left out) and never if the phase
is never entered. Entering a phase arms its faults as windows of absolute world time; the consumers
(sensor, arm, spindle, skull, software) ask whether a kind is active at a time. One-shot kinds
(``sensor_spike`` without a duration, ``loop_overrun``) keep their own "already fired" bookkeeping,
keyed by ``FaultWindow.index``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from drivers.world import FaultSpec

TIME_EPSILON_S = 1e-9
"""Tolerance on window edges. World time is a sum of steps, so 3.0 s may read 2.9999999999999996 s;
a window edge within a nanosecond of a tick belongs to that tick (start included, end excluded)."""


@dataclass(frozen=True, slots=True)
class FaultWindow:
    """One armed fault: active for ``start_s ≤ t < end_s`` of world time."""

    index: int
    """Position of the fault in the scenario's list (identifies it for one-shot bookkeeping)."""
    kind: str
    start_s: float
    end_s: float
    magnitude: float
    one_sample: bool
    """A ``sensor_spike`` without a duration: it lasts for one sensor sample."""
    axis: str = "both"
    """``sensor_drift`` and ``sensor_bias``: "feed", "vertical" or "both" force axes."""

    def active(self, t_s: float) -> bool:
        """Whether the fault acts at ``t_s``."""
        return self.start_s - TIME_EPSILON_S <= t_s < self.end_s - TIME_EPSILON_S

    def started(self, t_s: float) -> bool:
        """Whether the fault's onset is at or before ``t_s``."""
        return self.start_s - TIME_EPSILON_S <= t_s


class FaultSchedule:
    """The scenario's faults, armed phase by phase."""

    __slots__ = ("_by_kind", "_entries", "_faults", "armed")

    def __init__(self, faults: Sequence[FaultSpec]) -> None:
        self._faults = tuple(faults)
        self._entries: dict[str, float] = {}
        self._by_kind: dict[str, list[FaultWindow]] = {}
        self.armed = False
        """Whether any fault has been armed: while none is, the world skips every fault check."""

    def enter_phase(self, phase: str, t_s: float) -> None:
        """Record the entry into ``phase`` at ``t_s``; only the first entry arms the phase's faults."""
        if phase in self._entries:
            return
        self._entries[phase] = t_s
        for index, spec in enumerate(self._faults):
            if spec.phase != phase:
                continue
            window = FaultWindow(
                index=index,
                kind=spec.kind,
                start_s=t_s + spec.at_s,
                end_s=t_s + spec.end_s,  # inf + t is inf: no duration, no end
                magnitude=spec.effective_magnitude,
                one_sample=spec.kind == "sensor_spike" and spec.duration_s is None,
                axis=spec.effective_axis,
            )
            self._by_kind.setdefault(spec.kind, []).append(window)
            self.armed = True

    def phase_entry_s(self, phase: str) -> float | None:
        """The time of the first entry into ``phase``, or None if it was never entered."""
        return self._entries.get(phase)

    def windows(self, kind: str) -> list[FaultWindow]:
        """Every armed window of ``kind`` (active or not)."""
        return self._by_kind.get(kind, [])

    def is_active(self, kind: str, t_s: float) -> bool:
        """Whether any fault of ``kind`` is active at ``t_s``."""
        windows = self._by_kind.get(kind)
        if not windows:
            return False
        return any(w.active(t_s) for w in windows)

    def active(self, kind: str, t_s: float) -> list[FaultWindow]:
        """The faults of ``kind`` active at ``t_s``."""
        windows = self._by_kind.get(kind)
        if not windows:
            return []
        return [w for w in windows if w.active(t_s)]
