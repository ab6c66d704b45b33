"""The procedure's names, written once: its states, the stages within a state, and what it waits for
from a person. ``StrEnum``: a member is its text, so JSON, recordings and logs carry the same bytes as
the plain strings did, and comparing against a member is comparing against its text.

Fault codes are ``safety.codes.FaultCode``; device roles are ``drivers.types.Role``.
"""

from __future__ import annotations

from enum import StrEnum


class State(StrEnum):
    """The procedure's states (``procedure.states`` holds the transitions between them)."""

    IDLE = "idle"
    POSITIONING = "positioning"
    INSERTION = "insertion"
    ENGAGEMENT = "engagement"
    MILLING = "milling"
    RETRACTION = "retraction"
    DONE = "done"
    ABORTED = "aborted"
    FAULT = "fault"


class Stage(StrEnum):
    """The stages within a state (``Procedure.stage``); ``NONE`` in a state that has none of its own."""

    NONE = ""
    MOVING = "moving"
    TARING = "taring"
    DESCENDING = "descending"
    SLIDING = "sliding"
    BACKING_OFF = "backing_off"
    AWAITING_CONFIRM = "awaiting_confirm"
    SPIN_UP = "spin_up"
    RAISING = "raising"
    PROBING = "probing"
    HOOKING = "hooking"
    SETTLING = "settling"
    UNLOAD = "unload"
    BACKTRACK = "backtrack"
    EXIT = "exit"
    LIFT = "lift"
    HOLDING = "holding"


class Awaited(StrEnum):
    """What the procedure waits for from a person (``Procedure.awaiting_operator``)."""

    CONFIRM_ALIGNMENT = "confirm_alignment"
    """At insertion depth: the operator confirms on the console that the cutter is inside the burr hole
    and aligned (only with ``ProcedureConfig.operator_confirms``)."""
    HOLD_PEDAL = "hold_pedal"
    """In engagement: the supervisor holds the pedal (``pedal_released`` trips after
    ``engagement.pedal_timeout_s``)."""
