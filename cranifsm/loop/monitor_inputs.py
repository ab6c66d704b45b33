"""What the safety monitor sees of a tick: the tick's inputs and the procedure's state, as plain numbers
(``safety.monitor.MonitorInputs``; the safety layer imports nothing of the core)."""

from __future__ import annotations

import math

from cranifsm.procedure import Procedure
from cranifsm.procedure.io import TickInputs
from cranifsm.vocabulary import Stage, State
from drivers.types import Role
from safety.monitor import MonitorInputs

NAN = math.nan

TRAVEL_CHECK_STATES = frozenset({State.ENGAGEMENT, State.MILLING})
"""States in which the monitor's vertical travel check is active (``MonitorInputs.travel_check_active``)."""


def build_monitor_inputs(
    i: TickInputs, procedure: Procedure, forces_tared: bool, sample_age_s: float, overrun_s: float
) -> MonitorInputs:
    """The monitor's inputs for tick ``i``. ``sample_age_s``: how long since the last new force sample,
    in whole periods (so that exactly N periods compares equal to a limit of N periods);
    ``overrun_s``: the loop's lateness this tick."""
    w = i.wrench
    c = i.cutter
    state = procedure.state
    values = () if w is None else (w.fx_n, w.fy_n, w.fz_n, w.tx_nm, w.ty_nm, w.tz_nm)
    j = i.joints
    spindle_required = procedure.spindle_required
    errors = i.read_errors
    return MonitorInputs(
        t_s=i.t_s,
        forces_tared=forces_tared,
        feed_force_n=i.feed_force_n,
        vertical_force_n=i.vertical_force_n,
        sample_new=i.new_sample,
        sample_values=values,
        sample_age_s=sample_age_s,
        sample_overrange=w is not None and w.overrange,
        arm_comm_ok=Role.ARM not in errors,
        arm_fault=j is not None and j.fault,
        joint_positions_rad=j.positions_rad.tolist() if j is not None else None,
        joint_velocities_rad_s=j.velocities_rad_s.tolist() if j is not None else None,
        tool_jacobian_m_per_rad=i.jacobian[:3].tolist() if i.jacobian is not None else None,
        cutter_comm_ok=Role.CUTTER not in errors,
        cutter_fault=c is not None and c.fault,
        spindle_required=spindle_required,
        spindle_speed_rpm=c.spindle_speed_rpm if c is not None else NAN,
        spindle_setpoint_rpm=c.spindle_setpoint_rpm if c is not None else NAN,
        pedal_required=spindle_required,
        pedal_held=c is not None and c.pedal_held,
        console_ok=Role.CONSOLE not in errors,
        estop_pressed=i.console is not None and i.console.estop_pressed,
        abort_requested=i.console is not None and i.console.abort_requested,
        cutter_height_mm=i.path.height_mm if i.path is not None else NAN,
        # Limits in every phase: the travel limits hold in retraction too, except the upward one
        # while the retraction lifts the cutter out on purpose (the descent limit still holds).
        travel_check_active=state in TRAVEL_CHECK_STATES
        or (state == State.RETRACTION and procedure.stage != Stage.LIFT),
        descent_check_active=state == State.RETRACTION,
        overrun_s=overrun_s,
        arm_feed_force_n=i.arm_feed_force_n,
        arm_vertical_force_n=i.arm_vertical_force_n,
        contact_height_mm=procedure.contact_height_mm,
        # Not in a retraction after a fault: a cutter found below the floor must be able to leave
        # (the descent limit, from the retraction's start, still bounds it from below).
        floor_check_active=state in TRAVEL_CHECK_STATES
        or (state == State.RETRACTION and not procedure.safe_retraction),
    )
