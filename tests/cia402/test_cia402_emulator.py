"""The emulator's drive, stepped by hand (no thread, simulated time): ramps, quick stop, stall, pedal,
settings written by SDO taking effect, and its heartbeat and TPDO rates."""

from __future__ import annotations

import struct
from collections.abc import Iterator

import can
import pytest
from canopen.sdo import SdoAbortedError
from cia402rig import virtual_bus, virtual_channel

from drivers.cia402 import objects
from drivers.cia402.emulator import CutterDriveEmulator
from drivers.cia402.statemachine import (
    CW_ENABLE_OPERATION,
    CW_QUICK_STOP,
    CW_SHUTDOWN,
    CW_SWITCH_ON,
    State,
)
from drivers.sim.spindle import SpindleDrive

NODE_ID = 3
DT_S = 0.005
SPEED_RPM = 40_000


@pytest.fixture
def rig() -> Iterator[tuple[CutterDriveEmulator, can.BusABC]]:
    channel = virtual_channel()
    emulator = CutterDriveEmulator(virtual_bus(channel), NODE_ID, SpindleDrive(1.0, 1.0))
    emulator.node.nmt.send_command(0x01)  # OPERATIONAL (as the master's NMT start)
    emulator.step(DT_S)  # NOT READY TO SWITCH ON → SWITCH ON DISABLED by itself (transition 1)
    assert emulator.state is State.SWITCH_ON_DISABLED
    listener = virtual_bus(channel)
    yield emulator, listener
    listener.shutdown()
    emulator.close()


def _rpdo(emulator: CutterDriveEmulator, controlword: int, rpm: int) -> None:
    emulator._on_rpdo1(0x200 + NODE_ID, bytearray(struct.pack("<Hi", controlword, rpm)), 0.0)


def _enable(emulator: CutterDriveEmulator, rpm: int) -> None:
    emulator.node.set_data(objects.MODES_OF_OPERATION, 0, struct.pack("<b", 3))
    for controlword in (CW_SHUTDOWN, CW_SWITCH_ON, CW_ENABLE_OPERATION):
        _rpdo(emulator, controlword, rpm)
        emulator.step(DT_S)
    assert emulator.state is State.OPERATION_ENABLED


def _steps_until(emulator: CutterDriveEmulator, done: object, limit: int = 2000) -> int:
    for n in range(1, limit + 1):
        emulator.step(DT_S)
        if done():  # type: ignore[operator]
            return n
    pytest.fail(f"not within {limit} steps (speed {emulator.spindle.speed_rpm} rpm, {emulator.state})")


def test_quick_stop_brakes_on_0x6085_four_times_faster_than_a_disable(rig) -> None:  # type: ignore[no-untyped-def]
    emulator, _ = rig
    emulator.set_pedal(True)
    _enable(emulator, SPEED_RPM)
    _steps_until(emulator, lambda: emulator.spindle.speed_rpm >= SPEED_RPM)
    _rpdo(emulator, CW_SWITCH_ON, SPEED_RPM)  # disable operation: profile deceleration, 80,000 rpm/s
    normal = _steps_until(emulator, lambda: emulator.spindle.speed_rpm == 0.0)
    _rpdo(emulator, CW_ENABLE_OPERATION, SPEED_RPM)
    _steps_until(emulator, lambda: emulator.spindle.speed_rpm >= SPEED_RPM)
    _rpdo(emulator, CW_QUICK_STOP, SPEED_RPM)  # quick-stop deceleration, 320,000 rpm/s
    quick = _steps_until(emulator, lambda: emulator.spindle.speed_rpm == 0.0)
    assert normal == pytest.approx(SPEED_RPM / 80_000 / DT_S, abs=1)
    assert quick == pytest.approx(SPEED_RPM / 320_000 / DT_S, abs=1)
    _steps_until(emulator, lambda: emulator.state is State.SWITCH_ON_DISABLED, limit=2)


