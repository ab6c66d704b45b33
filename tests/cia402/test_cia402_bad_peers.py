"""Bad peers and bad input: each ends in one clear line or a counted bad frame, never a hang or a
traceback (pytest-timeout would catch a hang; every error text is checked to be one line)."""

from __future__ import annotations

import random
import struct
import time

import can
import pytest
from canopen.sdo import SdoAbortedError
from cia402rig import (
    RATE_HZ,
    free_port,
    open_driver,
    tick_until,
    virtual_bus,
    virtual_channel,
    virtual_rig,
    wait_for_comm_loss,
)

from drivers.cia402.driver import UNDECODABLE_STATUSWORD_CODE
from drivers.cia402.emulator import CutterDriveEmulator
from drivers.cia402.statemachine import State
from drivers.errors import CutterCommunicationError
from drivers.types import CutterCommand

IDLE = CutterCommand(False, 0.0)


def _one_line_error(excinfo: pytest.ExceptionInfo[CutterCommunicationError]) -> str:
    text = str(excinfo.value)
    assert "\n" not in text and text.startswith("cia402 cutter: ")
    return text


@pytest.fixture
def emulator_on() -> object:
    opened: list[CutterDriveEmulator] = []

    def make(channel: str, node_id: int = 3) -> CutterDriveEmulator:
        emulator = CutterDriveEmulator(virtual_bus(channel), node_id)
        emulator.start(RATE_HZ)
        opened.append(emulator)
        return emulator

    yield make
    for emulator in opened:
        emulator.close()


def test_a_wrong_node_id_names_the_nodes_that_were_heard(emulator_on) -> None:  # type: ignore[no-untyped-def]
    channel = virtual_channel()
    emulator_on(channel, 3)
    time.sleep(0.1)  # a few heartbeats of node 3
    with pytest.raises(CutterCommunicationError) as info:
        open_driver("virtual", channel, node_id=5)
    text = _one_line_error(info)
    assert "node 5 does not answer SDO" in text and "node ids heard on the bus: 3" in text


def test_a_node_that_never_answers_is_one_line() -> None:
    with pytest.raises(CutterCommunicationError) as info:
        open_driver("virtual", virtual_channel(), node_id=3)
    text = _one_line_error(info)
    assert "does not answer SDO (read 0x1000)" in text and "no other node heard" in text


def test_a_node_that_answers_sdo_but_sends_no_heartbeat(emulator_on) -> None:  # type: ignore[no-untyped-def]
    channel = virtual_channel()
    emulator_on(channel, 3).stop_heartbeat()
    with pytest.raises(CutterCommunicationError) as info:
        open_driver("virtual", channel, setup_timeout_s=0.5)
    assert "no heartbeat came" in _one_line_error(info)


def test_a_node_that_is_no_cia402_drive(emulator_on) -> None:  # type: ignore[no-untyped-def]
    channel = virtual_channel()
    emulator = emulator_on(channel, 3)
    emulator.node.data_store[0x1000] = {0: struct.pack("<I", 0x00000191)}  # a CiA 401 I/O module
    with pytest.raises(CutterCommunicationError) as info:
        open_driver("virtual", channel)
    assert "is not a CiA 402 drive (device type 0x00000191)" in _one_line_error(info)


def test_a_drive_whose_tpdo_lacks_the_digital_inputs(emulator_on) -> None:  # type: ignore[no-untyped-def]
    channel = virtual_channel()
    emulator = emulator_on(channel, 3)
    emulator.node.data_store[0x1A00] = {0: bytes([2])}  # statusword and mode only
    with pytest.raises(CutterCommunicationError) as info:
        open_driver("virtual", channel)
    assert "TPDO1 does not map 0x60FD" in _one_line_error(info)


def test_a_drive_without_rpdo_deadline_monitoring_says_what_to_set(emulator_on) -> None:  # type: ignore[no-untyped-def]
    channel = virtual_channel()
    emulator = emulator_on(channel, 3)

    def refuse(index: int, subindex: int, od: object, data: bytes) -> None:
        if (index, subindex) == (0x1400, 5):
            raise SdoAbortedError(0x06090011)  # sub-index does not exist

    emulator.node.add_write_callback(refuse)
    with pytest.raises(CutterCommunicationError) as info:
        open_driver("virtual", channel)
    text = _one_line_error(info)
    assert "refused to write 0x1400:05" in text and "set rpdo_deadline_ms = 0" in text
    open_driver("virtual", channel, rpdo_deadline_ms=0).close()  # and with it set, it comes up


