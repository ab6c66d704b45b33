"""The one fault decision, through the loop: what the procedure's step raises is reported into the
safety monitor with the right code, a bug in the core is ``internal_error`` (not ``controller_error``),
the gate decides the whole write, ``ControlLoop.run`` holds the arm and stops the spindle however it
ends, and a run is stopped from outside by a method."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cranifsm.errors import ControllerError
from cranifsm.loop.loop import LoopOptions
from cranifsm.procedure.machine import ProcedureModel
from cranifsm.profiles import load_animal_profile
from cranifsm.runtime.devices import open_devices
from cranifsm.runtime.execute import Run, execute
from cranifsm.runtime.pipeline import PipelineHooks, build_pipeline
from cranifsm.runtime.request import REPO_ROOT, RunRequest, prepare
from cranifsm.vocabulary import State
from safety.codes import FaultCode
from safety.gate import CommandGate, GateMode

DOG = REPO_ROOT / "profiles" / "dog.toml"


class RaisingMill:
    """A controller whose ``mill`` raises a plain ``ValueError`` (its own failure)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.name = inner.name

    def reset(self, t_s: float) -> None:
        self.inner.reset(t_s)

    def engage(self, t_s: float, vertical_n: float) -> float:
        return self.inner.engage(t_s, vertical_n)

    def mill(self, t_s: float, feed_n: float, vertical_n: float) -> Any:
        raise ValueError("controller blew up")


def test_a_controller_that_raises_is_controller_error_with_its_own_message() -> None:
    prepared = prepare(RunRequest(DOG, 0.1))
    hardware = open_devices(prepared.hardware, prepared.skull, prepared.scenario, 0)
    try:
        loop = build_pipeline(prepared, hardware, PipelineHooks(wrap_controller=RaisingMill))
        loop.run()
    finally:
        hardware.close()
    faults = loop.procedure.faults
    assert (faults[0].code, faults[0].state) == (FaultCode.CONTROLLER_ERROR, State.MILLING)
    assert faults[0].detail == "ValueError: controller blew up"
    assert loop.monitor.latched == FaultCode.CONTROLLER_ERROR


