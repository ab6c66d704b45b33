"""Conformance of the cia402 driver over the real transport.

``CutterDriveConformance`` is one set of checks; it runs against the emulator on python-can's virtual
bus, against the emulator through a python-can-remote server in another process, and against a real
drive when ``CRANIFSM_CIA402_CHANNEL`` names its channel (``CRANIFSM_CIA402_INTERFACE``, default
socketcan; ``CRANIFSM_CIA402_NODE_ID``, default 1; ``CRANIFSM_CIA402_BITRATE``, default 500000).
Against a real drive the spindle checks run only while the supervisor holds the pedal, and the fault
injections skip. Keep the burr clear: the spindle turns at 5000 rpm.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest
from cia402rig import (
    RELAXED,
    Rig,
    emulator_process,
    open_driver,
    real_drive_options,
    remote_server,
    tick_until,
    virtual_rig,
    wait_for_comm_loss,
)

from drivers.cia402.emulator import CutterDriveEmulator
from drivers.cia402.statemachine import State
from drivers.errors import CutterCommunicationError
from drivers.types import CutterCommand

TEST_RPM = 5000.0
"""The self-test's speed: the burr turns, it does not cut."""
AT_SPEED = 0.95
STOPPED_RPM = 10.0
OVERCURRENT = 0x2310
RUN = CutterCommand(True, TEST_RPM)
IDLE = CutterCommand(False, 0.0)


