"""Bringing the drive up: the bus, the SDO set-up and the NMT start, all bounded, all before the first
tick (the only place the driver uses SDO).

Each failure is a ``CutterCommunicationError`` whose text is one line naming the bus, the node and what
did not happen (which object, which frame), and, when the node does not answer, the node ids that were
heard on the bus (a wrong ``node_id`` shows at once).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import can
import canopen
from canopen.sdo import SdoAbortedError, SdoCommunicationError

from drivers.cia402 import objects
from drivers.cia402.options import CiA402Options
from drivers.cia402.pdo_codec import PdoLayout, PdoMappingError
from drivers.errors import CutterCommunicationError

PDO_NOT_VALID = 1 << 31
RPDO_EVENT_TIMER = 5
"""Sub-index of an RPDO's event timer: its deadline monitoring (CiA 301)."""
COB_ID_MASK = 0x7FF
SETUP_POLL_S = 0.005
NMT_START_REMOTE_NODE = 0x01


@dataclass(frozen=True)
class DriveLink:
    """What set-up found: the PDO layouts and COB-IDs the tick uses."""

    tpdo1: PdoLayout
    tpdo2: PdoLayout
    rpdo1: PdoLayout
    cob_tpdo1: int
    cob_tpdo2: int
    cob_rpdo1: int


def open_bus(options: CiA402Options) -> can.BusABC:
    """The python-can bus of the profile. Raises ``CutterCommunicationError``."""
    kwargs: dict[str, Any] = {"interface": options.interface, "channel": options.channel}
    if options.bitrate is not None and options.interface not in ("virtual", "remote"):
        kwargs["bitrate"] = options.bitrate
    try:
        return can.Bus(**kwargs)
    except Exception as exc:  # python-can backends raise anything from OSError to ImportError
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise CutterCommunicationError(
            f"cia402 cutter: cannot open CAN {options.describe()}: {reason}"
        ) from None


def _heard(network: canopen.Network, node_id: int) -> str:
    others = sorted(n for n in network.scanner.nodes if n != node_id)
    return f"node ids heard on the bus: {', '.join(map(str, others))}" if others else "no other node heard"


class _Sdo:
    """SDO reads and writes with one-line errors."""

    def __init__(self, node: canopen.RemoteNode, network: canopen.Network, options: CiA402Options) -> None:
        self._node = node
        self._network = network
        self._options = options

    def _entry(self, index: int, subindex: int | None) -> Any:
        obj = self._node.sdo[index]
        return obj if subindex is None else obj[subindex]

    def _fail(self, what: str, index: int, subindex: int | None, exc: Exception) -> CutterCommunicationError:
        where = f"0x{index:04X}" + ("" if subindex is None else f":{subindex:02X}")
        o = self._options
        if isinstance(exc, SdoAbortedError):
            return CutterCommunicationError(f"cia402 cutter: {o.describe()} refused to {what} {where}: {exc}")
        return CutterCommunicationError(
            f"cia402 cutter: {o.describe()} does not answer SDO ({what} {where}); check node_id, bitrate "
            f"and wiring ({_heard(self._network, o.node_id)})"
        )

    def read(self, index: int, subindex: int | None = None) -> int:
        try:
            return int(self._entry(index, subindex).raw)
        except (SdoCommunicationError, SdoAbortedError) as exc:
            raise self._fail("read", index, subindex, exc) from None

    def write(self, index: int, value: int, subindex: int | None = None) -> None:
        try:
            self._entry(index, subindex).raw = value
        except (SdoCommunicationError, SdoAbortedError) as exc:
            raise self._fail("write", index, subindex, exc) from None


def _layout(
    sdo: _Sdo, dictionary: Any, mapping: int, required: tuple[int, ...], name: str, o: CiA402Options
) -> PdoLayout:
    count = sdo.read(mapping, 0)
    entries = [sdo.read(mapping, i) for i in range(1, count + 1)]
    types = {obj.index: obj.data_type for obj in dictionary.values() if hasattr(obj, "data_type")}
    try:
        return PdoLayout.from_entries(entries, types, required, name)
    except PdoMappingError as exc:
        raise CutterCommunicationError(
            f"cia402 cutter: {o.describe()}: {exc}; configure the drive to the mapping of {o.eds.name}"
        ) from None


