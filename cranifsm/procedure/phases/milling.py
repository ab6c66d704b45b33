"""Milling: the milling controller holds both forces along the path (feed and vertical velocities
from the measured forces) until the path's end."""

from __future__ import annotations

from cranifsm.control.contact import CUT_VERTICAL_FRACTION_EVENT
from cranifsm.procedure.io import Command
from cranifsm.procedure.machine import ProcedureModel


def enter(p: ProcedureModel) -> None:
    # No controller reset here: the vertical loop carries on from engagement without a bump.
    p.milling_started_s = p._t_s


def step(p: ProcedureModel) -> Command:
    i = p._in
    assert i is not None
    out = p.controller.mill(p._t_s, i.feed_force_n, i.vertical_force_n)
    if out.cut_vertical_fraction != p.cut_vertical_fraction:
        # The vertical loop's new estimate of the cut's component (control.contact): the summary's
        # measured vertical force is the contact the controller saw (results.summary).
        p.cut_vertical_fraction = out.cut_vertical_fraction
        p._emit(CUT_VERTICAL_FRACTION_EVENT, p._t_s, {"fraction": out.cut_vertical_fraction})
    return p._velocity(out.feed_velocity_mm_s, out.vertical_velocity_mm_s)