class CutterDriveConformance:
    """The driver's contract, whatever is on the other end of the bus. Subclasses give ``rig``."""

    def test_bring_up_gives_a_healthy_idle_drive(self, rig: Rig) -> None:
        status = tick_until(rig.driver, IDLE, lambda s: rig.driver.drive_state is State.SWITCHED_ON)
        assert not status.fault and status.fault_code == 0
        assert not status.enabled
        assert status.spindle_setpoint_rpm == 0.0

    def test_enable_steps_to_operation_enabled_and_the_speed_follows(self, rig: Rig) -> None:
        rig.hold_pedal()
        status = tick_until(rig.driver, RUN, lambda s: s.spindle_speed_rpm >= AT_SPEED * TEST_RPM)
        assert status.enabled and status.pedal_held and not status.fault
        assert status.spindle_setpoint_rpm == TEST_RPM
        assert rig.driver.drive_state is State.OPERATION_ENABLED

    def test_disable_spins_down_and_leaves_operation_enabled(self, rig: Rig) -> None:
        rig.hold_pedal()
        tick_until(rig.driver, RUN, lambda s: s.spindle_speed_rpm >= AT_SPEED * TEST_RPM)
        status = tick_until(rig.driver, IDLE, lambda s: s.spindle_speed_rpm < STOPPED_RPM)
        assert not status.enabled
        assert rig.driver.drive_state is State.SWITCHED_ON

    def test_quick_stop_stops_the_spindle_and_the_next_enable_restarts_it(self, rig: Rig) -> None:
        rig.hold_pedal()
        tick_until(rig.driver, RUN, lambda s: s.spindle_speed_rpm >= AT_SPEED * TEST_RPM)
        status = tick_until(rig.driver, None, lambda s: s.spindle_speed_rpm < STOPPED_RPM)
        assert not status.enabled
        tick_until(rig.driver, None, lambda s: rig.driver.drive_state is State.SWITCH_ON_DISABLED)
        assert rig.driver.drive_counters["quick_stops"] > 0
        tick_until(rig.driver, RUN, lambda s: s.spindle_speed_rpm >= AT_SPEED * TEST_RPM)

    def test_stop_from_another_thread_while_the_loop_commands_never_raises(self, rig: Rig) -> None:
        errors: list[BaseException] = []

        def watchdog() -> None:
            try:
                for _ in range(100):
                    rig.driver.stop()
                    time.sleep(0.001)
            except BaseException as exc:  # stop() must never raise; record it if it does
                errors.append(exc)

        thread = threading.Thread(target=watchdog)
        thread.start()
        while thread.is_alive():
            rig.driver.command(RUN)
            time.sleep(0.001)
        thread.join()
        assert errors == []
        assert rig.driver.drive_counters["quick_stops"] == 100
        # the loop's last word was RUN: it steps on from wherever the quick stops left the drive
        tick_until(rig.driver, RUN, lambda s: s.enabled)

    def test_the_pedal_is_the_digital_input(self, rig: Rig) -> None:
        emulator = rig.require_emulator()
        emulator.set_pedal(True)
        tick_until(rig.driver, IDLE, lambda s: s.pedal_held)
        emulator.set_pedal(False)
        tick_until(rig.driver, IDLE, lambda s: not s.pedal_held)

    def test_without_the_pedal_an_enabled_drive_does_not_turn(self, rig: Rig) -> None:
        emulator = rig.require_emulator()
        emulator.set_pedal(False)
        status = tick_until(rig.driver, RUN, lambda s: s.enabled)
        for _ in range(40):
            status = tick_until(rig.driver, RUN, lambda s: True)
            time.sleep(0.005)
        assert status.spindle_speed_rpm == 0.0

    def test_a_drive_fault_shows_with_its_code_and_only_a_disable_resets_it(self, rig: Rig) -> None:
        emulator = rig.require_emulator()
        emulator.set_pedal(True)
        tick_until(rig.driver, RUN, lambda s: s.spindle_speed_rpm >= AT_SPEED * TEST_RPM)
        emulator.inject_drive_fault(OVERCURRENT)
        status = tick_until(rig.driver, RUN, lambda s: s.fault and rig.driver.drive_state is State.FAULT)
        assert status.fault_code == OVERCURRENT and not status.enabled
        emulator.clear_drive_fault()
        for _ in range(40):  # enable commands never reset a fault: no automatic restart
            status = tick_until(rig.driver, RUN, lambda s: True)
            time.sleep(0.005)
        assert status.fault and rig.driver.drive_counters["fault_resets"] == 0
        status = tick_until(rig.driver, IDLE, lambda s: not s.fault)
        assert status.fault_code == 0 and rig.driver.drive_counters["fault_resets"] >= 1
        tick_until(rig.driver, RUN, lambda s: s.spindle_speed_rpm >= AT_SPEED * TEST_RPM)

    def test_a_persisting_fault_is_reset_again_only_after_the_retry_time(self, rig: Rig) -> None:
        emulator = rig.require_emulator()
        emulator.inject_drive_fault(OVERCURRENT)
        tick_until(rig.driver, IDLE, lambda s: rig.driver.drive_state is State.FAULT)
        deadline = time.monotonic() + 0.3
        while time.monotonic() < deadline:
            rig.driver.command(IDLE)
            time.sleep(0.005)
        assert rig.driver.drive_counters["fault_resets"] == 1  # ~60 disable commands, one reset (retry 0.5 s)
        assert rig.driver.read_status().fault

    def test_a_heartbeat_that_stops_is_a_lost_link(self, rig: Rig) -> None:
        emulator = rig.require_emulator()
        tick_until(rig.driver, IDLE, lambda s: True)
        emulator.stop_heartbeat()
        message = wait_for_comm_loss(rig.driver)
        assert "no heartbeat from node" in message
        assert rig.driver.drive_counters["heartbeat_timeouts"] == 1
        with pytest.raises(CutterCommunicationError):
            rig.driver.command(RUN)

    def test_a_silent_node_is_a_lost_link(self, rig: Rig) -> None:
        emulator = rig.require_emulator()
        emulator.go_silent()
        message = wait_for_comm_loss(rig.driver)
        assert "no heartbeat" in message or "no TPDO" in message

    def test_a_node_that_leaves_operational_is_a_lost_link(self, rig: Rig) -> None:
        emulator = rig.require_emulator()
        emulator.node.nmt.send_command(0x80)  # to PRE-OPERATIONAL: PDOs stop, the heartbeat goes on
        message = wait_for_comm_loss(rig.driver)
        assert "left OPERATIONAL" in message and "PRE-OPERATIONAL" in message

    def test_a_master_that_goes_quiet_is_quick_stopped_by_the_drive(self, rig: Rig) -> None:
        emulator = rig.require_emulator()
        emulator.set_pedal(True)
        tick_until(rig.driver, RUN, lambda s: s.spindle_speed_rpm >= AT_SPEED * TEST_RPM)
        trips = emulator.counters["rpdo_deadline_trips"]
        # the controller stops sending (a dead process): only reads from here on
        deadline = time.monotonic() + 5.0
        while emulator.counters["rpdo_deadline_trips"] == trips or emulator.spindle.speed_rpm > 0.0:
            assert time.monotonic() < deadline, "the drive did not stop by itself"
            time.sleep(0.01)
        time.sleep(0.6)  # longer than the deadline: still one trip for the one silence
        assert emulator.counters["rpdo_deadline_trips"] == trips + 1
        status = rig.driver.read_status()
        assert not status.enabled and status.spindle_speed_rpm == 0.0
        assert rig.driver.drive_counters["emcy_frames"] >= 1  # 0x8250, RPDO timeout
        tick_until(rig.driver, RUN, lambda s: s.spindle_speed_rpm >= AT_SPEED * TEST_RPM)  # it obeys again

    def test_counters_after_a_run(self, rig: Rig) -> None:
        tick_until(rig.driver, IDLE, lambda s: rig.driver.drive_state is State.SWITCHED_ON)
        counters = rig.driver.drive_counters
        assert counters["frames"] > 0 and counters["heartbeats"] > 0 and counters["commands"] > 0
        assert counters["bad_frames"] == 0 and counters["send_errors"] == 0

    def test_stop_after_close_never_raises(self, rig: Rig) -> None:
        rig.driver.close()
        rig.driver.stop()
        assert rig.driver.drive_counters["send_errors"] >= 1
        with pytest.raises(CutterCommunicationError, match="closed"):
            rig.driver.read_status()