def _cob_id(sdo: _Sdo, communication: int, name: str, o: CiA402Options) -> int:
    value = sdo.read(communication, 1)
    if value & PDO_NOT_VALID:
        raise CutterCommunicationError(
            f"cia402 cutter: {o.describe()}: {name} is disabled (COB-ID 0x{value:X})"
        )
    return value & COB_ID_MASK


def configure(node: canopen.RemoteNode, network: canopen.Network, o: CiA402Options) -> DriveLink:
    """Check the drive and set it up by SDO: device type, supported modes, PDO mapping, profile
    velocity mode, quick-stop option code, heartbeat producer time."""
    sdo = _Sdo(node, network, o)
    device_type = sdo.read(objects.DEVICE_TYPE)
    if device_type & 0xFFFF != objects.CIA402_PROFILE:
        raise CutterCommunicationError(
            f"cia402 cutter: {o.describe()} is not a CiA 402 drive (device type 0x{device_type:08X})"
        )
    if not sdo.read(objects.SUPPORTED_DRIVE_MODES) & objects.SUPPORTS_PROFILE_VELOCITY:
        raise CutterCommunicationError(f"cia402 cutter: {o.describe()} has no profile velocity mode (0x6502)")
    dictionary = node.object_dictionary
    link = DriveLink(
        tpdo1=_layout(sdo, dictionary, objects.TPDO1_MAPPING, objects.TPDO1_OBJECTS, "TPDO1", o),
        tpdo2=_layout(sdo, dictionary, objects.TPDO2_MAPPING, objects.TPDO2_OBJECTS, "TPDO2", o),
        rpdo1=_layout(sdo, dictionary, objects.RPDO1_MAPPING, objects.RPDO1_OBJECTS, "RPDO1", o),
        cob_tpdo1=_cob_id(sdo, objects.TPDO1_COMMUNICATION, "TPDO1", o),
        cob_tpdo2=_cob_id(sdo, objects.TPDO2_COMMUNICATION, "TPDO2", o),
        cob_rpdo1=_cob_id(sdo, objects.RPDO1_COMMUNICATION, "RPDO1", o),
    )
    sdo.write(objects.QUICK_STOP_OPTION_CODE, objects.QUICK_STOP_RAMP_THEN_DISABLE)
    sdo.write(objects.MODES_OF_OPERATION, objects.PROFILE_VELOCITY_MODE)
    mode = sdo.read(objects.MODES_OF_OPERATION_DISPLAY)
    if mode != objects.PROFILE_VELOCITY_MODE:
        raise CutterCommunicationError(
            f"cia402 cutter: {o.describe()} stays in mode {mode} after 0x6060 = 3 (profile velocity)"
        )
    sdo.write(objects.PRODUCER_HEARTBEAT_TIME, o.heartbeat_producer_ms)
    if o.rpdo_deadline_ms:
        try:
            sdo.write(objects.RPDO1_COMMUNICATION, o.rpdo_deadline_ms, subindex=RPDO_EVENT_TIMER)
        except CutterCommunicationError as exc:
            raise CutterCommunicationError(
                f"{exc} (no RPDO deadline monitoring? set rpdo_deadline_ms = 0 and supervise the "
                "master by heartbeat consumer or node guarding on the drive)"
            ) from None
    return link


def start_and_wait(
    node: canopen.RemoteNode,
    o: CiA402Options,
    ready: Callable[[], str | None],
    clock: Callable[[], float] = time.monotonic,
) -> None:
    """NMT start, then wait (at most ``setup_timeout_s``) until ``ready()`` returns None; it returns
    what is still missing otherwise (e.g. "no heartbeat"), which the error names."""
    node.nmt.send_command(NMT_START_REMOTE_NODE)
    deadline = clock() + o.setup_timeout_s
    missing = ready()
    while missing is not None:
        if clock() > deadline:
            raise CutterCommunicationError(
                f"cia402 cutter: {o.describe()} answered SDO but after NMT start {missing} within "
                f"{o.setup_timeout_s:g} s"
            )
        time.sleep(SETUP_POLL_S)
        missing = ready()
