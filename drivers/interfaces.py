"""The driver interfaces the core programs against, and the contract they own.

The python-can way (``BusABC.recv`` over ``_recv_internal``): every public method is final and owns the
contract; a family implements only the private hooks (``_read``, ``_read_state``, ``_hold``, ...). The
public method calls the hook, times it, checks what it returned and counts what it saw in the driver's
``counters`` (one ``DriverCounters``). A hook that returns the wrong kind of value raises
``DriverContractError`` (a ``DriverError``: the tick records it as a read error and the safety monitor
decides), so a buggy family shows as a failed read, never as a wrong type deep inside the core.

Contract for every method that sends a command: it returns quickly (well under one control period) and
never blocks on the device. ``hold()`` and ``stop()`` are the emergency paths: safe to call from another
thread (the safety watchdog's) at any time, they never raise (what went wrong is logged and counted in
``counters.safe_stop_failures``) and leave the device in its safe state (arm holding position, spindle
stopped) even if the link is half broken. Their hooks must not block either: Python cannot interrupt a
hook that hangs, so a family bounds its own I/O with timeouts.
"""

from __future__ import annotations

import logging
import threading
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, replace
from typing import final

from drivers.dh import ArmModel
from drivers.errors import DriverContractError
from drivers.types import ArmCommand, ConsoleState, CutterCommand, CutterStatus, JointState, WrenchSample

LOG = logging.getLogger("drivers")
_now_s = time.perf_counter  # a module global: one lookup fewer per call than time.perf_counter

SAFE_STOP_LOCK_TIMEOUT_S = 0.05
"""How long ``hold()``/``stop()`` wait for another thread's ``hold()``/``stop()`` on the same driver
before giving up (counted and logged): the other call is already bringing the device to its safe state,
and the caller (the watchdog, a fault path) must not be held up by it for longer than a few ticks."""


@dataclass(slots=True)
class DriverCounters:
    """What a driver saw since it was opened. Families count the protocol's events in their hooks; the
    public methods count calls, stale reads, safe-stop failures and the hooks' timing.

    ``frames``: valid frames (datagrams, serial frames, CAN messages, simulated samples) received.
    ``bad_frames``: frames that failed to decode (wrong length, CRC, garbage skipped to resynchronise).
    ``foreign_frames``: frames from a sender other than the device (ignored).
    ``sequence_gaps``: samples the device numbered but that never arrived (sum of the gaps).
    ``timeouts``: reads that found the link silent for longer than the family's receive timeout.
    ``stale_reads``: public reads that returned no new sample (same sequence / timestamp as before).
    ``safe_stop_failures``: ``hold()``/``stop()`` calls whose hook raised or could not run.
    ``calls``, ``last_call_s``, ``max_call_s``: public calls and the time their hooks took (wall, s).
    """

    calls: int = 0
    frames: int = 0
    bad_frames: int = 0
    foreign_frames: int = 0
    sequence_gaps: int = 0
    timeouts: int = 0
    stale_reads: int = 0
    safe_stop_failures: int = 0
    last_call_s: float = 0.0
    max_call_s: float = 0.0

    def snapshot(self) -> DriverCounters:
        """A copy, for reports (the driver goes on counting in its own)."""
        return replace(self)


class Driver:
    """Common life cycle and counters: drivers are opened by their family and closed once.

    ``time_calls``: whether the public methods time their hooks (``last_call_s``, ``max_call_s``). On
    for real devices; a family whose hooks only read memory may turn it off, since a clock read costs
    ~0.5 µs on a VM without a fast clock source (two per call, six calls per tick).
    """

    counters: DriverCounters
    time_calls: bool = True

    def __init__(self) -> None:
        self.counters = DriverCounters()
        self._safe_lock = threading.Lock()

    def close(self) -> None:
        """Release the device; the default has nothing to release."""

    def _timed(self, started_s: float) -> None:
        """Count one public call whose hook started at ``started_s`` (perf_counter; 0.0: not timed)."""
        c = self.counters
        c.calls += 1
        if started_s:
            elapsed_s = _now_s() - started_s
            c.last_call_s = elapsed_s
            if elapsed_s > c.max_call_s:
                c.max_call_s = elapsed_s

    def _safe_call(self, what: str, hook: str) -> None:
        """Run the safe-state hook ``hook`` (a method name) under the driver's lock; never raises."""
        name = type(self).__name__
        try:
            if not self._safe_lock.acquire(timeout=SAFE_STOP_LOCK_TIMEOUT_S):
                self.counters.safe_stop_failures += 1
                LOG.error("%s.%s: another %s is still running; not repeated", name, what, what)
                return
        except BaseException:  # pragma: no cover - an interrupt while waiting: still never raise
            self.counters.safe_stop_failures += 1
            return
        started_s = _now_s() if self.time_calls else 0.0
        try:
            getattr(self, hook)()
        except Exception as exc:
            self.counters.safe_stop_failures += 1
            LOG.error("%s.%s failed: %s: %s", name, what, type(exc).__name__, exc)
        finally:
            self._timed(started_s)
            self._safe_lock.release()


def _contract(driver: Driver, method: str, expected: str, got: object) -> DriverContractError:
    return DriverContractError(
        f"{type(driver).__name__}.{method} returned {type(got).__name__}, expected {expected}"
    )


