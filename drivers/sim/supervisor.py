"""The simulated supervisor at the milling-cutter box: a person with a foot on the pedal.

As in the paper's set-up, a supervisor holds the cutter box's pedal so the spindle may turn. They press
it ``PEDAL_REACTION_S`` after the procedure enters engagement and hold it; they let go as soon as the
procedure enters retraction, fault or done (the pedal is a dead man's switch, never held by default).
An injected ``pedal_release`` is handled by the world on top of this.
"""

from __future__ import annotations

from drivers.sim.faults import TIME_EPSILON_S

PEDAL_REACTION_S = 0.3
"""A person's reaction time from seeing the phase change to pressing the pedal."""

PRESS_PHASES = frozenset({"engagement"})
RELEASE_PHASES = frozenset({"retraction", "fault", "done"})


class Supervisor:
    """When the pedal is held, from the phase changes the procedure reports."""

    __slots__ = ("_press_at_s",)

    def __init__(self) -> None:
        self._press_at_s: float | None = None

    def on_phase(self, phase: str, t_s: float) -> None:
        """React to the procedure entering ``phase`` at ``t_s`` (every entry, not only the first)."""
        if phase in PRESS_PHASES:
            if self._press_at_s is None:
                self._press_at_s = t_s + PEDAL_REACTION_S
        elif phase in RELEASE_PHASES:
            self._press_at_s = None

    def pedal_held(self, t_s: float) -> bool:
        """Whether the supervisor's foot is on the pedal at ``t_s``."""
        press_at = self._press_at_s
        return press_at is not None and t_s >= press_at - TIME_EPSILON_S
