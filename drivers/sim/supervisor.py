"""The simulated supervisor at the milling-cutter box: a person with a foot on the pedal.

As in the paper's set-up, a supervisor holds the cutter box's pedal so the spindle may turn. They press
it ``PEDAL_REACTION_S`` after the procedure enters engagement and hold it; they let go as soon as the
procedure enters retraction, fault or done (the pedal is a dead man's switch, never held by default).
An injected ``pedal_release`` is handled by the world on top of this.

The supervisor's patience is bounded: a run still going after ``GIVE_UP_S`` of simulated time (a very
long path, bone so hard the feed all but stops, the slowest motions every profile range allows) is
aborted at the console, once, so every simulated run ends, in ``fault`` with ``operator_abort``, before
the control loop's own time limit (``MAX_RUN_S``) would end it with an error.
"""

from __future__ import annotations

from drivers.scenario_ranges import MAX_RUN_S
from drivers.sim.faults import TIME_EPSILON_S

PEDAL_REACTION_S = 0.3
"""A person's reaction time from seeing the phase change to pressing the pedal."""

PRESS_PHASES = frozenset({"engagement"})
RELEASE_PHASES = frozenset({"retraction", "fault", "done"})

GIVE_UP_MARGIN_S = 60.0
"""The abort comes this long before the loop's time limit: the run ends 1 s after a fault, and even an
operator script that acknowledges it has a minute to retract."""

GIVE_UP_S = MAX_RUN_S - GIVE_UP_MARGIN_S
"""Simulated time after which the supervisor presses abort (540 s)."""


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

    @staticmethod
    def gives_up(t_s: float) -> bool:
        """Whether the supervisor has run out of patience at ``t_s``."""
        return t_s >= GIVE_UP_S - TIME_EPSILON_S

    def pedal_held(self, t_s: float) -> bool:
        """Whether the supervisor's foot is on the pedal at ``t_s``."""
        press_at = self._press_at_s
        return press_at is not None and t_s >= press_at - TIME_EPSILON_S
