"""Retraction: the spindle off, unload the sheath (lower until the vertical force is gone), move along
the path into a hole (on past a completed path's end, or back along the kerf after a fault), then
lift out to the approach height."""

from __future__ import annotations

from cranifsm.procedure.io import SPINDLE_OFF, Command
from cranifsm.procedure.machine import PATH_END_MARGIN_MM, ProcedureModel
from cranifsm.vocabulary import Stage


def enter(p: ProcedureModel) -> None:
    p._retracting_after_fault = bool(p.faults)
    p._spindle = SPINDLE_OFF
    path = p._path()
    p._path_completed = p._path_completed or (
        path is not None and path.s_mm >= p.config.path_mm + PATH_END_MARGIN_MM
    )
    p._unload_start_height_mm = path.height_mm if path is not None else 0.0
    if p._in is not None and p._in.tool_pose is not None:
        p.motion.reset(p._in.tool_pose)
    p._set_stage(Stage.UNLOAD)


def step(p: ProcedureModel) -> Command:
    i = p._in
    path = p._path()
    r = p.profile.retraction
    if i is None or path is None:
        return Command.hold(p._spindle)
    slowdown_s = p.profile.insertion.slowdown_s
    if p._stage == Stage.UNLOAD:
        lowered = p._unload_start_height_mm - path.height_mm
        # Bounded by geometry, whatever the sensor reads: never below the dura floor (with a margin
        # for the arm's lag), so the unload cannot press the sheath onto the dura.
        above_floor = path.height_mm > p.unload_floor_mm
        # The sheath's load is the reading less the sensor's drift since the tare, as the controllers
        # hold it: a tare a minute and a half old at 0.2 N/min reads +0.3 N on a free sheath (envelope
        # seed 1236: +0.26 N observed, the foot free past the path's end, so the unload never saw its
        # 0.2 N and lowered 0.67 mm into the hole, to the floor).
        unloaded = i.held_vertical_n <= r.unload_force_n
        if unloaded or lowered >= r.max_unload_mm or not above_floor:
            p._set_stage(Stage.EXIT if p._path_completed else Stage.BACKTRACK)
        else:
            return p._velocity(0.0, -r.speed_mm_s)
    if p._stage == Stage.EXIT:
        # A completed path ends in a hole (a closed craniotomy path ends at its burr hole): move on
        # into it, clear of the bone's end, before lifting out.
        remaining = p.config.path_mm + r.exit_beyond_path_mm - path.s_mm
        if remaining <= r.arrival_tolerance_mm:
            p._set_stage(Stage.LIFT)
        else:
            return p._velocity(min(r.speed_mm_s, remaining / slowdown_s), 0.0)
    if p._stage == Stage.BACKTRACK:
        remaining = path.s_mm - r.backtrack_to_mm
        if remaining <= r.arrival_tolerance_mm:
            p._set_stage(Stage.LIFT)
        else:
            return p._velocity(-min(r.speed_mm_s, remaining / slowdown_s), 0.0)
    remaining = p.profile.positioning.approach_height_mm - path.height_mm
    if remaining <= 0.0:
        return p._hold()
    return p._velocity(0.0, min(r.speed_mm_s, remaining / slowdown_s))
