"""Fault handling end to end: a trip stops everything, an acknowledgement starts a safe retraction."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from cranifsm.loop.loop import LoopOptions
from cranifsm.procedure import Procedure
from cranifsm.procedure.io import TickInputs
from cranifsm.recording.reader import load
from cranifsm.results.table import STATE_INDEX
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare
from drivers.registry import Hardware
from drivers.types import CutterCommand

REPO = Path(__file__).resolve().parents[2]
WATCHDOG_HANG_S = 1.6
"""Longer than the 1 s watchdog timeout these tests set (``LoopOptions.watchdog_timeout_s``) plus its poll."""


def test_estop_then_acknowledge_retracts_safely_to_aborted(tmp_path: Path) -> None:
    scenario = tmp_path / "estop.toml"
    # The e-stop is held 0.5 s, 2 s into milling; the operator confirms 1 s after its release.
    scenario.write_text('[[faults]]\nkind = "estop"\nphase = "milling"\nat_s = 2.0\nduration_s = 0.5\n')
    pressed: list[float] = []

    def operator(inputs: TickInputs, proc: Procedure, hw: Hardware) -> None:
        fault = proc.latched_fault
        if fault is not None and not pressed and inputs.t_s > fault.t_s + 1.5:
            pressed.append(inputs.t_s)
            hw.console.press_confirm()  # type: ignore[attr-defined]

    request = RunRequest(REPO / "profiles" / "dog.toml", 0.2, scenario_path=scenario)
    recording = tmp_path / "estop.mcap"
    result = execute(
        prepare(request),
        options=LoopOptions(stop_after_fault_s=None),
        on_tick=operator,
        record_path=recording,
    )
    s = result.summary
    assert s["final_state"] == "aborted"
    # The gate's own mode, independent of what the procedure commands: latched in fault, and the
    # safe-retraction mode (no spindle, no forward feed) through the whole retraction after it.
    modes: dict[str, set[str]] = {}
    load(
        recording, on_tick=lambda _start, tick: modes.setdefault(tick["state"], set()).add(tick["gate_mode"])
    )
    assert modes["fault"] == {"latched"}
    assert modes["retraction"] == {"safe_retraction"}
    assert modes["milling"] == {"normal"}
    assert s["states_visited"][-3:] == ["fault", "retraction", "aborted"]
    assert [f["code"] for f in s["faults"]] == ["estop"]
    assert not s["dura_breach"] and not s["feed_breach"]

    events = [e.event for e in result.record.events]
    assert "fault_latched" in events and "fault_cleared" in events
    a = result.record.arrays()
    milling_rows = (a["state"] == STATE_INDEX["milling"]) & (a["t_s"] < s["faults"][0]["t_s"])
    assert np.all(a["spindle_enabled"][milling_rows] == 1.0)  # the record's flag: commanded on
    fault_rows = a["state"] == STATE_INDEX["fault"]
    assert np.all(a["motion_held"][fault_rows] == 1.0) and np.all(a["spindle_enabled"][fault_rows] == 0.0)
    retraction = a["state"] == STATE_INDEX["retraction"]
    after_fault = retraction & (a["t_s"] > s["faults"][0]["t_s"])
    assert np.all(a["spindle_enabled"][after_fault] == 0.0), "the safe retraction never runs the spindle"
    assert np.all(a["feed_velocity_mm_s"][after_fault] <= 0.0), "no forward feed after a fault"
    # It went back along the kerf into the burr hole and lifted clear.
    assert a["s_mm"][-1] < 0.0
    assert a["height_mm"][-1] >= 12.0 - 0.3


def test_acknowledge_refused_while_the_fault_persists(tmp_path: Path) -> None:
    scenario = tmp_path / "estop.toml"
    scenario.write_text('[[faults]]\nkind = "estop"\nphase = "milling"\nat_s = 1.0\n')  # held to the end

    def operator(inputs: TickInputs, proc: Procedure, hw: Hardware) -> None:
        if proc.state == "fault":
            hw.console.press_confirm()  # type: ignore[attr-defined]

    request = RunRequest(REPO / "profiles" / "dog.toml", 0.2, scenario_path=scenario)
    result = execute(prepare(request), options=LoopOptions(stop_after_fault_s=2.0), on_tick=operator)
    assert result.summary["final_state"] == "fault"
    assert any(e.event == "acknowledge_refused" for e in result.record.events)


def test_in_fault_the_cutter_is_quick_stopped_every_tick(tmp_path: Path) -> None:
    """Latched, the loop sends the cutter box its quick stop, never an ordinary command (on a CiA 402
    drive the quick stop is its own, faster deceleration)."""
    scenario = tmp_path / "estop.toml"
    scenario.write_text('[[faults]]\nkind = "estop"\nphase = "milling"\nat_s = 1.0\n')
    writes: list[tuple[str, str]] = []

    def spy(inputs: TickInputs, proc: Procedure, hw: Hardware) -> None:
        """On the first tick, wrap the cutter box's two writes to log them with the procedure's state."""
        if writes:
            return
        stop, command = hw.cutter.stop, hw.cutter.command

        def logged_stop() -> None:
            writes.append((proc.state, "stop"))
            stop()

        def logged_command(c: CutterCommand) -> None:
            writes.append((proc.state, "command"))
            command(c)

        hw.cutter.stop = logged_stop  # type: ignore[method-assign]
        hw.cutter.command = logged_command  # type: ignore[method-assign]
        writes.append(("", "spy installed"))

    request = RunRequest(REPO / "profiles" / "dog.toml", 0.2, scenario_path=scenario)
    result = execute(prepare(request), options=LoopOptions(stop_after_fault_s=1.0), on_tick=spy)
    assert result.summary["final_state"] == "fault"
    in_fault = [kind for state, kind in writes if state == "fault"]
    assert len(in_fault) >= 150 and set(in_fault) == {"stop"}  # 1 s of fault at 200 Hz
    assert "command" in {kind for state, kind in writes if state == "milling"}


def test_acknowledging_a_watchdog_trip_re_arms_the_watchdog(tmp_path: Path) -> None:
    """The loop hangs once in milling (1.6 s of wall time, past the 1 s watchdog); acknowledged, the
    procedure retracts to aborted instead of tripping again on the watchdog's old trip."""
    hung: list[float] = []
    pressed: list[float] = []

    def operator(inputs: TickInputs, proc: Procedure, hw: Hardware) -> None:
        if proc.state == "milling" and not hung and inputs.t_s > 20.0:
            hung.append(inputs.t_s)
            time.sleep(WATCHDOG_HANG_S)
        fault = proc.latched_fault
        if fault is not None and not pressed and inputs.t_s > fault.t_s + 1.0:
            pressed.append(inputs.t_s)
            hw.console.press_confirm()  # type: ignore[attr-defined]

    request = RunRequest(REPO / "profiles" / "dog.toml", 0.2)
    options = LoopOptions(stop_after_fault_s=5.0, watchdog_timeout_s=1.0)
    result = execute(prepare(request), options=options, on_tick=operator)
    s = result.summary
    assert [f["code"] for f in s["faults"]] == ["loop_overrun"]
    assert pressed and s["final_state"] == "aborted"
    assert s["states_visited"][-3:] == ["fault", "retraction", "aborted"]
