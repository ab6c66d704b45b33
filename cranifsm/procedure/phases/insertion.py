"""Insertion: descend along the cutter's axis through the burr hole to just under the lower surface,
slowing over the last stretch; any contact on the way is a fault. With ``operator_confirms`` wait at
depth for the operator's confirm."""

from __future__ import annotations

from cranifsm.errors import ProcedureError
from cranifsm.procedure.io import Command, TickInputs
from cranifsm.procedure.machine import ProcedureModel
from cranifsm.vocabulary import Stage
from safety.codes import FaultCode


def enter(p: ProcedureModel) -> None:
    p._set_stage(Stage.DESCENDING)


def step(p: ProcedureModel) -> Command:
    i = p._in
    assert i is not None
    path = p._path()
    limit = p.profile.insertion.contact_limit_n
    if abs(i.vertical_force_n) > limit or abs(i.feed_force_n) > limit:
        raise ProcedureError(
            FaultCode.INSERTION_CONTACT,
            f"unexpected contact while descending: feed {i.feed_force_n:+.2f} N, "
            f"vertical {i.vertical_force_n:+.2f} N beyond ±{limit} N",
        )
    if path is None:
        return Command.hold(p._spindle)
    if p.config.operator_confirms:
        _await_confirmation(p, i)
    target = -p.profile.insertion_below_surface_mm
    remaining = path.height_mm - target
    speed = p.profile.insertion.speed_mm_s
    # Slow down over the last millimetre so the cutter stops at depth rather than overshooting.
    vz = -min(speed, max(0.0, remaining) / p.profile.insertion.slowdown_s) if remaining > 0 else 0.0
    return p._velocity(0.0, vz)


def _await_confirmation(p: ProcedureModel, i: TickInputs) -> None:
    """At depth, wait for a console confirm. Only a press seen while already waiting counts (one made
    during the descent was read and dropped by an earlier tick), so the operator confirms what they
    see at depth."""
    if p._operator_confirmed:
        return
    confirm = i.console is not None and i.console.confirm_requested
    if p._stage == Stage.AWAITING_CONFIRM and confirm:
        p._operator_confirmed = True
        p._emit("operator_confirmed", p._t_s, {"state": p.state, "confirms": "alignment"})
    elif p._stage != Stage.AWAITING_CONFIRM and p.at_insertion_depth():
        p._set_stage(Stage.AWAITING_CONFIRM)
