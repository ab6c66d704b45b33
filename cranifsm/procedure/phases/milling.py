"""Milling: the milling controller holds both forces along the path (feed and vertical velocities
from the measured forces) until the path's end."""

from __future__ import annotations

from cranifsm.procedure.io import Command
from cranifsm.procedure.machine import ProcedureModel


def enter(p: ProcedureModel) -> None:
    # No controller reset here: the vertical loop carries on from engagement without a bump.
    p.milling_started_s = p._t_s


def step(p: ProcedureModel) -> Command:
    i = p._in
    assert i is not None
    out = p.controller.mill(p._t_s, i.feed_force_n, i.vertical_force_n)
    return p._velocity(out.feed_velocity_mm_s, out.vertical_velocity_mm_s)
