"""The procedure state machine (``transitions``) and its phase logic."""

from cranifsm.procedure.procedure import Procedure, ProcedureConfig
from cranifsm.procedure.states import FINAL_STATES, STATES, TRANSITIONS

__all__ = ["FINAL_STATES", "STATES", "TRANSITIONS", "Procedure", "ProcedureConfig"]
