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
    ``overrun_s``: the loop's lateness this tick.

    Built with positional arguments in ``MonitorInputs``' field order (each commented with its field;
    tests/core/test_monitor_inputs.py checks every field against its source): 31 keyword arguments
    cost more than the build itself."""
    w = i.wrench
    c = i.cutter
    j = i.joints
    console = i.console
    state = procedure.state
    spindle_required = procedure.spindle_required
    errors = i.read_errors
    # A role's key looked up only when some driver failed: most ticks have no read error at all.
    arm_comm_ok = cutter_comm_ok = console_ok = True
    if errors:
        arm_comm_ok = Role.ARM not in errors
        cutter_comm_ok = Role.CUTTER not in errors
        console_ok = Role.CONSOLE not in errors
    milling_or_engaging = state in TRAVEL_CHECK_STATES
    retracting = state == State.RETRACTION
    path = i.path
    return MonitorInputs(
        i.t_s,  # t_s
        forces_tared,  # forces_tared
        i.feed_force_n,  # feed_force_n
        i.vertical_force_n,  # vertical_force_n
        i.new_sample,  # sample_new
        () if w is None else (w.fx_n, w.fy_n, w.fz_n, w.tx_nm, w.ty_nm, w.tz_nm),  # sample_values
        sample_age_s,  # sample_age_s
        w is not None and w.overrange,  # sample_overrange
        arm_comm_ok,  # arm_comm_ok
        j is not None and j.fault,  # arm_fault
        j.positions_rad.tolist() if j is not None else None,  # joint_positions_rad
        j.velocities_rad_s.tolist() if j is not None else None,  # joint_velocities_rad_s
        cutter_comm_ok,  # cutter_comm_ok
        c is not None and c.fault,  # cutter_fault
        spindle_required,  # spindle_required
        c.spindle_speed_rpm if c is not None else NAN,  # spindle_speed_rpm
        c.spindle_setpoint_rpm if c is not None else NAN,  # spindle_setpoint_rpm
        spindle_required,  # pedal_required
        c is not None and c.pedal_held,  # pedal_held
        console_ok,  # console_ok
        console is not None and console.estop_pressed,  # estop_pressed
        console is not None and console.abort_requested,  # abort_requested
        path.height_mm if path is not None else NAN,  # cutter_height_mm
        # Limits in every phase: the travel limits hold in retraction too, except the upward one
        # while the retraction lifts the cutter out on purpose (the descent limit still holds).
        milling_or_engaging or (retracting and procedure.stage != Stage.LIFT),  # travel_check_active
        overrun_s,  # overrun_s
        retracting,  # descent_check_active
        i.arm_feed_force_n,  # arm_feed_force_n
        i.arm_vertical_force_n,  # arm_vertical_force_n
        procedure.contact_height_mm,  # contact_height_mm
        # Not in a retraction after a fault: a cutter found below the floor must be able to leave
        # (the descent limit, from the retraction's start, still bounds it from below).
        milling_or_engaging or (retracting and not procedure.safe_retraction),  # floor_check_active
        # The whole Jacobian as an array: the monitor reads its linear rows only in a tick whose
        # joints leave the healthy band (safety.tracking), so no per-tick conversion.
        i.jacobian,  # tool_jacobian_m_per_rad
    )
