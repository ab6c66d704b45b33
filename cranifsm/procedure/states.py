"""The procedure's states and transitions, as data. Every transition names its guards.

    idle ─start→ positioning ─positioned→ insertion ─inserted→ engagement ─engaged→ milling
      milling ─path_complete→ retraction ─retracted→ done        (path completed)
                                          ─retracted→ aborted     (after a fault, path not completed)
    any active state ─fault_detected→ fault ─acknowledge→ retraction

``inserted`` has the guard ``operator_confirmed``: with ``ProcedureConfig.operator_confirms`` (off by
default) the cutter waits at insertion depth, stage ``awaiting_confirm``, until the operator confirms on
the console that it is inside the burr hole and aligned; only then does engagement start the spindle.
Off, the guard always passes. (The other point where the paper's operator acts, holding the pedal, is a
guard already: ``pedal_held`` before the spindle may come up to speed.)

``auto_transitions`` is off, so no ``to_<state>()`` can bypass a guard.
"""

from __future__ import annotations

from typing import Any

from cranifsm.vocabulary import State

STATES: tuple[str, ...] = tuple(state.value for state in State)
"""The machine's states as plain text (``transitions`` would name an enum state by its member name)."""
ACTIVE_STATES: tuple[str, ...] = tuple(
    s.value
    for s in (
        State.IDLE,
        State.POSITIONING,
        State.INSERTION,
        State.ENGAGEMENT,
        State.MILLING,
        State.RETRACTION,
    )
)
FINAL_STATES = frozenset({State.DONE, State.ABORTED})

TRANSITIONS: list[dict[str, Any]] = [
    {
        "trigger": "start",
        "source": State.IDLE.value,
        "dest": State.POSITIONING.value,
        "conditions": ["hardware_ready"],
    },
    {
        "trigger": "positioned",
        "source": State.POSITIONING.value,
        "dest": State.INSERTION.value,
        "conditions": ["at_approach_pose", "arm_at_rest", "sensor_tared"],
    },
    {
        "trigger": "inserted",
        "source": State.INSERTION.value,
        "dest": State.ENGAGEMENT.value,
        "conditions": ["at_insertion_depth", "operator_confirmed"],
    },
    {
        "trigger": "engaged",
        "source": State.ENGAGEMENT.value,
        "dest": State.MILLING.value,
        "conditions": ["spindle_at_speed", "pedal_held", "vertical_force_settled"],
    },
    {
        "trigger": "path_complete",
        "source": State.MILLING.value,
        "dest": State.RETRACTION.value,
        "conditions": ["path_end_reached"],
    },
    {
        "trigger": "retracted",
        "source": State.RETRACTION.value,
        "dest": State.DONE.value,
        "conditions": ["at_clear_pose", "spindle_stopped", "path_was_completed"],
    },
    {
        "trigger": "retracted",
        "source": State.RETRACTION.value,
        "dest": State.ABORTED.value,
        "conditions": ["at_clear_pose", "spindle_stopped"],
        "unless": ["path_was_completed"],
    },
    {
        "trigger": "fault_detected",
        "source": list(ACTIVE_STATES),
        "dest": State.FAULT.value,
        "before": "_latch_fault",
    },
    # A further trip while in fault is recorded but changes nothing (internal transition).
    {
        "trigger": "fault_detected",
        "source": State.FAULT.value,
        "dest": None,
        "before": "_record_further_fault",
    },
    {
        "trigger": "acknowledge",
        "source": State.FAULT.value,
        "dest": State.RETRACTION.value,
        "conditions": ["fault_acknowledged", "arm_can_move"],
    },
]

# The event each state's phase logic fires when its work is done (guards decide whether it may).
COMPLETION_EVENT: dict[str, str] = {
    State.POSITIONING: "positioned",
    State.INSERTION: "inserted",
    State.ENGAGEMENT: "engaged",
    State.MILLING: "path_complete",
    State.RETRACTION: "retracted",
}


def guards_of(trigger: str, source: str) -> list[str]:
    """The guards every transition of ``trigger`` from ``source`` shares: a cheap pre-check that lets
    the phase logic offer the event only when it can pass (the machine then picks the transition)."""
    shared: list[str] | None = None
    for t in TRANSITIONS:
        sources = t["source"] if isinstance(t["source"], list) else [t["source"]]
        if t["trigger"] == trigger and source in sources:
            conditions = list(t.get("conditions", []))
            shared = conditions if shared is None else [c for c in shared if c in conditions]
    if shared is None:
        raise KeyError(f"no transition {trigger!r} from {source!r}")
    return shared
