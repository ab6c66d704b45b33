"""The ur_rtde driver's own logic over stand-ins for ur-rtde's interfaces: staleness with time passed
in, faults from the safety mode, and a command thread that never holds up the tick."""

from __future__ import annotations

import threading
import time
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from drivers.types import ArmCommand
from drivers.ur.driver import FAULT_PROGRAM_STOPPED, URArm, URArmSettings
from drivers.ur.errors import URCommandTimeoutError, URLinkLostError
from drivers.ur.model import ur5e_model

SETTINGS = URArmSettings(
    rtde_rate_hz=500.0,
    stale_timeout_s=0.05,
    deadman_s=0.05,
    command_timeout_s=0.05,
    speedj_acceleration_rad_s2=10.0,
    stop_deceleration_rad_s2=10.0,
    watchdog_hz=10.0,
)
WAIT_S = 5.0


class Clock:
    def __init__(self) -> None:
        self.t_s = 100.0

    def __call__(self) -> float:
        return self.t_s


class FakeReceive:
    def __init__(self) -> None:
        self.connected = True
        self.timestamp = 1.0
        self.q = [0.0, -1.5, 1.5, -1.5, -1.5, 0.0]
        self.force = [1.0, -2.0, 3.0, 0.1, 0.2, 0.3]
        self.safety = 1
        self.runtime = 2

    def isConnected(self) -> bool:  # noqa: N802 - ur-rtde's names
        return self.connected

    def getTimestamp(self) -> float:  # noqa: N802
        return self.timestamp

    def getActualQ(self) -> list[float]:  # noqa: N802
        return self.q

    def getActualQd(self) -> list[float]:  # noqa: N802
        return [0.0] * 6

    def getActualTCPForce(self) -> list[float]:  # noqa: N802
        return self.force

    def getSafetyMode(self) -> int:  # noqa: N802
        return self.safety

    def getRuntimeState(self) -> int:  # noqa: N802
        return self.runtime

    def disconnect(self) -> None:
        self.connected = False


