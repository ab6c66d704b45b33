"""Positioning: move from wherever the arm is to the approach pose above the burr hole on a
trapezoidal straight-line move, come to rest there, and tare the force sensor. The approach pose is
above the insertion point, inside the hole clear of its rim (``cranifsm.procedure.insertion_point``)."""

from __future__ import annotations

from cranifsm.control.base import observe_arm
from cranifsm.errors import ProcedureError
from cranifsm.motion.trajectory import LinearMove
from cranifsm.procedure.insertion_point import INSERTION_POINT_MM
from cranifsm.procedure.io import Command
from cranifsm.procedure.machine import ProcedureModel
from cranifsm.vocabulary import Stage
from safety.codes import FaultCode


def enter(p: ProcedureModel) -> None:
    i = p._in
    assert i is not None and i.tool_pose is not None
    p.motion.reset(i.tool_pose)
    positioning = p.profile.positioning
    goal = p.motion.frame.to_base(INSERTION_POINT_MM, 0.0, positioning.approach_height_mm)
    p._move = LinearMove(
        start_m=i.tool_pose[:3, 3].copy(),
        goal_m=goal,
        max_velocity_m_s=positioning.speed_mm_s / 1000.0,
        max_acceleration_m_s2=positioning.acceleration_mm_s2 / 1000.0,
    )
    p._at_rest_since_s = None
    p._set_stage(Stage.MOVING)


def step(p: ProcedureModel) -> Command:
    i = p._in
    assert i is not None and p._move is not None
    if i.tool_pose is None or i.jacobian is None:
        return Command.hold(p._spindle)
    elapsed = p._t_s - p._state_entered_s
    position, velocity = p._move.sample(elapsed)
    qd = p.motion.track(i.tool_pose, i.jacobian, position, velocity)
    if i.joints is not None:  # the arm's lag, measured for the feed loop's gains (control.arm_lag)
        observe_arm(p.controller, p._t_s, qd, i.joints.velocities_rad_s)
    if p.tare.rejected is not None:
        raise ProcedureError(FaultCode.SENSOR_INVALID, p.tare.rejected)
    if elapsed >= p._move.duration_s and p.at_approach_pose() and p.arm_at_rest():
        if p._at_rest_since_s is None:
            p._at_rest_since_s = p._t_s
        if (
            p._t_s - p._at_rest_since_s >= p.profile.positioning.settle_s and not p.tare.active
        ) and not p.tare.done:
            p.tare.begin(p.profile.positioning.tare_samples)
            p._set_stage(Stage.TARING)
    else:
        p._at_rest_since_s = None
    return Command(qd, p._spindle)
