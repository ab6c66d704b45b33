"""The cutter drive's emulator in ``cranifsm emulate``: the emulated world's spindle behind a CiA 402
drive on a CANopen bus that the driver reaches from its own process, through python-can-remote.

The hardware profile's ``[cutter]`` names ``interface = "remote"`` and ``channel = "ws://HOST:PORT/"``;
the emulator runs a python-can-remote server on that address over a private ``virtual`` channel and
puts the drive (``CutterDriveEmulator``, node ``node_id``) on the same channel. Other interfaces cannot
cross processes here (``virtual`` is one process's; ``udp_multicast`` leaves loopback on these
machines; there is no SocketCAN) and are refused in one line.

The drive owns the world's spindle: it ramps it by its own state machine and ramp objects
(0x6083-0x6085; the EDS's, or what the driver writes), the pedal is the world's supervisor (with
``pedal_release``), and the world's cutting sees the drive's speed. Wire faults:

- ``spindle_fault``: a drive fault at its onset (FAULT REACTION, FAULT with 0x603F = 0x2310,
  over-current, and an EMCY), its condition cleared at its end (the master must reset it);
- ``spindle_stall``, ``spindle_no_start``, ``estop``: the drive's conditions (the burr blocked, no
  torque, safe torque off), reported through the statusword and the speed as a real drive does;
- ``cutter_comm_loss``: the drive's heartbeat stops at its onset (its PDOs and SDO server go on: a
  heartbeat producer that died) and resumes at its end. Only the driver's heartbeat supervision can
  see it (canopen has no consumer timeout): ``CutterCommunicationError`` after
  ``heartbeat_timeout_ms``, the safety layer's ``spindle_fault`` ("cutter box does not answer").
"""

from __future__ import annotations

import threading
import uuid
from typing import Any
from urllib.parse import urlparse

import can

from drivers.cia402.emulator import DEFAULT_SPIN_DOWN_S, DEFAULT_SPIN_UP_S, CutterDriveEmulator
from drivers.cia402.options import parse_options
from drivers.emulate.context import Emulation, EmulationContext, EmulationError, Endpoint
from drivers.errors import DriverConfigError, DriverUnavailableError
from drivers.sim.spindle import CIA402_OVERCURRENT, SpindleDrive

PROTOCOL = "canopen/python-can-remote"


class _DriveSpindle:
    """The world's ``spindle`` while the drive emulator owns it: every read goes to the drive's
    spindle; the world's own step is ignored (the drive steps it, once per period, before the world)."""

    def __init__(self, drive: SpindleDrive) -> None:
        self._drive = drive

    def step(self, dt_s: float, **_conditions: bool) -> None:
        """Nothing: the drive emulator ramps the spindle."""

    def __getattr__(self, name: str) -> Any:
        return getattr(self._drive, name)


def _remote_address(options: Any) -> tuple[str, int]:
    if options.interface != "remote":
        raise DriverConfigError(
            "hardware profile",
            "cutter.interface",
            f"emulate serves the cutter across processes through python-can-remote only: "
            f'interface = "remote" and channel = "ws://127.0.0.1:PORT/" (got {options.interface!r})',
        )
    url = urlparse(options.channel)
    if url.scheme != "ws" or not url.hostname or url.port is None:
        raise DriverConfigError(
            "hardware profile", "cutter.channel", f"must be ws://HOST:PORT/ (got {options.channel!r})"
        )
    return url.hostname, url.port


class CiA402Emulation(Emulation):
    """The drive and its python-can-remote server (see the module)."""

    def __init__(self, context: EmulationContext) -> None:
        try:
            from can_remote.server import RemoteServer  # type: ignore[import-untyped]
        except ImportError:
            raise DriverUnavailableError(
                "the cia402 emulator serves CAN through python-can-remote: pip install python-can-remote"
            ) from None

        options = parse_options(context.options)
        host, port = _remote_address(options)
        world = context.world
        channel = f"cranifsm-emulate-{uuid.uuid4().hex[:8]}"
        try:
            self.server = RemoteServer(host, port, interface="virtual", channel=channel)
        except OSError as exc:
            raise EmulationError(f"cutter: cannot listen on {host}:{port} ({exc})") from None
        self._thread = threading.Thread(target=self.server.serve_forever, name="can-remote", daemon=True)
        self._thread.start()
        scenario = world.setup.scenario.spindle
        spindle = SpindleDrive(
            scenario.spin_up_s or DEFAULT_SPIN_UP_S, scenario.spin_down_s or DEFAULT_SPIN_DOWN_S
        )
        spindle.max_speed_rpm = options.max_speed_rpm
        try:
            self.drive = CutterDriveEmulator(
                can.Bus(interface="virtual", channel=channel),
                options.node_id,
                spindle,
                velocity_units_per_rpm=options.velocity_units_per_rpm,
                pedal_bit=options.pedal_bit,
                pedal_source=world.pedal_held,
                eds=options.eds,
            )
        except BaseException:
            self._close_server()
            raise
        world.spindle = _DriveSpindle(spindle)  # type: ignore[assignment]
        self._drive_fault = False
        self._heartbeat_stopped = False
        super().__init__([Endpoint(str(context.role), PROTOCOL, f"{options.channel} node {options.node_id}")])

    def wire_faults(self, active: frozenset[str]) -> None:
        drive = self.drive
        fault = "spindle_fault" in active
        if fault and not self._drive_fault:
            drive.inject_drive_fault(CIA402_OVERCURRENT)
        elif self._drive_fault and not fault:
            drive.clear_drive_fault()
        self._drive_fault = fault
        silent = "cutter_comm_loss" in active
        if silent and not self._heartbeat_stopped:
            drive.stop_heartbeat()
        elif self._heartbeat_stopped and not silent:
            drive.resume_heartbeat()
        self._heartbeat_stopped = silent
        drive.stalled = "spindle_stall" in active
        drive.no_start = "spindle_no_start" in active
        drive.estop = "estop" in active

    def step(self, dt_s: float) -> None:
        self.drive.step(dt_s)

    def counters(self) -> dict[str, int]:
        return dict(self.drive.counters)

    def _close_server(self) -> None:
        self.server.shutdown()
        self.server.server_close()
        self._thread.join(timeout=2.0)

    def close(self) -> None:
        self.drive.close()
        self._close_server()


def serve(context: EmulationContext) -> Emulation:
    return CiA402Emulation(context)
