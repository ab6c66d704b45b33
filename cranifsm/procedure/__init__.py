"""The procedure state machine (``transitions``): its model (``machine``), each state's logic
(``phases``), the transitions as data (``states``), joined in ``procedure.Procedure``."""

from cranifsm.procedure.machine import FaultRecord, ProcedureConfig
from cranifsm.procedure.procedure import Procedure
from cranifsm.procedure.states import FINAL_STATES, STATES, TRANSITIONS

__all__ = [
    "FINAL_STATES",
    "STATES",
    "TRANSITIONS",
    "FaultRecord",
    "Procedure",
    "ProcedureConfig",
]
