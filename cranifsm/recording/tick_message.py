"""The tick message (``cranifsm.Tick``) built from one tick's data, and the tick table rebuilt from it.

``tick_message`` runs in every control tick, so it is one dict display with constant keys (the
fields of ``schemas.TICK_FIELDS``, in that order) and no loops; numpy arrays go in as lists. Values
that feed the summary (``RECORD_COLUMNS``) are written exactly: the JSON encoder writes the shortest
repr that reads back to the same float.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from cranifsm.loop.tick import TickOutcome
from cranifsm.results.table import STATE_INDEX

NAN = math.nan


class _NoList:
    def tolist(self) -> None:
        return None


class _Absent:
    """Stands for a reading that is missing this tick: every attribute is None, and an array's
    ``tolist()`` is None too."""

    positions_rad = velocities_rad_s = _NoList()

    def __getattr__(self, name: str) -> None:
        return None


ABSENT = _Absent()


def tick_message(outcome: TickOutcome) -> dict[str, Any]:
    """The ``cranifsm.Tick`` message of one tick's outcome (see ``schemas.TICK_FIELDS`` for every
    field, ``TickOutcome`` for what each part means)."""
    tick, i, command, mode, result, verdict, state, stage, latched, truth = outcome
    # A device that gave no reading reads as ABSENT: every field None, without a test per field.
    w: Any = i.wrench or ABSENT
    j: Any = i.joints or ABSENT
    p: Any = i.path or ABSENT
    c: Any = i.cutter or ABSENT
    k: Any = i.console or ABSENT
    t: Any = truth or ABSENT
    cmd_q = command.joint_velocities_rad_s
    out_q = result.joint_velocities_rad_s
    return {
        "t_s": i.t_s,
        "tick": tick,
        "state": state,
        "stage": stage,
        "sample_new": i.new_sample,
        "sample_t_s": w.t_s,
        "sample_sequence": w.sequence,
        "raw_fx_n": w.fx_n,
        "raw_fy_n": w.fy_n,
        "raw_fz_n": w.fz_n,
        "raw_tx_nm": w.tx_nm,
        "raw_ty_nm": w.ty_nm,
        "raw_tz_nm": w.tz_nm,
        "sample_overrange": w.overrange,
        "feed_n": i.feed_force_n,
        "vertical_n": i.vertical_force_n,
        "drift_feed_n": i.drift_feed_n,
        "drift_vertical_n": i.drift_vertical_n,
        "q_rad": j.positions_rad.tolist(),
        "qd_rad_s": j.velocities_rad_s.tolist(),
        "arm_fault": j.fault,
        "s_mm": p.s_mm,
        "lateral_mm": p.lateral_mm,
        "height_mm": p.height_mm,
        "spindle_rpm": c.spindle_speed_rpm,
        "spindle_setpoint_rpm": c.spindle_setpoint_rpm,
        "cutter_enabled": c.enabled,
        "pedal_held": c.pedal_held,
        "cutter_fault": c.fault,
        "estop_pressed": k.estop_pressed,
        "confirm_requested": k.confirm_requested,
        "abort_requested": k.abort_requested,
        "read_errors": i.read_errors,
        "cmd_qd_rad_s": cmd_q.tolist() if cmd_q is not None else None,
        "cmd_feed_velocity_mm_s": command.feed_velocity_mm_s,
        "cmd_vertical_velocity_mm_s": command.vertical_velocity_mm_s,
        "cmd_spindle_enabled": command.cutter.enabled,
        "cmd_spindle_rpm": command.cutter.spindle_speed_rpm,
        "gate_mode": mode._value_,  # the plain attribute: Enum.value is a slow descriptor
        "gate_qd_rad_s": out_q.tolist() if out_q is not None else None,
        "gate_vetoed": result.vetoed,
        "gate_clamped": result.clamped,
        "gate_reason": result.reason,
        "gate_spindle_rpm": result.spindle_speed_rpm,
        "spindle_on": result.spindle_on,
        "trips": [trip.code for trip in verdict.trips] if verdict.trips else [],
        "latched": latched,
        "true_feed_n": t.feed_force_n,
        "true_vertical_n": t.vertical_force_n,
        "true_s_mm": t.path_position_mm,
        "true_lateral_mm": t.lateral_offset_mm,
        "true_deformation_mm": t.deformation_mm,
        "true_feed_velocity_mm_s": t.feed_velocity_mm_s,
        "milled_mm": t.milled_mm,
        "true_spindle_rpm": t.spindle_speed_rpm,
        "sheath_engaged": t.sheath_engaged,
        "dura_contact": t.dura_contact,
    }


def _number(value: Any) -> float:
    return NAN if value is None else float(value)


def _flag(value: Any) -> float:
    return 1.0 if value else 0.0


RECORD_COLUMNS: dict[str, Callable[[dict[str, Any]], float]] = {
    "t_s": lambda m: _number(m["t_s"]),
    "state": lambda m: float(STATE_INDEX[m["state"]]),
    "feed_n": lambda m: _number(m["feed_n"]),
    "vertical_n": lambda m: _number(m["vertical_n"]),
    "true_feed_n": lambda m: _number(m["true_feed_n"]),
    "true_vertical_n": lambda m: _number(m["true_vertical_n"]),
    "s_mm": lambda m: _number(m["s_mm"]),
    "height_mm": lambda m: _number(m["height_mm"]),
    "true_s_mm": lambda m: _number(m["true_s_mm"]),
    "milled_mm": lambda m: _number(m["milled_mm"]),
    "feed_velocity_mm_s": lambda m: _number(m["cmd_feed_velocity_mm_s"]),
    "vertical_velocity_mm_s": lambda m: _number(m["cmd_vertical_velocity_mm_s"]),
    "spindle_rpm": lambda m: _number(m["spindle_rpm"]),
    # A recording from before the drift observer has no correction: 0.
    "drift_feed_n": lambda m: _number(m.get("drift_feed_n", 0.0)),
    "drift_vertical_n": lambda m: _number(m.get("drift_vertical_n", 0.0)),
    "fault_latched": lambda m: _flag(m["latched"] is not None),
    "motion_held": lambda m: _flag(m["gate_qd_rad_s"] is None),
    "spindle_enabled": lambda m: _flag(m["spindle_on"]),
}
"""How each column of the in-memory tick table (``cranifsm.results.table.COLUMNS``) comes from a tick message:
the rows a recording gives back are the rows the run's ``RunRecord`` held (NaN where it held ±inf,
which no driver produces for these values: JSON writes non-finite numbers as null). Its keys are
``COLUMNS``, in that order."""


def record_row(message: dict[str, Any]) -> tuple[float, ...]:
    """The ``RunRecord`` row of one tick message, in ``COLUMNS`` order."""
    return tuple(column(message) for column in RECORD_COLUMNS.values())
