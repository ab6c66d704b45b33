"""ATI Net F/T Raw Data Transfer (RDT) over UDP: bytes ⇄ values, no I/O.

The client sends 8-byte requests ``>HHI``: the header 0x1234, a command (``CMD_STOP``,
``CMD_START_STREAMING``, ``CMD_SET_SOFTWARE_BIAS``) and a sample count (0: stream until stopped). The box
answers with 36-byte records ``>III6i``: ``rdt_sequence`` (one per datagram sent), ``ft_sequence`` (one
per internal F/T sample), the status word and Fx Fy Fz Tx Ty Tz in counts; a value is
counts / counts-per-unit, where the counts per force and per torque unit come from the box's calibration
(1,000,000 on a box configured for N and N·m at the default resolution).

Every decoder raises ``RdtFrameError`` (and nothing else) for bytes that are not what it decodes.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from drivers.errors import SensorFrameError

RDT_PORT = 49152
"""The Net F/T's RDT port (UDP)."""
RDT_HEADER = 0x1234
CMD_STOP = 0x0000
CMD_START_STREAMING = 0x0002
"""Real-time high-speed streaming."""
CMD_SET_SOFTWARE_BIAS = 0x0042
KNOWN_COMMANDS = frozenset({CMD_STOP, CMD_START_STREAMING, CMD_SET_SOFTWARE_BIAS})
STREAM_FOREVER = 0
"""A sample count of 0 asks for an endless stream."""

REQUEST = struct.Struct(">HHI")
RECORD = struct.Struct(">III6i")
REQUEST_SIZE = REQUEST.size  # 8
RECORD_SIZE = RECORD.size  # 36

DEFAULT_COUNTS_PER_FORCE = 1_000_000.0
DEFAULT_COUNTS_PER_TORQUE = 1_000_000.0
INT32_MIN = -(2**31)
INT32_MAX = 2**31 - 1
UINT32_MOD = 2**32

STATUS_OK = 0x0000_0000
STATUS_ERROR_SUMMARY = 0x8000_0000
"""Bit 31: the box reports an error or warning (any of the lower bits set)."""
STATUS_SATURATION = 0x0002_0000
"""Transducer saturation or A/D error: the values may be wrong although finite. The bit's position is
taken from ATI's status table as we read it; it could not be checked against a box here, which is why
``status_invalid`` (any bit set) decides what the driver reports, not this bit alone."""
STATUS_SATURATION_EMULATED = STATUS_ERROR_SUMMARY | STATUS_SATURATION
"""What the emulator's overrange fault sends (and a real box's status on saturation)."""


class RdtFrameError(SensorFrameError):
    """Bytes that are not an RDT request or record (wrong length or header)."""


@dataclass(frozen=True, slots=True)
class RdtRequest:
    command: int
    sample_count: int


@dataclass(frozen=True, slots=True)
class RdtRecord:
    """One RDT record, values still in counts."""

    rdt_sequence: int
    ft_sequence: int
    status: int
    counts: tuple[int, int, int, int, int, int]


def encode_request(command: int, sample_count: int = STREAM_FOREVER) -> bytes:
    """The 8-byte request. Raises ``ValueError`` for a command or count out of range."""
    if command not in KNOWN_COMMANDS:
        raise ValueError(f"unknown RDT command {command:#06x}")
    if not 0 <= sample_count < UINT32_MOD:
        raise ValueError(f"sample count {sample_count} is not a uint32")
    return REQUEST.pack(RDT_HEADER, command, sample_count)


def decode_request(data: bytes) -> RdtRequest:
    """Parse a request (the emulator's side). Raises ``RdtFrameError``."""
    if len(data) != REQUEST_SIZE:
        raise RdtFrameError(f"RDT request of {len(data)} bytes (expected {REQUEST_SIZE})")
    header, command, count = REQUEST.unpack(data)
    if header != RDT_HEADER:
        raise RdtFrameError(f"RDT request header {header:#06x} (expected {RDT_HEADER:#06x})")
    if command not in KNOWN_COMMANDS:
        raise RdtFrameError(f"unknown RDT command {command:#06x}")
    return RdtRequest(command, count)


def encode_record(record: RdtRecord) -> bytes:
    """The 36-byte record. Raises ``ValueError`` for fields out of range."""
    try:
        return RECORD.pack(record.rdt_sequence, record.ft_sequence, record.status, *record.counts)
    except struct.error as exc:
        raise ValueError(f"RDT record out of range: {exc}") from None


def decode_record(data: bytes) -> RdtRecord:
    """Parse a record. Raises ``RdtFrameError`` when ``data`` is not exactly one record."""
    if len(data) != RECORD_SIZE:
        raise RdtFrameError(f"RDT record of {len(data)} bytes (expected {RECORD_SIZE})")
    rdt_seq, ft_seq, status, fx, fy, fz, tx, ty, tz = RECORD.unpack(data)
    return RdtRecord(rdt_seq, ft_seq, status, (fx, fy, fz, tx, ty, tz))


def counts_to_wrench(
    counts: tuple[int, int, int, int, int, int], counts_per_force: float, counts_per_torque: float
) -> tuple[float, float, float, float, float, float]:
    """Counts to (Fx, Fy, Fz in N; Tx, Ty, Tz in N·m) for a box calibrated in N and N·m."""
    fx, fy, fz, tx, ty, tz = counts
    return (
        fx / counts_per_force,
        fy / counts_per_force,
        fz / counts_per_force,
        tx / counts_per_torque,
        ty / counts_per_torque,
        tz / counts_per_torque,
    )


def wrench_to_counts(
    wrench: tuple[float, float, float, float, float, float],
    counts_per_force: float,
    counts_per_torque: float,
) -> tuple[tuple[int, int, int, int, int, int], bool]:
    """Values to counts, rounded and clamped to int32, and whether any value was clamped or not finite
    (the emulator then reports saturation, as the box's A/D would)."""
    out: list[int] = []
    clipped = False
    for i, value in enumerate(wrench):
        scale = counts_per_force if i < 3 else counts_per_torque
        if not math.isfinite(value):
            out.append(0)
            clipped = True
            continue
        c = round(value * scale)
        if c < INT32_MIN or c > INT32_MAX:
            clipped = True
            c = max(INT32_MIN, min(INT32_MAX, c))
        out.append(c)
    return (out[0], out[1], out[2], out[3], out[4], out[5]), clipped


def status_overrange(status: int) -> bool:
    """The status word reports saturation or an A/D error (values unreliable)."""
    return bool(status & STATUS_SATURATION)


def status_invalid(status: int) -> bool:
    """Any status bit set: the sample is not to be trusted. (pynetft, the independent RDT client, treats
    every non-zero status word as a serious device status; checked bit by bit against our emulator.)"""
    return status != STATUS_OK


def sequence_step(previous: int, current: int) -> int:
    """How far a uint32 sequence moved from ``previous`` to ``current`` (wrapping at 2³²); 0 for a repeat,
    a large value (≥ 2³¹) for one that went backwards."""
    return (current - previous) % UINT32_MOD
