"""The latched fault's reaction as the loop carries it out (``safety.reaction.Relief`` decides it):
the gate's mode and the command for each tick in fault, and the events that report it.

In the latch tick a hold (the feed stops first); then, for a force fault, the relief's bounded motion
through the resolved rate (``GateMode.RELIEVE``: the gate checks it never feeds forward or moves down),
unless the arm itself is faulted; then hold. Each relieve reaction that ends is reported as a
``reaction_ended`` event, one still under way at the run's end as ``reaction_unfinished``, so that
``cranifsm report`` rebuilds the summary's ``reactions`` from the events.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict
from typing import Any

from cranifsm.motion.reference import Motion
from cranifsm.procedure.io import SPINDLE_OFF, Command, TickInputs
from drivers.types import Role
from safety.codes import FaultCode
from safety.gate import GateMode
from safety.monitor import Verdict
from safety.reaction import ARM_CODES, Relief

NAN = math.nan

Emit = Callable[[str, float, dict[str, Any]], None]


class FaultReaction:
    """One run's reactions: ``react`` in every tick with a latched fault, ``acknowledged`` when the
    operator's acknowledgement cleared it, ``report_unfinished`` at the run's end. ``relief`` is the
    run's ``Relief`` (its ``summary()`` is the summary's ``reactions``)."""

    def __init__(self, relief: Relief, motion: Motion, period_s: float, emit: Emit) -> None:
        self.relief = relief
        self._motion = motion
        self._period_s = period_s
        self._emit = emit
        self._reacting = False
        self._reported = 0

    def react(
        self, code: FaultCode, inputs: TickInputs, verdict: Verdict, t_s: float, command: Command
    ) -> tuple[GateMode, Command]:
        """The gate's mode and the command for this tick of the latched fault ``code`` (module
        docstring); ``command`` is the procedure's, kept for a hold."""
        relief = self.relief
        if not self._reacting:
            self._reacting = True
            relief.latched(code, t_s)
            self._emit("reaction", t_s, {"code": str(code), "reaction": relief.reaction.value})
        j, path = inputs.joints, inputs.path
        arm_ok = (
            Role.ARM not in inputs.read_errors
            and j is not None
            and not j.fault
            and not any(trip.code in ARM_CODES for trip in verdict.trips)
        )
        move = relief.step(
            t_s,
            arm_ok=arm_ok,
            height_mm=path.height_mm if path is not None else NAN,
            s_mm=path.s_mm if path is not None else NAN,
            vertical_n=inputs.vertical_force_n,
        )
        self._report_ended(t_s)
        if move is None or inputs.tool_pose is None or inputs.jacobian is None:
            return GateMode.LATCHED, command
        qd = self._motion.velocity(
            inputs.tool_pose, inputs.jacobian, move.feed_mm_s, 0.0, move.vertical_mm_s, self._period_s
        )
        relieve = Command(
            qd, SPINDLE_OFF, feed_velocity_mm_s=move.feed_mm_s, vertical_velocity_mm_s=move.vertical_mm_s
        )
        return GateMode.RELIEVE, relieve

    def acknowledged(self, t_s: float) -> None:
        """The latch was cleared at ``t_s``: the reaction under way ends; the next latch starts anew."""
        self.relief.acknowledged(t_s)
        self._report_ended(t_s)
        self._reacting = False

    def report_unfinished(self, t_s: float) -> None:
        """At the run's end (a stop request, ``end_at_s``) a reaction still under way: its record so far
        as a ``reaction_unfinished`` event, as the summary's ``reactions`` lists it."""
        reliefs = self.relief.summary()
        if len(reliefs) > len(self.relief.records):
            self._emit("reaction_unfinished", t_s, asdict(reliefs[-1]))

    def _report_ended(self, t_s: float) -> None:
        """A ``reaction_ended`` event for each relieve reaction that ended since the last call (a hold
        is whole in its ``reaction`` event), carrying its whole record but ``ended_s`` (the event's
        time)."""
        for record in self.relief.records[self._reported :]:
            if record.end:
                values = {"reaction": record.reaction, "moved_mm": record.moved_mm, "end": record.end}
                values |= {"code": record.code, "latched_s": record.latched_s, "started_s": record.started_s}
                self._emit("reaction_ended", t_s, values)
        self._reported = len(self.relief.records)
