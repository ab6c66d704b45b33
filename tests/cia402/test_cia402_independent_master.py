"""The emulator against an independent CiA 402 master: canopen's own ``BaseNode402``.

canopen's master reads the emulator's PDO configuration by SDO, switches it to profile velocity and
drives it through its power state machine with its own (blocking) state setter, then sets a velocity,
quick-stops it, and resets an injected fault. Nothing of ours runs on the master side. Run with ``-s``
to see what it printed.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import can
import canopen
import pytest
from canopen.profiles.p402 import BaseNode402
from cia402rig import RATE_HZ, WAIT_S, virtual_bus, virtual_channel

from drivers.cia402 import objects
from drivers.cia402.emulator import CutterDriveEmulator

NODE_ID = 7
VELOCITY_RPM = 10_000


@pytest.fixture
def pair() -> Iterator[tuple[BaseNode402, CutterDriveEmulator]]:
    channel = virtual_channel()
    emulator = CutterDriveEmulator(virtual_bus(channel), NODE_ID)
    emulator.start(RATE_HZ)
    network = canopen.Network(can.Bus(interface="virtual", channel=channel))
    node = BaseNode402(NODE_ID, str(objects.EDS_PATH))
    network.add_node(node)
    network.connect()
    try:
        yield node, emulator
    finally:
        network.disconnect()
        emulator.close()


def _wait(condition: object, what: str) -> None:
    deadline = time.monotonic() + WAIT_S
    while not condition():  # type: ignore[operator]
        assert time.monotonic() < deadline, f"{what} not within {WAIT_S} s"
        time.sleep(0.01)


def test_basenode402_drives_the_emulator_to_operation_enabled_and_a_velocity(
    pair: tuple[BaseNode402, CutterDriveEmulator],
) -> None:
    node, emulator = pair
    emulator.set_pedal(True)
    node.nmt.state = "PRE-OPERATIONAL"
    node.setup_402_state_machine(read_pdos=True)
    assert {0x6041, 0x6061, 0x60FD, 0x606C, 0x603F} <= set(node.tpdo_values)
    assert {0x6040, 0x60FF} <= set(node.rpdo_pointers)
    node.nmt.state = "OPERATIONAL"
    _wait(lambda: node.state == "SWITCH ON DISABLED", "SWITCH ON DISABLED after NMT start")
    print(f"\nBaseNode402 after NMT start: {node.state}, statusword 0x{node.statusword:04X}")

    node.op_mode = "PROFILED VELOCITY"
    assert node.op_mode == "PROFILED VELOCITY"
    node.state = "OPERATION ENABLED"  # canopen's blocking setter: shutdown, switch on, enable operation
    assert node.state == "OPERATION ENABLED"
    print(f"BaseNode402 state setter: {node.state}, op mode {node.op_mode}")

    node.rpdo_pointers[0x60FF].raw = VELOCITY_RPM
    node.rpdo_pointers[0x60FF].pdo_parent.transmit()
    _wait(lambda: node.tpdo_values[0x606C] == VELOCITY_RPM, "the target velocity")
    assert node.sdo[0x606C].raw == VELOCITY_RPM  # SDO and TPDO agree
    assert node.tpdo_values[0x60FD] & (1 << objects.DEFAULT_PEDAL_BIT)
    print(f"velocity actual 0x606C = {node.tpdo_values[0x606C]} rpm, statusword 0x{node.statusword:04X}")

    node.state = "QUICK STOP ACTIVE"
    _wait(lambda: node.state == "SWITCH ON DISABLED", "SWITCH ON DISABLED after the quick stop")
    assert node.tpdo_values[0x606C] == 0
    print(f"after quick stop: {node.state}, velocity {node.tpdo_values[0x606C]} rpm")


def test_basenode402_sees_an_injected_fault_and_resets_it(
    pair: tuple[BaseNode402, CutterDriveEmulator],
) -> None:
    node, emulator = pair
    node.nmt.state = "PRE-OPERATIONAL"  # canopen's setup_pdos asserts an NMT state it knows
    node.setup_402_state_machine(read_pdos=True)
    node.nmt.state = "OPERATIONAL"
    node.op_mode = "PROFILED VELOCITY"
    node.state = "OPERATION ENABLED"
    emulator.inject_drive_fault(0x2310)
    _wait(lambda: node.state == "FAULT", "FAULT")
    assert node.tpdo_values[0x603F] == 0x2310
    assert node.is_faulted()
    print(f"\ninjected fault: {node.state}, error code 0x{node.tpdo_values[0x603F]:04X}")
    emulator.clear_drive_fault()
    node.reset_from_fault()  # canopen: fault reset edge, then back to OPERATION ENABLED
    assert node.state == "OPERATION ENABLED"
    assert node.tpdo_values[0x603F] == 0
    print(f"after reset_from_fault: {node.state}")