class TestVirtualBus(CutterDriveConformance):
    @pytest.fixture
    def rig(self) -> Iterator[Rig]:
        rig = virtual_rig()
        yield rig
        rig.close()


@pytest.fixture(scope="module")
def server() -> Iterator[str]:
    with remote_server() as address:
        yield address


class TestRemoteBus(CutterDriveConformance):
    """Every frame crosses a python-can-remote server process on 127.0.0.1 (websocket, TCP)."""

    @pytest.fixture
    def rig(self, server: str) -> Iterator[Rig]:
        import can

        emulator = CutterDriveEmulator(can.Bus(interface="remote", channel=server), 3)
        emulator.start(200.0)
        try:
            driver = open_driver("remote", server)
        except BaseException:
            emulator.close()
            raise
        rig = Rig(driver, emulator, [emulator.close])
        yield rig
        rig.close()


def test_an_emulator_in_another_process_serves_the_driver_until_it_is_killed(server: str) -> None:
    with emulator_process(server, node_id=5) as process:
        driver = open_driver("remote", server, node_id=5)
        try:
            status = tick_until(driver, RUN, lambda s: s.spindle_speed_rpm >= AT_SPEED * TEST_RPM)
            assert status.pedal_held and status.enabled
            process.kill()
            assert "no heartbeat" in wait_for_comm_loss(driver) or "no TPDO" in wait_for_comm_loss(driver)
        finally:
            driver.close()


class TestRealDrive(CutterDriveConformance):
    @pytest.fixture
    def rig(self) -> Iterator[Rig]:
        options = real_drive_options()
        if options is None:
            pytest.skip("no real drive: set CRANIFSM_CIA402_CHANNEL (and _INTERFACE, _NODE_ID, _BITRATE)")
        driver = open_driver(options.pop("interface"), options.pop("channel"), **{**RELAXED, **options})
        rig = Rig(driver, None)
        yield rig
        rig.close()