class Arm(Driver, ABC):
    """A joint-velocity-controlled robot arm. Hooks: ``_read_state``, ``_command_velocity``, ``_hold``."""

    def __init__(self) -> None:
        super().__init__()
        self._last_state_t_s = float("-inf")

    @property
    @abstractmethod
    def model(self) -> ArmModel:
        """The arm's kinematic description (DH table, joint limits, tool offset)."""

    @final
    def read_state(self) -> JointState:
        """The newest joint state. Raises ``ArmCommunicationError`` when the arm does not answer and
        ``DriverContractError`` when the driver returns something else than a consistent ``JointState``.
        A state whose time did not advance since the previous read counts as a stale read."""
        started_s = _now_s() if self.time_calls else 0.0
        try:
            state = self._read_state()
        finally:
            self._timed(started_s)
        if not isinstance(state, JointState):
            raise _contract(self, "read_state", "JointState", state)
        if len(state.positions_rad) != len(state.velocities_rad_s):
            raise DriverContractError(
                f"{type(self).__name__}.read_state returned {len(state.positions_rad)} positions and "
                f"{len(state.velocities_rad_s)} velocities"
            )
        if not state.t_s > self._last_state_t_s:
            self.counters.stale_reads += 1
        self._last_state_t_s = state.t_s
        return state

    @final
    def command_velocity(self, command: ArmCommand) -> None:
        """Send joint velocities for the next period. Raises ``ArmCommunicationError``."""
        started_s = _now_s() if self.time_calls else 0.0
        try:
            self._command_velocity(command)
        finally:
            self._timed(started_s)

    @final
    def hold(self) -> None:
        """Stop all joints and hold position. Thread-safe, never raises."""
        self._safe_call("hold", "_hold")

    @abstractmethod
    def _read_state(self) -> JointState:
        """The family's read of the joint state."""

    @abstractmethod
    def _command_velocity(self, command: ArmCommand) -> None:
        """The family's velocity command."""

    @abstractmethod
    def _hold(self) -> None:
        """The family's hold (may raise: ``hold()`` logs and counts it)."""


class ForceSensor(Driver, ABC):
    """A 6-axis force/torque sensor streaming at ``rate_hz``. Hook: ``_read``."""

    def __init__(self) -> None:
        super().__init__()
        self._last_sample: WrenchSample | None = None

    @property
    @abstractmethod
    def rate_hz(self) -> float:
        """The sensor's sample rate."""

    @final
    def read(self) -> WrenchSample | None:
        """The newest sample (the same object again if none arrived since), or None before the first.
        Raises ``SensorCommunicationError`` when the link fails and ``DriverContractError`` when the
        driver returns something else than a ``WrenchSample``. A read that brings no new sample (None,
        or the previous sequence number) counts as a stale read."""
        started_s = _now_s() if self.time_calls else 0.0
        try:
            sample = self._read()
        finally:
            self._timed(started_s)
        if sample is None:
            self.counters.stale_reads += 1
            return None
        if not isinstance(sample, WrenchSample):
            raise _contract(self, "read", "WrenchSample or None", sample)
        last = self._last_sample
        if last is not None and sample.sequence == last.sequence:
            self.counters.stale_reads += 1
        self._last_sample = sample
        return sample

    @abstractmethod
    def _read(self) -> WrenchSample | None:
        """The family's newest sample, or None before the first; never blocks."""


class CutterBox(Driver, ABC):
    """The milling-cutter control box: spindle drive and the supervisor's pedal. Hooks:
    ``_read_status``, ``_command``, ``_stop``."""

    @final
    def read_status(self) -> CutterStatus:
        """Spindle speed, set-point, pedal and drive state. Raises ``CutterCommunicationError`` and
        ``DriverContractError``."""
        started_s = _now_s() if self.time_calls else 0.0
        try:
            status = self._read_status()
        finally:
            self._timed(started_s)
        if not isinstance(status, CutterStatus):
            raise _contract(self, "read_status", "CutterStatus", status)
        return status

    @final
    def command(self, command: CutterCommand) -> None:
        """Enable/disable the spindle and set its speed. Raises ``CutterCommunicationError``."""
        started_s = _now_s() if self.time_calls else 0.0
        try:
            self._command(command)
        finally:
            self._timed(started_s)

    @final
    def stop(self) -> None:
        """Stop the spindle now (quick stop). Thread-safe, never raises."""
        self._safe_call("stop", "_stop")

    @abstractmethod
    def _read_status(self) -> CutterStatus:
        """The family's status read."""

    @abstractmethod
    def _command(self, command: CutterCommand) -> None:
        """The family's spindle command."""

    @abstractmethod
    def _stop(self) -> None:
        """The family's quick stop (may raise: ``stop()`` logs and counts it)."""


class Console(Driver, ABC):
    """The operator console: emergency stop, confirm and abort buttons. Hook: ``_read``."""

    @final
    def read(self) -> ConsoleState:
        """The console state; button presses are latched until read. Raises ``ConsoleCommunicationError``
        and ``DriverContractError``."""
        started_s = _now_s() if self.time_calls else 0.0
        try:
            state = self._read()
        finally:
            self._timed(started_s)
        if not isinstance(state, ConsoleState):
            raise _contract(self, "read", "ConsoleState", state)
        return state

    @abstractmethod
    def _read(self) -> ConsoleState:
        """The family's console read."""