def test_an_interface_that_does_not_exist() -> None:
    with pytest.raises(CutterCommunicationError) as info:
        open_driver("no-such-interface", "can0")
    assert "cannot open CAN no-such-interface channel 'can0'" in _one_line_error(info)


def test_a_remote_server_that_is_not_there() -> None:
    with pytest.raises(CutterCommunicationError) as info:
        open_driver("remote", f"ws://127.0.0.1:{free_port()}/")
    assert "cannot open CAN remote" in _one_line_error(info)


def test_an_unexpected_sender_never_changes_our_status() -> None:
    rig = virtual_rig()
    assert rig.emulator is not None
    channel = rig.channel
    other = CutterDriveEmulator(virtual_bus(channel), 4)  # another drive on the bus, pedal held
    other.set_pedal(True)
    other.start(RATE_HZ)
    try:
        rig.emulator.set_pedal(False)
        time.sleep(0.2)
        status = tick_until(rig.driver, IDLE, lambda s: True)
        assert not status.pedal_held
        assert rig.driver.counters.foreign_frames > 0
        rig.emulator.stop_heartbeat()  # node 4's heartbeats do not keep node 3 alive
        assert "no heartbeat from node 3" in wait_for_comm_loss(rig.driver)
    finally:
        other.close()
        rig.close()


def test_garbage_frames_are_counted_and_the_good_ones_still_read() -> None:
    rig = virtual_rig()
    assert rig.emulator is not None
    channel = rig.channel
    rogue = virtual_bus(channel)
    rng = random.Random(402)
    try:
        wrong_length = 0
        for _ in range(300):
            can_id = rng.choice([0x183, 0x283, 0x703, 0x083, rng.randrange(0x800)])
            size = rng.randrange(9)
            right = {0x183: 7, 0x283: 6, 0x703: 1, 0x083: 8}.get(can_id)
            if right is not None and size == right:
                size = (size + 1) % 9  # only wrong lengths on our ids: right-length garbage is valid data
            if right is not None:
                wrong_length += 1
            rogue.send(can.Message(arbitration_id=can_id, data=rng.randbytes(size), is_extended_id=False))
        rogue.send(can.Message(arbitration_id=0x183, is_remote_frame=True, dlc=7, is_extended_id=False))
        time.sleep(0.2)
        status = tick_until(rig.driver, IDLE, lambda s: rig.driver.drive_state is State.SWITCHED_ON)
        assert not status.fault
        assert rig.driver.counters.bad_frames == wrong_length
    finally:
        rogue.shutdown()
        rig.close()


def test_a_statusword_that_codes_no_state_is_a_fault() -> None:
    rig = virtual_rig()
    assert rig.emulator is not None
    channel = rig.channel
    rig.emulator.go_silent()
    rogue = virtual_bus(channel)  # impersonates node 3 with a statusword of no CiA 402 state
    try:
        for _ in range(5):
            rogue.send(can.Message(arbitration_id=0x703, data=bytes([0x05]), is_extended_id=False))
            rogue.send(
                can.Message(
                    arbitration_id=0x183, data=struct.pack("<HbI", 0x0001, 3, 0), is_extended_id=False
                )
            )
            rogue.send(can.Message(arbitration_id=0x283, data=struct.pack("<iH", 0, 0), is_extended_id=False))
            time.sleep(0.01)
        status = rig.driver.read_status()
        assert status.fault and status.fault_code == UNDECODABLE_STATUSWORD_CODE
        assert rig.driver.drive_state is State.UNKNOWN
    finally:
        rogue.shutdown()
        rig.close()


def test_garbage_to_the_emulator_is_counted_and_ignored() -> None:
    rig = virtual_rig()
    assert rig.emulator is not None
    channel = rig.channel
    tick_until(rig.driver, IDLE, lambda s: rig.driver.drive_state is State.SWITCHED_ON)
    rogue = virtual_bus(channel)
    try:
        for size in (0, 1, 5, 7, 8):  # RPDO1 is 6 bytes
            rogue.send(can.Message(arbitration_id=0x203, data=bytes([0x0F] * size), is_extended_id=False))
        time.sleep(0.1)
        assert rig.emulator.counters["bad_frames"] == 5
        assert rig.emulator.state is State.SWITCHED_ON
    finally:
        rogue.shutdown()
        rig.close()
