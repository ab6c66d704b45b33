"""Bota Systems serial F/T sensors, generation 0 ("Bota_Binary_gen0"): bytes ⇄ values, no I/O.

Streaming frames are 37 bytes, little-endian: the header 0xAA, 34 data bytes (uint16 status, Fx Fy Fz
Tx Ty Tz as float32 in N and N·m, uint32 timestamp in µs, float32 temperature in °C) and the
CRC-16/X-25 of the 34 data bytes. ``FrameParser`` finds frames in a byte stream and resynchronises
after garbage: it looks for a header, checks the CRC, and on a mismatch moves on by one byte.

The set-up is ASCII: ``C`` (to configuration mode), ``c,<temperature compensation>,<use calibration>,
<data format>,<baud index>`` (communication set-up), ``f,<sinc length>,<chop>,<fast>,<FIR disable>``
(filter set-up), ``s`` (save), ``R`` (to run mode: frames stream); each is answered
``r,<error>,<command letter>,<code>`` with error 0 on success. A sensor prints ``App Init`` when it
boots (it reboots when the port opens). With chop, fast and the FIR filter off, the output period is
``sinc length × SINC_PERIOD_S`` (256 → 5 ms, 200 Hz).

Decoders raise ``BotaFrameError`` (and nothing else) for bytes that are not what they decode.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from drivers.errors import SensorFrameError

FRAME_HEADER = 0xAA
DATA = struct.Struct("<H6fIf")
CRC = struct.Struct("<H")
DATA_SIZE = DATA.size  # 34
FRAME_SIZE = 1 + DATA_SIZE + CRC.size  # 37

STATUS_THROTTLED = 0x0001
"""The sensor's application took too long for one cycle (a frame may be late)."""
STATUS_OVERRANGE = 0x0002
"""A gauge is beyond its range: the values may be wrong although finite."""
STATUS_INVALID = 0x0004
"""The measurement is invalid."""
STATUS_RAW = 0x0008
"""Raw gauge values (calibration off): not a wrench in N and N·m."""
STATUS_UNRELIABLE = STATUS_OVERRANGE | STATUS_INVALID | STATUS_RAW
"""Status bits after which the driver reports the sample as ``overrange`` (values not to be trusted)."""

BAUD_RATES = (9600, 57600, 115200, 230400, 460800)
"""The ``c`` command's baud index: position in this tuple."""
DEFAULT_BAUD_RATE = 460800
SINC_PERIOD_S = 19.53125e-6
"""Output period per unit of sinc length (chop, fast and FIR off): 256 → 5 ms."""
SINC_LENGTH_MIN = 51
SINC_LENGTH_MAX = 512
DEFAULT_SINC_LENGTH = 256

CMD_CONFIG = "C"
CMD_RUN = "R"
CMD_SAVE = "s"
CMD_COMMUNICATION = "c"
CMD_FILTER = "f"
BOOT_BANNER = b"App Init"
REPLY_OK = 0

_CRC_TABLE: list[int] = []
for _byte in range(256):
    _crc = _byte
    for _ in range(8):
        _crc = (_crc >> 1) ^ 0x8408 if _crc & 1 else _crc >> 1  # 0x1021 reflected
    _CRC_TABLE.append(_crc)


class BotaFrameError(SensorFrameError):
    """Bytes that are not one gen0 frame (length, header or CRC)."""


class BotaReplyError(SensorFrameError):
    """Text that is not a set-up reply ``r,<error>,<command>,<code>``."""


@dataclass(frozen=True, slots=True)
class BotaFrame:
    status: int
    wrench: tuple[float, float, float, float, float, float]
    timestamp_us: int
    temperature_c: float


def crc16_x25(data: bytes) -> int:
    """CRC-16/X-25 (reflected 0x1021, init and final XOR 0xFFFF): "123456789" → 0x906E."""
    crc = 0xFFFF
    table = _CRC_TABLE
    for byte in data:
        crc = (crc >> 8) ^ table[(crc ^ byte) & 0xFF]
    return crc ^ 0xFFFF


def encode_frame(frame: BotaFrame) -> bytes:
    """The 37-byte frame. Raises ``ValueError`` for fields out of range."""
    try:
        data = DATA.pack(frame.status, *frame.wrench, frame.timestamp_us, frame.temperature_c)
    except (struct.error, OverflowError) as exc:
        raise ValueError(f"Bota frame out of range: {exc}") from None
    return bytes((FRAME_HEADER,)) + data + CRC.pack(crc16_x25(data))


