"""Faults over the wire end the procedure in ``fault`` with the right code, through the real driver.

The run is the simulated world for arm, sensor and console, and the cia402 driver for the cutter
against the emulator on python-can's virtual bus (the family is found by name as a profile names it;
the registry lookup is pointed at it because the installed entry points may predate the family).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from cia402rig import RATE_HZ, virtual_bus, virtual_channel

import drivers.registry
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare
from drivers.cia402.emulator import CutterDriveEmulator
from drivers.cia402.family import CiA402Family

REPO = Path(__file__).resolve().parents[2]
INJECT_AT_TICK = 50
TICK_WALL_S = 0.005
"""The hook paces the simulated-clock loop near the wall clock, on which the driver supervises."""


@pytest.fixture
def channel() -> str:
    return virtual_channel()


@pytest.fixture
def emulator(channel: str) -> Iterator[CutterDriveEmulator]:
    emulator = CutterDriveEmulator(virtual_bus(channel), 1)
    emulator.start(RATE_HZ)
    yield emulator
    emulator.close()


@pytest.fixture
def cia402_found(monkeypatch: pytest.MonkeyPatch) -> None:
    original = drivers.registry.load_family
    monkeypatch.setattr(
        drivers.registry,
        "load_family",
        lambda name: CiA402Family if name == "cia402" else original(name),
    )


def _hardware_profile(tmp_path: Path, channel: str) -> Path:
    text = (REPO / "profiles" / "hardware" / "sim.toml").read_text()
    text = text.replace('cutter = "sim"', 'cutter = "cia402"')
    text = text.replace(
        "[cutter]\nmax_speed_rpm = 80000.0",
        f'[cutter]\ninterface = "virtual"\nchannel = "{channel}"\nnode_id = 1\n'
        # relaxed supervision: the emulator shares this process, and a loaded machine must not trip it
        "heartbeat_timeout_ms = 500.0\npdo_timeout_ms = 300.0\nrpdo_deadline_ms = 500\n",
    )
    assert 'cutter = "cia402"' in text and channel in text
    path = tmp_path / "cia402-sim.toml"
    path.write_text(text)
    return path


def _run(tmp_path: Path, channel: str, inject: Callable[[], None]) -> dict[str, Any]:
    ticks = 0

    def on_tick(*_: object) -> None:
        nonlocal ticks
        ticks += 1
        if ticks == INJECT_AT_TICK:
            inject()
        time.sleep(TICK_WALL_S)

    hardware = _hardware_profile(tmp_path, channel)
    prepared = prepare(RunRequest(REPO / "profiles" / "dog.toml", 0.1, hardware_path=hardware))
    return execute(prepared, on_tick=on_tick).summary


@pytest.mark.usefixtures("cia402_found")
def test_a_heartbeat_that_stops_ends_the_run_in_spindle_fault(
    tmp_path: Path, channel: str, emulator: CutterDriveEmulator
) -> None:
    summary = _run(tmp_path, channel, emulator.stop_heartbeat)
    assert summary["final_state"] == "fault"
    first = summary["faults"][0]
    assert first["code"] == "spindle_fault"
    assert first["detail"] == "cutter box does not answer"
    assert first["state"] in ("idle", "positioning")  # long before the spindle was needed


@pytest.mark.usefixtures("cia402_found")
def test_a_drive_fault_ends_the_run_in_spindle_fault(
    tmp_path: Path, channel: str, emulator: CutterDriveEmulator
) -> None:
    summary = _run(tmp_path, channel, lambda: emulator.inject_drive_fault(0x2310))
    assert summary["final_state"] == "fault"
    first = summary["faults"][0]
    assert first["code"] == "spindle_fault"
    assert first["detail"] == "cutter box reports a drive fault"
    assert emulator.spindle.speed_rpm == 0.0