class FakeControl:
    """Records calls; ``block`` makes speedJ wait (a controller whose script is not ready)."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, tuple[Any, ...]]] = []
        self.block = threading.Event()
        self.block.set()
        self.raise_on_stop = False
        self.connected = True

    def _log(self, name: str, *args: Any) -> bool:
        self.calls.append((name, args))
        return True

    def speedJ(self, *args: Any) -> bool:  # noqa: N802
        self.block.wait(WAIT_S)
        return self._log("speedJ", *args)

    def speedStop(self, *args: Any) -> bool:  # noqa: N802
        if self.raise_on_stop:
            raise RuntimeError("lost connection to robot")
        return self._log("speedStop", *args)

    def kickWatchdog(self) -> bool:  # noqa: N802
        return self._log("kickWatchdog")

    def isConnected(self) -> bool:  # noqa: N802
        return self.connected

    def stopScript(self) -> None:  # noqa: N802
        self._log("stopScript")

    def disconnect(self) -> None:
        self._log("disconnect")

    def names(self) -> list[str]:
        return [c[0] for c in self.calls]


def make(
    clock: Any = time.monotonic, settings: URArmSettings = SETTINGS
) -> tuple[URArm, FakeReceive, FakeControl]:
    receive, control = FakeReceive(), FakeControl()
    return URArm(ur5e_model(), receive, control, settings, where="UR test", clock=clock), receive, control


def until(condition: Any) -> bool:
    end = time.monotonic() + WAIT_S
    while not condition():
        if time.monotonic() > end:
            return False
        time.sleep(0.002)
    return True


def test_a_read_carries_the_controllers_time_joints_and_force() -> None:
    arm, receive, _ = make()
    state = arm.read_state()
    assert state.t_s == 1.0 and list(state.positions_rad) == receive.q
    assert state.external_force_n == (1.0, -2.0, 3.0) and not state.fault
    arm.close()


def test_a_repeated_timestamp_is_stale_and_past_the_bound_a_lost_link_counted_once() -> None:
    clock = Clock()
    arm, receive, _ = make(clock)
    arm.read_state()
    clock.t_s += 0.03  # 30 ms, same timestamp: stale, not lost
    arm.read_state()
    assert arm.counters.stale_reads == 1 and arm.counters.timeouts == 0
    clock.t_s += 0.021  # 51 ms since it last advanced
    with pytest.raises(URLinkLostError, match="has not advanced for 51 ms"):
        arm.read_state()
    clock.t_s += 0.01
    with pytest.raises(URLinkLostError):
        arm.read_state()
    assert arm.counters.timeouts == 1  # one silent period
    receive.timestamp += 0.002
    assert arm.read_state().t_s == pytest.approx(1.002)  # back
    arm.close()


def test_skipped_controller_cycles_count_as_sequence_gaps() -> None:
    clock = Clock()
    arm, receive, _ = make(clock)
    arm.read_state()
    clock.t_s += 0.005
    receive.timestamp += 0.006  # 3 cycles in 5 ms: none skipped beyond the read period's
    arm.read_state()
    assert arm.counters.sequence_gaps == 0
    clock.t_s += 0.005
    receive.timestamp += 0.040  # 20 cycles in 5 ms: the controller's clock jumped
    arm.read_state()
    assert arm.counters.sequence_gaps > 10
    arm.close()


def test_a_disconnected_receive_interface_is_a_lost_link_at_once() -> None:
    arm, receive, _ = make()
    receive.connected = False
    with pytest.raises(URLinkLostError, match="receive link is closed"):
        arm.read_state()
    assert arm.counters.timeouts == 1
    arm.close()


@pytest.mark.parametrize(
    ("safety", "runtime", "code"), [(3, 2, 3), (7, 2, 7), (8, 2, 8), (1, 1, FAULT_PROGRAM_STOPPED), (2, 2, 0)]
)
def test_the_safety_mode_and_a_stopped_script_are_faults(safety: int, runtime: int, code: int) -> None:
    arm, receive, _ = make()
    receive.safety, receive.runtime = safety, runtime
    state = arm.read_state()
    assert state.fault == (code != 0) and state.fault_code == code
    arm.close()


def test_the_force_sign_option_flips_the_estimate() -> None:
    arm = URArm(ur5e_model(), FakeReceive(), FakeControl(), replace(SETTINGS, force_sign=-1.0))
    assert arm.read_state().external_force_n == (-1.0, 2.0, -3.0)
    arm.close()


def test_commands_go_out_on_the_command_thread_and_hold_stops_once_then_kicks() -> None:
    arm, _, control = make()
    arm.command_velocity(ArmCommand(np.array([0.1, 0, 0, 0, 0, 0])))
    assert until(lambda: "speedJ" in control.names())
    _name, args = control.calls[control.names().index("speedJ")]
    assert args[0] == [0.1, 0, 0, 0, 0, 0] and args[1] == 10.0
    arm.hold()
    assert until(lambda: "speedStop" in control.names())
    arm.hold()
    assert until(lambda: "kickWatchdog" in control.names())
    assert control.names().count("speedStop") == 1
    arm.close()


def test_the_deadman_stops_an_arm_whose_velocity_is_not_renewed() -> None:
    arm, _, control = make()
    arm.command_velocity(ArmCommand(np.full(6, 0.05)))
    assert until(lambda: arm.deadman_stops == 1)
    assert until(lambda: "speedStop" in control.names())
    arm.close()


def test_a_non_finite_command_becomes_a_hold_and_a_wrong_length_an_error() -> None:
    arm, _, control = make()
    arm.command_velocity(ArmCommand(np.array([0.1, 0, 0, 0, 0, 0])))
    assert until(lambda: "speedJ" in control.names())
    arm.command_velocity(ArmCommand(np.array([np.nan, 0, 0, 0, 0, 0])))
    assert until(lambda: "speedStop" in control.names())
    assert all(c[1][0][0] == 0.1 for c in control.calls if c[0] == "speedJ")
    with pytest.raises(ValueError, match="7 joint velocities for 6 joints"):
        arm.command_velocity(ArmCommand(np.zeros(7)))
    arm.close()


def test_a_stuck_speedj_fails_the_next_commands_but_never_the_tick_or_hold() -> None:
    arm, _, control = make()
    control.block.clear()  # speedJ now waits (ur-rtde's wait for a ready script)
    arm.command_velocity(ArmCommand(np.full(6, 0.01)))  # returns at once
    assert until(lambda: arm.command_in_progress == "speedJ")
    time.sleep(SETTINGS.command_timeout_s * 1.5)
    started = time.monotonic()
    with pytest.raises(URCommandTimeoutError, match="speedJ has not returned"):
        arm.command_velocity(ArmCommand(np.full(6, 0.01)))
    assert time.monotonic() - started < 1.0  # it raised, it did not wait (a generous bound)
    arm.hold()  # never raises
    assert arm.counters.timeouts == 1 and arm.counters.safe_stop_failures == 0
    control.block.set()
    arm.close()


def test_hold_never_raises_when_ur_rtde_does() -> None:
    arm, _, control = make()
    control.raise_on_stop = True
    arm.command_velocity(ArmCommand(np.full(6, 0.01)))
    assert until(lambda: "speedJ" in control.names())
    arm.hold()
    assert until(lambda: arm.command_failures == 1)
    assert arm.counters.safe_stop_failures == 0
    control.raise_on_stop = False
    arm.close()


def test_no_command_is_sent_while_the_link_is_down() -> None:
    arm, _, control = make()
    control.connected = False
    arm.command_velocity(ArmCommand(np.full(6, 0.01)))
    time.sleep(0.1)
    assert "speedJ" not in control.names()
    arm.close()
    assert "speedStop" not in control.names() and "disconnect" in control.names()
