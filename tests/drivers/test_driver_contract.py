"""The driver contract owned by the interfaces: public methods check and time what the hooks return and
count what they see; ``hold()``/``stop()`` are thread-safe and never raise; built-in families are found
without their entry points."""

from __future__ import annotations

import logging
import threading
import time
from importlib.metadata import EntryPoint

import numpy as np
import pytest

import drivers.registry as registry
from drivers.dh import ArmModel, DHJoint
from drivers.errors import (
    DriverContractError,
    DriverUnavailableError,
    SensorCommunicationError,
)
from drivers.interfaces import SAFE_STOP_LOCK_TIMEOUT_S, Arm, CutterBox, ForceSensor
from drivers.types import ArmCommand, CutterCommand, CutterStatus, JointState, WrenchSample

MODEL = ArmModel(
    tuple(DHJoint(0.0, 0.0, 0.1, 0.0, -1.0, 1.0, 1.0) for _ in range(6)), (0.0, 0.0, 0.1), (0.0,) * 6
)


def sample(sequence: int) -> WrenchSample:
    return WrenchSample(0.0, sequence, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0)


class ScriptedSensor(ForceSensor):
    """Returns the queued values in order (an exception is raised)."""

    def __init__(self, *values: object) -> None:
        super().__init__()
        self.values = list(values)

    @property
    def rate_hz(self) -> float:
        return 200.0

    def _read(self) -> WrenchSample | None:
        value = self.values.pop(0)
        if isinstance(value, Exception):
            raise value
        return value  # type: ignore[return-value]


class ScriptedArm(Arm):
    def __init__(self, state: object = None, hold_error: Exception | None = None) -> None:
        super().__init__()
        self.state = state
        self.hold_error = hold_error
        self.holds = 0
        self.hold_delay_s = 0.0

    @property
    def model(self) -> ArmModel:
        return MODEL

    def _read_state(self) -> JointState:
        return self.state  # type: ignore[return-value]

    def _command_velocity(self, command: ArmCommand) -> None:
        pass

    def _hold(self) -> None:
        time.sleep(self.hold_delay_s)
        self.holds += 1
        if self.hold_error is not None:
            raise self.hold_error


class BrokenCutter(CutterBox):
    def _read_status(self) -> CutterStatus:
        return CutterStatus(0.0, 0.0, 0.0, False, False)

    def _command(self, command: CutterCommand) -> None:
        pass

    def _stop(self) -> None:
        raise OSError("bus off")


def test_a_hook_returning_the_wrong_type_is_a_contract_error() -> None:
    sensor = ScriptedSensor((1.0, 2.0, 3.0))
    with pytest.raises(DriverContractError, match=r"ScriptedSensor\.read returned tuple"):
        sensor.read()


def test_stale_reads_are_counted_and_new_samples_are_not() -> None:
    first, second = sample(1), sample(2)
    sensor = ScriptedSensor(None, first, first, second, second)
    results = [sensor.read() for _ in range(5)]
    assert results == [None, first, first, second, second]
    assert sensor.counters.stale_reads == 3  # None, and each repeat
    assert sensor.counters.calls == 5
    assert sensor.counters.max_call_s >= sensor.counters.last_call_s > 0.0


def test_a_hook_error_propagates_and_the_call_is_still_counted() -> None:
    sensor = ScriptedSensor(SensorCommunicationError("link down"))
    with pytest.raises(SensorCommunicationError, match="link down"):
        sensor.read()
    assert sensor.counters.calls == 1


def test_an_arm_state_with_mismatched_lengths_is_a_contract_error() -> None:
    arm = ScriptedArm(JointState(0.0, np.zeros(6), np.zeros(5)))
    with pytest.raises(DriverContractError, match="6 positions and 5 velocities"):
        arm.read_state()


def test_an_arm_state_whose_time_does_not_advance_is_a_stale_read() -> None:
    arm = ScriptedArm(JointState(1.0, np.zeros(6), np.zeros(6)))
    arm.read_state()
    arm.read_state()
    assert arm.counters.stale_reads == 1


def test_hold_never_raises_and_counts_and_logs_a_failure(caplog: pytest.LogCaptureFixture) -> None:
    arm = ScriptedArm(hold_error=RuntimeError("socket closed"))
    with caplog.at_level(logging.ERROR, logger="drivers"):
        arm.hold()
    assert arm.holds == 1
    assert arm.counters.safe_stop_failures == 1
    assert "ScriptedArm.hold failed: RuntimeError: socket closed" in caplog.text


def test_stop_never_raises() -> None:
    cutter = BrokenCutter()
    cutter.stop()
    cutter.stop()
    assert cutter.counters.safe_stop_failures == 2


def test_concurrent_holds_are_serialised_and_a_stuck_one_does_not_hold_up_the_other() -> None:
    arm = ScriptedArm()
    arm.hold_delay_s = 4 * SAFE_STOP_LOCK_TIMEOUT_S
    worker = threading.Thread(target=arm.hold)
    worker.start()
    time.sleep(SAFE_STOP_LOCK_TIMEOUT_S / 5)
    started = time.monotonic()
    arm.hold()  # the first is still in its hook: this one gives up after the lock timeout
    waited_s = time.monotonic() - started
    worker.join()
    assert arm.holds == 1
    assert arm.counters.safe_stop_failures == 1
    assert waited_s < arm.hold_delay_s


def test_a_subclass_cannot_override_the_public_method() -> None:
    """``read`` is final: mypy rejects an override; at run time the interface's read still wraps the hook
    of a family that implements only the hook."""
    assert ForceSensor.read.__final__  # type: ignore[attr-defined]
    assert Arm.hold.__final__  # type: ignore[attr-defined]


def test_built_in_families_are_found_without_entry_points(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(registry, "entry_points", lambda group: [])
    assert {"sim", "ati_netft", "bota_serial"} <= set(registry.available_families())
    assert registry.load_family("ati_netft").__name__ == "NetFTFamily"
    assert registry.load_family("bota_serial").__name__ == "BotaFamily"


def test_an_entry_point_cannot_shadow_a_built_in(monkeypatch: pytest.MonkeyPatch) -> None:
    shadow = EntryPoint("sim", "drivers.ati_netft:NetFTFamily", registry.ENTRY_POINT_GROUP)
    monkeypatch.setattr(registry, "entry_points", lambda group: [shadow])
    assert registry.load_family("sim").__name__ == "SimFamily"


def test_a_plugin_whose_module_is_missing_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    broken = EntryPoint("vendor_x", "no_such_vendor_module:Family", registry.ENTRY_POINT_GROUP)
    monkeypatch.setattr(registry, "entry_points", lambda group: [broken])
    # A missing module is the unavailable kind of not-found: the message names the module to install.
    with pytest.raises(DriverUnavailableError, match=r"'vendor_x' needs the module 'no_such_vendor_module'"):
        registry.load_family("vendor_x")
