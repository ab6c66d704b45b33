"""Insertion: descend along the cutter's axis through the burr hole to just under the lower surface,
slowing over the last stretch; any contact on the way is a fault. The descent ends at the planned depth
or, sooner, where the reading shows the dura low enough in the burr hole for the real lower surface to
be there (``cranifsm.procedure.insertion_dura``: the real surface may be higher than planned). With
``operator_confirms`` wait at depth for the operator's confirm."""

from __future__ import annotations

import math

from cranifsm.errors import ProcedureError
from cranifsm.procedure.insertion_dura import descent_speed_cap_mm_s, dura_stop
from cranifsm.procedure.io import Command, TickInputs
from cranifsm.procedure.machine import ProcedureModel
from cranifsm.vocabulary import Stage
from safety.codes import FaultCode


def enter(p: ProcedureModel) -> None:
    p.insertion_dura_height_mm = math.nan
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
    on_dura = math.isfinite(p.insertion_dura_height_mm)
    if not on_dura and dura_stop(path.height_mm, i.vertical_force_n):
        # The foot is under the real lower surface: the descent ends here, not at the planned depth.
        p.insertion_dura_height_mm = path.height_mm
        p._emit(
            "insertion_dura",
            p._t_s,
            {"height_mm": path.height_mm, "vertical_n": i.vertical_force_n},
        )
        on_dura = True
    if p.config.operator_confirms:
        _await_confirmation(p, i)
    if on_dura:
        return p._velocity(0.0, 0.0)
    target = -p.profile.insertion_below_surface_mm
    remaining = path.height_mm - target
    ins = p.profile.insertion
    # Slow down over the last stretch so the cutter stops at depth rather than overshooting, and through
    # the zone where the dura may be met so that the stop on it adds little load.
    cap = min(ins.speed_mm_s, descent_speed_cap_mm_s(path.height_mm, ins.slowdown_s))
    vz = -min(cap, max(0.0, remaining) / ins.slowdown_s) if remaining > 0 else 0.0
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
