"""``Procedure``: the state machine's model (``machine``) with each state's logic (``phases``)."""

from __future__ import annotations

from typing import ClassVar

from cranifsm.procedure.io import SPINDLE_OFF, Command
from cranifsm.procedure.machine import PhaseEntry, PhaseStep, ProcedureModel
from cranifsm.procedure.phases import engagement, insertion, milling, positioning, retraction
from cranifsm.vocabulary import Stage, State


def _hold(p: ProcedureModel) -> Command:
    return p._hold()


def _enter_fault(p: ProcedureModel) -> None:
    p._spindle = SPINDLE_OFF
    p._set_stage(Stage.HOLDING)


def _enter_final(p: ProcedureModel) -> None:
    p._spindle = SPINDLE_OFF


class Procedure(ProcedureModel):
    """The procedure of one run. To add a state: a ``State`` member, its transitions in ``states``, a
    module in ``phases`` with ``enter`` and ``step``, and its two entries here."""

    PHASES: ClassVar[dict[str, PhaseStep]] = {
        State.IDLE: _hold,
        State.POSITIONING: positioning.step,
        State.INSERTION: insertion.step,
        State.ENGAGEMENT: engagement.step,
        State.MILLING: milling.step,
        State.RETRACTION: retraction.step,
        State.DONE: _hold,
        State.ABORTED: _hold,
        State.FAULT: _hold,
    }
    ENTRY: ClassVar[dict[str, PhaseEntry]] = {
        State.POSITIONING: positioning.enter,
        State.INSERTION: insertion.enter,
        State.ENGAGEMENT: engagement.enter,
        State.MILLING: milling.enter,
        State.RETRACTION: retraction.enter,
        State.FAULT: _enter_fault,
        State.DONE: _enter_final,
        State.ABORTED: _enter_final,
    }