def test_a_deceleration_written_by_sdo_takes_effect(rig) -> None:  # type: ignore[no-untyped-def]
    emulator, _ = rig
    emulator.set_pedal(True)
    emulator.node.set_data(objects.PROFILE_DECELERATION, 0, struct.pack("<I", 20_000))
    _enable(emulator, SPEED_RPM)
    _steps_until(emulator, lambda: emulator.spindle.speed_rpm >= SPEED_RPM)
    _rpdo(emulator, CW_SWITCH_ON, SPEED_RPM)
    assert _steps_until(emulator, lambda: emulator.spindle.speed_rpm == 0.0) == pytest.approx(400, abs=1)


def test_settings_the_drive_cannot_take_are_refused(rig) -> None:  # type: ignore[no-untyped-def]
    emulator, _ = rig
    with pytest.raises(SdoAbortedError):
        emulator.node.set_data(objects.MODES_OF_OPERATION, 0, struct.pack("<b", 1))  # profile position
    with pytest.raises(SdoAbortedError):
        emulator.node.set_data(objects.QUICK_STOP_DECELERATION, 0, struct.pack("<I", 0))
    with pytest.raises(SdoAbortedError):
        emulator.node.set_data(objects.QUICK_STOP_OPTION_CODE, 0, struct.pack("<h", 6))


def test_without_profile_velocity_mode_an_enabled_drive_does_not_turn(rig) -> None:  # type: ignore[no-untyped-def]
    emulator, _ = rig
    emulator.set_pedal(True)
    for controlword in (CW_SHUTDOWN, CW_SWITCH_ON, CW_ENABLE_OPERATION):
        _rpdo(emulator, controlword, SPEED_RPM)
        emulator.step(DT_S)
    for _ in range(100):
        emulator.step(DT_S)
    assert emulator.state is State.OPERATION_ENABLED and emulator.spindle.speed_rpm == 0.0


def test_a_stall_stops_the_burr_and_the_pedal_gates_the_motor(rig) -> None:  # type: ignore[no-untyped-def]
    emulator, _ = rig
    emulator.set_pedal(True)
    _enable(emulator, SPEED_RPM)
    _steps_until(emulator, lambda: emulator.spindle.speed_rpm >= SPEED_RPM)
    emulator.stalled = True
    assert _steps_until(emulator, lambda: emulator.spindle.speed_rpm == 0.0) <= 2  # STALL_STOP_S, 10 ms
    emulator.stalled = False
    _steps_until(emulator, lambda: emulator.spindle.speed_rpm >= SPEED_RPM)
    emulator.set_pedal(False)
    _steps_until(emulator, lambda: emulator.spindle.speed_rpm == 0.0)
    assert emulator.state is State.OPERATION_ENABLED  # the pedal is the box's, not the state machine's


def test_heartbeat_at_the_producer_time_and_two_tpdos_per_cycle(rig) -> None:  # type: ignore[no-untyped-def]
    emulator, listener = rig
    while listener.recv(0.05) is not None:  # the boot-up message
        pass
    emulator.node.set_data(objects.PRODUCER_HEARTBEAT_TIME, 0, struct.pack("<H", 20))
    for _ in range(100):  # 0.5 s
        emulator.step(DT_S)
    ids: list[int] = []
    while (message := listener.recv(0.2)) is not None:
        ids.append(message.arbitration_id)
    assert ids.count(0x700 + NODE_ID) == 1 + 25  # one at once after the write, then one per 20 ms
    assert ids.count(0x180 + NODE_ID) == 100 and ids.count(0x280 + NODE_ID) == 100
    emulator.stop_heartbeat()
    for _ in range(20):
        emulator.step(DT_S)
    ids = []
    while (message := listener.recv(0.2)) is not None:
        ids.append(message.arbitration_id)
    assert 0x700 + NODE_ID not in ids and ids.count(0x180 + NODE_ID) == 20
