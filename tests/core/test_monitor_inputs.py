"""The loop's builder of the monitor's inputs (``cranifsm.loop.monitor_inputs``) fills every field of
``MonitorInputs`` from its source. It passes them by position (31 keywords cost more than the build),
so this spells the mapping out by name and checks each field, over every state, with and without
each part of the read and with each driver's error."""

from __future__ import annotations

import itertools
import math
from dataclasses import fields
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from cranifsm.loop.monitor_inputs import build_monitor_inputs
from cranifsm.motion.frame import PathPosition
from cranifsm.procedure.io import TickInputs
from cranifsm.vocabulary import Stage, State
from drivers.types import ConsoleState, CutterStatus, JointState, Role, WrenchSample
from safety.monitor_inputs import MonitorInputs

DOF = 7


def _inputs(parts: bool, errors: dict[str, str]) -> TickInputs:
    """A tick whose every value differs from every other one (a swapped field cannot pass)."""
    return TickInputs(
        t_s=12.5,
        wrench=WrenchSample(12.49, 7, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, overrange=True) if parts else None,
        new_sample=True,
        feed_force_n=-9.5,
        vertical_force_n=2.25,
        joints=JointState(12.48, np.arange(DOF) * 0.1, np.arange(DOF) * -0.01, fault=True) if parts else None,
        cutter=CutterStatus(12.47, 79000.0, 80000.0, True, True, fault=True) if parts else None,
        console=ConsoleState(12.46, True, abort_requested=True) if parts else None,
        jacobian=np.arange(6 * DOF, dtype=float).reshape(6, DOF) if parts else None,
        path=PathPosition(3.0, 0.1, -0.35) if parts else None,
        read_errors=errors,
        arm_feed_force_n=-8.75,
        arm_vertical_force_n=2.5,
    )


def _expected(i: TickInputs, procedure: Any, tared: bool, age_s: float, overrun_s: float) -> dict[str, Any]:
    """The mapping, by name (the contract of ``MonitorInputs``' docstring)."""
    w, j, c, console = i.wrench, i.joints, i.cutter, i.console
    state = procedure.state
    active = state in (State.ENGAGEMENT, State.MILLING)
    return {
        "t_s": i.t_s,
        "forces_tared": tared,
        "feed_force_n": i.feed_force_n,
        "vertical_force_n": i.vertical_force_n,
        "sample_new": i.new_sample,
        "sample_values": () if w is None else (w.fx_n, w.fy_n, w.fz_n, w.tx_nm, w.ty_nm, w.tz_nm),
        "sample_age_s": age_s,
        "sample_overrange": w is not None and w.overrange,
        "arm_comm_ok": Role.ARM not in i.read_errors,
        "arm_fault": j is not None and j.fault,
        "joint_positions_rad": None if j is None else list(j.positions_rad),
        "joint_velocities_rad_s": None if j is None else list(j.velocities_rad_s),
        "cutter_comm_ok": Role.CUTTER not in i.read_errors,
        "cutter_fault": c is not None and c.fault,
        "spindle_required": procedure.spindle_required,
        "spindle_speed_rpm": c.spindle_speed_rpm if c is not None else math.nan,
        "spindle_setpoint_rpm": c.spindle_setpoint_rpm if c is not None else math.nan,
        "pedal_required": procedure.spindle_required,
        "pedal_held": c is not None and c.pedal_held,
        "console_ok": Role.CONSOLE not in i.read_errors,
        "estop_pressed": console is not None and console.estop_pressed,
        "abort_requested": console is not None and console.abort_requested,
        "cutter_height_mm": i.path.height_mm if i.path is not None else math.nan,
        "travel_check_active": active or (state == State.RETRACTION and procedure.stage != Stage.LIFT),
        "overrun_s": overrun_s,
        "descent_check_active": state == State.RETRACTION,
        "arm_feed_force_n": i.arm_feed_force_n,
        "arm_vertical_force_n": i.arm_vertical_force_n,
        "contact_height_mm": procedure.contact_height_mm,
        "floor_check_active": active or (state == State.RETRACTION and not procedure.safe_retraction),
        "tool_jacobian_m_per_rad": None if i.jacobian is None else i.jacobian[:3].tolist(),
    }


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a):
        return math.isnan(b)
    return bool(a == b) and type(a) is type(b)


ERRORS = [{}, {Role.ARM: "x"}, {Role.CUTTER: "x"}, {Role.CONSOLE: "x"}, {Role.FORCE_SENSOR: "x"}]


@pytest.mark.parametrize("state", list(State))
@pytest.mark.parametrize("parts", [True, False])
def test_every_field_comes_from_its_source(state: State, parts: bool) -> None:
    for errors, stage, flags in itertools.product(
        ERRORS, (Stage.LIFT, Stage.NONE), itertools.product((True, False), repeat=3)
    ):
        spindle_required, safe_retraction, tared = flags
        procedure = SimpleNamespace(
            state=state,
            stage=stage,
            spindle_required=spindle_required,
            safe_retraction=safe_retraction,
            contact_height_mm=0.375,
        )
        i = _inputs(parts, dict(errors))
        built = build_monitor_inputs(i, procedure, tared, 0.015, 0.0025)  # type: ignore[arg-type]
        expected = _expected(i, procedure, tared, 0.015, 0.0025)
        assert set(expected) == {f.name for f in fields(MonitorInputs)}
        for name, value in expected.items():
            got = getattr(built, name)
            if name == "tool_jacobian_m_per_rad" and got is not None:
                got = np.asarray(got)[:3].tolist()  # the whole array: its linear rows are the field's
            assert _same(got, value), (name, got, value)
