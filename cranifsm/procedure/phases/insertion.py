"""Insertion: descend along the cutter's axis through the burr hole to just under the lower surface,
slowing over the last stretch; any contact on the way is a fault. The descent ends at the planned depth
or, sooner, where the reading shows the dura low enough in the burr hole for the real lower surface to
be there (``cranifsm.procedure.insertion_dura``: the real surface may be higher than planned). The
descent is at the insertion point, inside the hole clear of its rim; at depth the cutter slides
forward under the edge to the path's planned start, stopping at the hole's wall if it meets it
(``cranifsm.procedure.insertion_point``). With ``operator_confirms`` wait there for the operator's
confirm."""

from __future__ import annotations

import math

from cranifsm.errors import ProcedureError
from cranifsm.procedure.edge_stop import BACK_OFF_MM, at_wall
from cranifsm.procedure.insertion_dura import descent_speed_cap_mm_s, dura_stop
from cranifsm.procedure.insertion_point import (
    SLIDE_FEED_LIMIT_N,
    SLIDE_SPEED_MM_S,
    slide_arrived,
    slide_velocity_mm_s,
)
from cranifsm.procedure.io import Command, TickInputs
from cranifsm.procedure.machine import ProcedureModel
from cranifsm.vocabulary import Stage
from safety.codes import FaultCode


def enter(p: ProcedureModel) -> None:
    p.insertion_dura_height_mm = math.nan
    p.insertion_slid = False
    p._wall_s_mm = math.nan
    p._set_stage(Stage.DESCENDING)


def step(p: ProcedureModel) -> Command:
    i = p._in
    assert i is not None
    path = p._path()
    limit = p.profile.insertion.contact_limit_n
    # While sliding at depth the burr may rest on the hole's wall up to the slide's own feed limit.
    sliding = p._stage in (Stage.SLIDING, Stage.BACKING_OFF)
    feed_limit = SLIDE_FEED_LIMIT_N if sliding else limit
    if abs(i.vertical_force_n) > limit or abs(i.feed_force_n) > feed_limit:
        doing = "sliding under the edge" if sliding else "descending"
        raise ProcedureError(
            FaultCode.INSERTION_CONTACT,
            f"unexpected contact while {doing}: feed {i.feed_force_n:+.2f} N beyond ±{feed_limit} N "
            f"or vertical {i.vertical_force_n:+.2f} N beyond ±{limit} N",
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
    vx = _slide(p, i, path.s_mm) if p.descent_over() else 0.0
    if p.config.operator_confirms:
        _await_confirmation(p, i)
    if on_dura:
        return p._velocity(vx, 0.0)
    target = -p.profile.insertion_below_surface_mm
    remaining = path.height_mm - target
    ins = p.profile.insertion
    # Slow down over the last stretch so the cutter stops at depth rather than overshooting, and through
    # the zone where the dura may be met so that the stop on it adds little load.
    cap = min(ins.speed_mm_s, descent_speed_cap_mm_s(path.height_mm, ins.slowdown_s))
    vz = -min(cap, max(0.0, remaining) / ins.slowdown_s) if remaining > 0 else 0.0
    return p._velocity(vx, vz)


def _slide(p: ProcedureModel, i: TickInputs, s_mm: float) -> float:
    """At depth: slide forward to the path's planned start, or back off the hole's wall once the feed
    reading shows it (``insertion_point``); the feed velocity (mm/s), 0 once the slide is over."""
    if p.insertion_slid:
        return 0.0
    if p._stage == Stage.DESCENDING:
        p._set_stage(Stage.SLIDING)
    if p._stage == Stage.SLIDING:
        if at_wall(i.feed_force_n):
            p._wall_s_mm = s_mm
            p._emit("insertion_wall", p._t_s, {"s_mm": s_mm, "feed_n": i.feed_force_n})
            p._set_stage(Stage.BACKING_OFF)
        elif slide_arrived(s_mm):
            p.insertion_slid = True
            return 0.0
        else:
            return slide_velocity_mm_s(s_mm, p.profile.insertion.slowdown_s)
    if s_mm > p._wall_s_mm - BACK_OFF_MM:
        return -SLIDE_SPEED_MM_S
    p.insertion_slid = True
    return 0.0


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
