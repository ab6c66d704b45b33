"""``CiA402CutterBox``: the cutter box as a CiA 402 profile-velocity drive over CANopen.

Per tick only PDOs: ``read_status`` returns what the latest TPDO1 (statusword, mode, digital inputs)
and TPDO2 (velocity actual, error code) said, received by canopen's notifier thread; ``command`` sends
one RPDO1 (controlword, target velocity) with the controlword that steps the power state machine one
transition toward where the command wants it (``statemachine.next_controlword``). Nothing in a tick
waits for the drive.

Supervision (canopen has no heartbeat consumer): a heartbeat older than ``heartbeat_timeout_ms``, a
heartbeat saying the node left OPERATIONAL, or a TPDO older than ``pdo_timeout_ms`` makes
``read_status`` and ``command`` raise ``CutterCommunicationError``, which the safety monitor turns
into ``spindle_fault``. A drive fault (statusword FAULT or FAULT REACTION ACTIVE, or a statusword that
codes no state) is the status's ``fault`` with the error code 0x603F.

Enabling: ``enabled`` → OPERATION ENABLED at the target velocity; disabled → SWITCHED ON with target 0
(a controlled spin-down on the drive's profile deceleration). A faulted drive is reset (the
controlword's bit-7 edge) only by a *disable* command, at most every ``FAULT_RESET_RETRY_S``: it never
restarts on its own. ``stop()`` sends the quick-stop command from any thread and never raises.
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from collections.abc import Callable
from typing import Any

import can
import canopen

from drivers.cia402 import objects
from drivers.cia402.bringup import DriveLink, configure, open_bus, start_and_wait
from drivers.cia402.options import CiA402Options
from drivers.cia402.pdo_codec import PdoFrameError
from drivers.cia402.statemachine import (
    CW_QUICK_STOP,
    FAULT_STATES,
    State,
    Target,
    decode_statusword,
    next_controlword,
)
from drivers.errors import CutterCommunicationError
from drivers.interfaces import CutterBox
from drivers.types import CutterCommand, CutterStatus

log = logging.getLogger(__name__)

FAULT_RESET_RETRY_S = 0.5
"""A fault that persists is reset again at most this often (a reset per tick would flood the bus)."""
SEND_TIMEOUT_S = 0.002
"""A frame the CAN controller cannot queue within this is dropped and counted: well inside a tick."""
STOP_LOCK_TIMEOUT_S = 0.002
"""``stop()`` sends even if a command holds the lock longer than this (its frame is the later one)."""
EMCY_LENGTH = 8
UNDECODABLE_STATUSWORD_CODE = 0xFF01
"""The status's fault code for a statusword that codes no CiA 402 state (manufacturer range)."""

COUNTER_NAMES = (
    "frames",
    "bad_frames",
    "foreign_frames",
    "heartbeats",
    "heartbeat_timeouts",
    "stale_reads",
    "emcy_frames",
    "commands",
    "quick_stops",
    "fault_resets",
    "send_errors",
)


CONTRACT_COUNTERS = frozenset({"frames", "bad_frames", "foreign_frames", "stale_reads"})
"""The drive events that are also the driver contract's common counters (``drivers.interfaces``)."""


class _FrameCounter(can.Listener):
    """Counts every frame and those of other nodes (an unexpected sender never changes our state)."""

    def __init__(self, node_id: int, count: Callable[[str], None]) -> None:
        self._node_id = node_id
        self._count = count

    def on_message_received(self, msg: can.Message) -> None:
        can_id = msg.arbitration_id
        if can_id & 0x7F != self._node_id and can_id not in (0x000, 0x080):
            self._count("foreign_frames")

    def stop(self) -> None:
        """Nothing to release."""