def decode_frame(data: bytes) -> BotaFrame:
    """Parse exactly one frame. Raises ``BotaFrameError``."""
    if len(data) != FRAME_SIZE:
        raise BotaFrameError(f"Bota frame of {len(data)} bytes (expected {FRAME_SIZE})")
    if data[0] != FRAME_HEADER:
        raise BotaFrameError(f"Bota frame header {data[0]:#04x} (expected {FRAME_HEADER:#04x})")
    payload = data[1 : 1 + DATA_SIZE]
    (crc,) = CRC.unpack_from(data, 1 + DATA_SIZE)
    if crc != crc16_x25(payload):
        raise BotaFrameError(f"Bota frame CRC {crc:#06x} does not match {crc16_x25(payload):#06x}")
    status, fx, fy, fz, tx, ty, tz, timestamp_us, temperature_c = DATA.unpack(payload)
    return BotaFrame(status, (fx, fy, fz, tx, ty, tz), timestamp_us, temperature_c)


class FrameParser:
    """Frames from a byte stream, resynchronising after garbage and CRC errors.

    ``feed(data)`` returns the complete frames found; partial input waits for the next call (at most
    one frame's worth is kept). ``crc_errors`` counts header bytes whose frame failed the CRC,
    ``skipped_bytes`` every byte dropped while looking for a frame, ``resyncs`` each run of dropped
    bytes that ended at a valid frame.
    """

    def __init__(self) -> None:
        self._buffer = bytearray()
        self.frames = 0
        self.crc_errors = 0
        self.skipped_bytes = 0
        self.resyncs = 0
        self._skipping = False

    def feed(self, data: bytes) -> list[BotaFrame]:
        buf = self._buffer
        buf += data
        out: list[BotaFrame] = []
        start = 0
        n = len(buf)
        while True:
            header_at = buf.find(FRAME_HEADER, start)
            if header_at < 0:
                self._skip(n - start)
                start = n
                break
            self._skip(header_at - start)
            start = header_at
            if n - start < FRAME_SIZE:
                break
            payload = bytes(buf[start + 1 : start + 1 + DATA_SIZE])
            (crc,) = CRC.unpack_from(buf, start + 1 + DATA_SIZE)
            if crc != crc16_x25(payload):
                self.crc_errors += 1
                self._skip(1)
                start += 1
                continue
            status, fx, fy, fz, tx, ty, tz, stamp_us, temp_c = DATA.unpack(payload)
            out.append(BotaFrame(status, (fx, fy, fz, tx, ty, tz), stamp_us, temp_c))
            self.frames += 1
            if self._skipping:
                self.resyncs += 1
                self._skipping = False
            start += FRAME_SIZE
        del buf[:start]
        return out

    def _skip(self, count: int) -> None:
        if count > 0:
            self.skipped_bytes += count
            self._skipping = True


def encode_command(letter: str, *fields: int) -> bytes:
    """A set-up command line, e.g. ``encode_command("f", 256, 0, 0, 1)`` → ``b"f,256,0,0,1\\n"``."""
    return ",".join([letter, *(str(int(f)) for f in fields)]).encode("ascii") + b"\n"


def reply_for(letter: str, error: int = REPLY_OK, code: int = 0) -> bytes:
    """The sensor's reply line to command ``letter``."""
    return f"r,{error},{letter},{code}\r\n".encode("ascii")


def parse_reply(line: bytes) -> tuple[int, str, int]:
    """``r,<error>,<command>,<code>`` → (error, command letter, code). Raises ``BotaReplyError``."""
    try:
        text = line.decode("ascii").strip()
    except UnicodeDecodeError:
        raise BotaReplyError(f"set-up reply is not ASCII: {line[:40]!r}") from None
    parts = text.split(",")
    if len(parts) != 4 or parts[0] != "r" or len(parts[2]) != 1:
        raise BotaReplyError(f"not a set-up reply: {text[:40]!r}")
    try:
        return int(parts[1]), parts[2], int(parts[3])
    except ValueError:
        raise BotaReplyError(f"not a set-up reply: {text[:40]!r}") from None


def period_s(sinc_length: int) -> float:
    """The output period for ``sinc_length`` (chop, fast and FIR off)."""
    return sinc_length * SINC_PERIOD_S
