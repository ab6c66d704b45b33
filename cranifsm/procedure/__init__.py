"""The procedure state machine (``transitions``) and its phase logic."""

from cranifsm.procedure.procedure import (
    AWAIT_CONFIRM_ALIGNMENT,
    AWAIT_HOLD_PEDAL,
    FaultRecord,
    Procedure,
    ProcedureConfig,
)
from cranifsm.procedure.states import FINAL_STATES, STATES, TRANSITIONS

__all__ = [
    "AWAIT_CONFIRM_ALIGNMENT",
    "AWAIT_HOLD_PEDAL",
    "FINAL_STATES",
    "STATES",
    "TRANSITIONS",
    "FaultRecord",
    "Procedure",
    "ProcedureConfig",
]