class CiA402CutterBox(CutterBox):
    """One CiA 402 spindle drive on one CAN bus. Opening brings it up (bounded by
    ``setup_timeout_s``) or raises ``CutterCommunicationError`` with everything closed again."""

    def __init__(self, options: CiA402Options, clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__()
        self._o = options
        self._clock = clock
        self._units_per_rpm = options.velocity_units_per_rpm
        self._pedal_mask = 1 << options.pedal_bit
        self.drive_counters: dict[str, int] = dict.fromkeys(COUNTER_NAMES, 0)
        """The drive's own events (heartbeats, EMCY frames, commands, quick stops, fault resets, ...);
        the contract's common ``counters`` (frames, bad and foreign frames, stale reads, timeouts) are
        kept beside them by ``_count``."""
        self._lock = threading.Lock()
        self._tpdo1: tuple[float, int, int, int] | None = None  # (time, statusword, mode, inputs)
        self._tpdo2: tuple[float, int, int] | None = None  # (time, velocity units, error code)
        self._heartbeat: tuple[float, int] | None = None  # (time, NMT state)
        self._link_lost = False
        self._heartbeat_lost = False
        self._last_controlword = 0
        self._setpoint_rpm = 0.0
        self._last_reset_s = -math.inf
        self._closed = False
        bus = open_bus(options)
        self._network = canopen.Network(bus)
        # close() waits up to one receive cycle for canopen's notifier thread
        self._network.NOTIFIER_CYCLE = objects.NOTIFIER_CYCLE_S
        listeners: list[Any] = self._network.listeners  # canopen types it as its own listener only
        listeners.append(_FrameCounter(options.node_id, self._count))
        try:
            self._node = canopen.RemoteNode(
                options.node_id, objects.load_object_dictionary(options.node_id, options.eds)
            )
            self._network.add_node(self._node)
            self._network.connect()
            self._link: DriveLink = configure(self._node, self._network, options)
            self._subscribe()
            start_and_wait(self._node, options, self._missing, clock)
        except BaseException:
            self._shutdown()
            raise

    # ---- reception (canopen's notifier thread) -----------------------------------------------------

    def _subscribe(self) -> None:
        link, node_id = self._link, self._o.node_id
        # Our handlers replace canopen's heartbeat and EMCY consumers for this node: theirs raise on a
        # short frame, which stops the callbacks after them, so a bad frame would go uncounted.
        self._network.unsubscribe(objects.COB_HEARTBEAT + node_id, self._node.nmt.on_heartbeat)
        self._network.unsubscribe(objects.COB_EMCY + node_id, self._node.emcy.on_emcy)
        self._network.subscribe(link.cob_tpdo1, self._on_tpdo1)
        self._network.subscribe(link.cob_tpdo2, self._on_tpdo2)
        self._network.subscribe(objects.COB_HEARTBEAT + node_id, self._on_heartbeat)
        self._network.subscribe(objects.COB_EMCY + node_id, self._on_emcy)

    def _on_tpdo1(self, can_id: int, data: bytearray, timestamp: float) -> None:
        try:
            values = self._link.tpdo1.decode(data)
        except PdoFrameError:
            self._count("bad_frames")
            return
        self._count("frames")
        layout = self._link.tpdo1
        self._tpdo1 = (
            self._clock(),
            values[layout.position(objects.STATUSWORD)],
            values[layout.position(objects.MODES_OF_OPERATION_DISPLAY)],
            values[layout.position(objects.DIGITAL_INPUTS)],
        )

    def _on_tpdo2(self, can_id: int, data: bytearray, timestamp: float) -> None:
        try:
            values = self._link.tpdo2.decode(data)
        except PdoFrameError:
            self._count("bad_frames")
            return
        self._count("frames")
        layout = self._link.tpdo2
        self._tpdo2 = (
            self._clock(),
            values[layout.position(objects.VELOCITY_ACTUAL)],
            values[layout.position(objects.ERROR_CODE)],
        )

    def _on_heartbeat(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if len(data) != 1:
            self._count("bad_frames")
            return
        self._count("heartbeats")
        self._heartbeat = (self._clock(), data[0] & 0x7F)

    def _on_emcy(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if len(data) != EMCY_LENGTH:
            self._count("bad_frames")
            return
        self._count("emcy_frames")
        code = data[0] | data[1] << 8
        if code:
            log.warning("cia402 cutter: node %d reports emergency 0x%04X", self._o.node_id, code)

    def _missing(self) -> str | None:
        """What set-up still waits for after NMT start, or None."""
        if self._heartbeat is None:
            return "no heartbeat came (is its 0x1017 producer time 0?)"
        if self._heartbeat[1] != objects.NMT_OPERATIONAL:
            return f"it stayed {objects.NMT_STATE_NAMES.get(self._heartbeat[1], hex(self._heartbeat[1]))}"
        if self._tpdo1 is None:
            return f"no TPDO1 (COB-ID 0x{self._link.cob_tpdo1:03X}) came"
        if self._tpdo2 is None:
            return f"no TPDO2 (COB-ID 0x{self._link.cob_tpdo2:03X}) came"
        return None

    # ---- supervision -------------------------------------------------------------------------------

    def _link_problem(self, now: float) -> tuple[str, str] | None:
        """``(kind, text)`` of what is wrong with the link, or None; kinds: closed, reception,
        heartbeat, nmt, pdo (in this order of precedence)."""
        heartbeat, tpdo1, tpdo2 = self._heartbeat, self._tpdo1, self._tpdo2
        o = self._o
        if self._closed:
            return "closed", "the driver is closed"
        if self._network.notifier is not None and self._network.notifier.exception is not None:
            return "reception", f"CAN reception stopped: {self._network.notifier.exception}"
        if heartbeat is None or now - heartbeat[0] > o.heartbeat_timeout_s:
            age = "never" if heartbeat is None else f"{(now - heartbeat[0]) * 1000.0:.0f} ms ago"
            text = f"no heartbeat from node {o.node_id} (last {age}, timeout {o.heartbeat_timeout_ms:g} ms)"
            return "heartbeat", text
        if heartbeat[1] != objects.NMT_OPERATIONAL:
            name = objects.NMT_STATE_NAMES.get(heartbeat[1], f"state 0x{heartbeat[1]:02X}")
            return "nmt", f"node {o.node_id} left OPERATIONAL (heartbeat says {name}); its PDOs are off"
        if tpdo1 is None or tpdo2 is None or now - min(tpdo1[0], tpdo2[0]) > o.pdo_timeout_s:
            return "pdo", f"no TPDO from node {o.node_id} within {o.pdo_timeout_ms:g} ms (status stale)"
        return None

    def _check_link(self) -> None:
        """Raise ``CutterCommunicationError`` if the link is not good now. Counts each heartbeat loss
        once (``heartbeat_timeouts``) and each check that found the status stale (``stale_reads``)."""
        problem = self._link_problem(self._clock())
        kind = problem[0] if problem is not None else None
        if (kind == "heartbeat") != self._heartbeat_lost:
            self._heartbeat_lost = kind == "heartbeat"
            if self._heartbeat_lost:
                self._count("heartbeat_timeouts")
        if problem is None:
            self._link_lost = False
            return
        if kind == "pdo":
            self._count("stale_reads")
        if not self._link_lost:
            self._link_lost = True
            log.warning("cia402 cutter: %s", problem[1])
        raise CutterCommunicationError(f"cia402 cutter: {problem[1]}")

    def _count(self, name: str) -> None:
        """One drive event; the events the driver contract names are counted in ``counters`` too."""
        self.drive_counters[name] += 1
        if name in CONTRACT_COUNTERS:
            setattr(self.counters, name, getattr(self.counters, name) + 1)
        elif name == "heartbeat_timeouts":
            self.counters.timeouts += 1

    @property
    def drive_state(self) -> State:
        """The power state the latest statusword codes (``UNKNOWN`` before the first)."""
        tpdo1 = self._tpdo1
        return State.UNKNOWN if tpdo1 is None else decode_statusword(tpdo1[1])

    # ---- the CutterBox contract's hooks (drivers.interfaces: the public methods time and check them) --

    def _read_status(self) -> CutterStatus:
        self._check_link()
        return self._status()

    def _command(self, command: CutterCommand) -> None:
        """Step toward the command. Raises ``CutterCommunicationError`` on a lost link (nothing sent)
        and ``ValueError`` for a non-finite or negative speed."""
        speed_rpm = float(command.spindle_speed_rpm)
        if not (math.isfinite(speed_rpm) and speed_rpm >= 0.0):
            raise ValueError(f"spindle speed must be finite and ≥ 0 rpm, got {speed_rpm}")
        self._check_link()
        self._step_toward(command.enabled, speed_rpm)

    def _stop(self) -> None:
        """The quick stop (``stop()``, the contract's final method, runs it under the driver's lock,
        logs and counts a failure, and never raises)."""
        self._quick_stop()

    def close(self) -> None:
        """Quick stop, then release the bus (the drive brakes and disables itself)."""
        if self._closed:
            return
        self.stop()
        self._closed = True
        self._shutdown()

    # ---- the steps ---------------------------------------------------------------------------------

    def _status(self) -> CutterStatus:
        """The status the latest TPDOs give (the link was checked)."""
        tpdo1, tpdo2 = self._tpdo1, self._tpdo2
        assert tpdo1 is not None and tpdo2 is not None  # _check_link saw both
        _, statusword, _mode, inputs = tpdo1
        t_s, velocity_units, error_code = tpdo2
        state = decode_statusword(statusword)
        fault = state in FAULT_STATES or state is State.UNKNOWN
        if state is State.UNKNOWN and not error_code:
            error_code = UNDECODABLE_STATUSWORD_CODE
        return CutterStatus(
            t_s=max(tpdo1[0], t_s),
            spindle_speed_rpm=abs(velocity_units) / self._units_per_rpm,
            spindle_setpoint_rpm=self._setpoint_rpm,
            enabled=state is State.OPERATION_ENABLED,
            pedal_held=bool(inputs & self._pedal_mask),
            fault=fault,
            fault_code=error_code if fault else 0,
        )

    def _step_toward(self, enabled: bool, speed_rpm: float) -> None:
        """One controlword toward running at ``speed_rpm`` (``enabled``) or SWITCHED ON, with the
        target velocity, in one RPDO."""
        tpdo1 = self._tpdo1
        assert tpdo1 is not None  # the link was checked
        now = self._clock()
        with self._lock:
            target = Target.OPERATION_ENABLED if enabled else Target.SWITCHED_ON
            state = decode_statusword(tpdo1[1])
            due = now - self._last_reset_s >= FAULT_RESET_RETRY_S
            reset = not enabled and state is State.FAULT and due
            controlword = next_controlword(state, target, self._last_controlword, reset)
            if controlword & 0x80 and not self._last_controlword & 0x80:
                self._last_reset_s = now
                self._count("fault_resets")
            setpoint = min(speed_rpm, self._o.max_speed_rpm) if enabled else 0.0
            self._setpoint_rpm = setpoint
            self._last_controlword = controlword
            self._send_rpdo(controlword, round(setpoint * self._units_per_rpm))
            self._count("commands")

    def _quick_stop(self) -> None:
        """The quick-stop command, whatever the state; it waits at most ``STOP_LOCK_TIMEOUT_S`` for a
        command in progress. Raises what the send raises (``stop()`` catches it)."""
        locked = self._lock.acquire(timeout=STOP_LOCK_TIMEOUT_S)
        try:
            self._last_controlword = CW_QUICK_STOP
            self._setpoint_rpm = 0.0
            self._send_rpdo(CW_QUICK_STOP, 0)
            self._count("quick_stops")
        finally:
            if locked:
                self._lock.release()

    # ---- internals ---------------------------------------------------------------------------------

    def _send_rpdo(self, controlword: int, target_units: int) -> None:
        """Send RPDO1; a frame the bus refuses is counted (``send_errors``) and raised as
        ``CutterCommunicationError``."""
        link = self._link
        data = link.rpdo1.encode({objects.CONTROLWORD: controlword, objects.TARGET_VELOCITY: target_units})
        message = can.Message(arbitration_id=link.cob_rpdo1, data=data, is_extended_id=False)
        bus = self._network.bus
        try:
            if bus is None:
                raise can.CanOperationError("the bus is closed")
            bus.send(message, timeout=SEND_TIMEOUT_S)
        except can.CanError as exc:
            self._count("send_errors")
            raise CutterCommunicationError(f"cia402 cutter: RPDO1 not sent: {exc}") from None

    def _shutdown(self) -> None:
        with contextlib.suppress(Exception):
            self._network.disconnect()