def test_a_bug_in_the_procedure_is_internal_error_not_controller_error(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def broken(p: ProcedureModel) -> Any:
        assert p._in is None, "the phase's invariant"  # a failed assert: a bug in the core
        return None

    from cranifsm.procedure.procedure import Procedure

    monkeypatch.setitem(Procedure.PHASES, State.INSERTION, broken)
    result = execute(prepare(RunRequest(DOG, 0.1)))
    fault = result.summary["faults"][0]
    assert (fault["code"], fault["state"]) == ("internal_error", "insertion")
    assert fault["detail"].startswith("AssertionError: the phase's invariant")
    assert result.summary["final_state"] == "fault"


def test_a_controller_error_keeps_its_type_through_the_guard() -> None:
    from cranifsm.control.guard import GuardedController

    guarded = GuardedController(RaisingMill(type("C", (), {"name": "c", "reset": lambda s, t: None})()))
    with pytest.raises(ControllerError) as info:
        guarded.mill(0.0, -5.0, 2.0)
    assert isinstance(info.value.__cause__, ValueError)
    assert info.value.detail == "ValueError: controller blew up"


def test_the_gate_quick_stops_the_spindle_on_every_veto() -> None:
    gate = CommandGate()
    q = np.array([0.01] * 7)
    normal = dict(feed_velocity_mm_s=0.1, spindle_enabled=True, spindle_speed_rpm=80_000.0, feed_force_n=-5.0)
    ok = gate.apply(mode=GateMode.NORMAL, joint_velocities_rad_s=q, **normal)
    assert not ok.quick_stop and ok.spindle_on and ok.joint_velocities_rad_s is not None
    latched = gate.apply(mode=GateMode.LATCHED, joint_velocities_rad_s=q, **normal)
    assert latched.quick_stop and not latched.spindle_on and latched.joint_velocities_rad_s is None
    beyond = dict(normal, feed_force_n=-31.0)
    eq16 = gate.apply(mode=GateMode.NORMAL, joint_velocities_rad_s=q, **beyond)
    assert eq16.quick_stop and not eq16.spindle_on and eq16.joint_velocities_rad_s is None


def test_the_vertical_cap_scales_the_whole_command_and_holds_without_a_jacobian() -> None:
    gate = CommandGate(vertical_velocity_limit_mm_s=0.3)
    q = np.array([0.0, 0.002, 0.0, -0.002, 0.0, 0.0, 0.0])
    row = [0.0, 500.0, 0.0, 100.0, 0.0, 0.0, 0.0]  # 1.0 - 0.2 = 0.8 mm/s along the axis
    args = dict(feed_velocity_mm_s=0.0, spindle_enabled=True, spindle_speed_rpm=80_000.0, feed_force_n=0.0)
    capped = gate.apply(
        mode=GateMode.NORMAL, joint_velocities_rad_s=q, vertical_row_mm_per_rad=row, cap_vertical=True, **args
    )
    assert capped.clamped and capped.joint_velocities_rad_s is not None
    assert float(np.dot(row, capped.joint_velocities_rad_s)) == pytest.approx(0.3, rel=1e-12)
    assert np.allclose(capped.joint_velocities_rad_s, q * 0.3 / 0.8)  # direction kept
    free = gate.apply(mode=GateMode.NORMAL, joint_velocities_rad_s=q, vertical_row_mm_per_rad=row, **args)
    assert not free.clamped  # outside the bone the cap does not apply
    blind = gate.apply(mode=GateMode.NORMAL, joint_velocities_rad_s=q, cap_vertical=True, **args)
    assert blind.joint_velocities_rad_s is None and blind.quick_stop
    with pytest.raises(ValueError, match="vertical velocity cap"):
        CommandGate(vertical_velocity_limit_mm_s=2.5)


@pytest.mark.parametrize(
    "section, key",
    [("insertion", "speed_mm_s"), ("engagement", "raise_speed_mm_s"), ("retraction", "speed_mm_s")],
)
def test_a_phase_speed_above_a_tightened_vertical_limit_is_refused(
    tmp_path: Path, section: str, key: str
) -> None:
    from cranifsm.errors import InputError

    text = DOG.read_text().replace(
        "[positioning]", "[limits]\nvertical_velocity_limit_mm_s = 0.3\n\n[positioning]"
    )
    text = text.replace("speed_mm_s = 2.0", "speed_mm_s = 0.3")  # insertion
    text += "\n[engagement]\nraise_speed_mm_s = 0.3\n\n[retraction]\nspeed_mm_s = 0.3\n"
    ok = tmp_path / "ok.toml"
    ok.write_text(text)
    load_animal_profile(ok)  # at the limit: accepted
    lines = text.split("\n")
    header = lines.index(f"[{section}]")
    at = next(i for i in range(header, len(lines)) if lines[i].startswith(f"{key} ="))
    lines[at] = f"{key} = 0.31"
    bad = tmp_path / "bad.toml"
    bad.write_text("\n".join(lines))
    with pytest.raises(InputError) as info:
        load_animal_profile(bad)
    assert str(info.value).startswith(
        f"{bad}: {section}.{key}: 0.31 mm/s exceeds limits.vertical_velocity_limit_mm_s"
    )


def test_a_run_is_stopped_from_outside_by_a_method_and_holds_and_stops_the_devices() -> None:
    calls: list[str] = []

    def operator(inputs: Any, proc: Any, hardware: Any) -> None:
        if proc.state == State.INSERTION and not calls:
            calls.append("stop")
            run.stop()
            hold, stop = hardware.arm.hold, hardware.cutter.stop
            hardware.arm.hold = lambda: (calls.append("hold"), hold())[1]
            hardware.cutter.stop = lambda: (calls.append("quick stop"), stop())[1]

    run = Run(prepare(RunRequest(DOG, 0.1)), options=LoopOptions(stop_after_fault_s=None), on_tick=operator)
    result = run.execute()
    assert result.summary["final_state"] == "insertion"  # ended where it was stopped, no fault
    assert result.summary["faults"] == []
    # The loop's own finally held the arm and quick-stopped the spindle first (closing does so again).
    assert calls[:3] == ["stop", "hold", "quick stop"]


def test_the_core_errors_cross_a_process_boundary() -> None:
    """Campaign and test workers raise these in another process: each pickles with its parts (an
    unpicklable one broke the whole process pool instead of reporting the one bad run)."""
    import pickle

    from cranifsm.errors import InputError, ProcedureError
    from safety.codes import FaultCode

    bad = pickle.loads(pickle.dumps(InputError("s.toml", "faults.0.duration_s", "must be in [0, 600] s")))
    assert (bad.source, bad.key, bad.reason) == ("s.toml", "faults.0.duration_s", "must be in [0, 600] s")
    assert str(bad) == "s.toml: faults.0.duration_s: must be in [0, 600] s"
    fault = pickle.loads(pickle.dumps(ProcedureError(FaultCode.ENGAGEMENT_FAILED, "no contact")))
    assert (fault.code, fault.detail) == (FaultCode.ENGAGEMENT_FAILED, "no contact")
