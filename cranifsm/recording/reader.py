"""Reading a recording, complete or cut short (a killed process leaves no summary and no footer).

``scan`` walks the file's record framing (opcode, length) without parsing: it finds where the last
whole record ends. ``iter_messages`` then streams the records up to there with ``mcap``'s
``StreamReader`` (chunks decompressed, CRCs checked), so a file cut inside a chunk yields every message
of its closed chunks and stops cleanly where the cut begins. ``load`` gathers what the report needs:
the run's start and end messages, the event log and the tick table (``RunRecord``).
"""

from __future__ import annotations

import io
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import orjson
import zstandard
from mcap.exceptions import EndOfFile, McapError
from mcap.records import Channel, Header, Message, Metadata
from mcap.stream_reader import StreamReader
from mcap.writer import MCAP0_MAGIC

from cranifsm.recording import schemas
from cranifsm.recording.errors import (
    CorruptRecordingError,
    NotCranifsmRecordingError,
    NotMcapError,
    RecordingNotFoundError,
    UnsupportedRecordingError,
)
from cranifsm.recording.tick_message import record_row
from cranifsm.results.table import RunRecord
from cranifsm.vocabulary import State

OP_FOOTER: Final = 0x02
RECORD_PREFIX: Final = struct.Struct("<BQ")
MAGIC_BYTES: Final = len(MCAP0_MAGIC)


@dataclass(frozen=True)
class Extent:
    """Where a file's readable part ends: ``complete_bytes`` of ``file_bytes`` are whole records
    (with the closing magic when ``footer``). ``truncated``: the file ends before its footer."""

    file_bytes: int
    complete_bytes: int
    footer: bool

    @property
    def truncated(self) -> bool:
        return not self.footer

    @property
    def lost_bytes(self) -> int:
        return self.file_bytes - self.complete_bytes


def _check_file(path: Path) -> None:
    if not path.exists():
        raise RecordingNotFoundError(path, "no such file")
    if not path.is_file():
        raise RecordingNotFoundError(path, "not a regular file")


def scan(path: Path) -> Extent:
    """Walk the record framing of ``path``. Raises ``RecordingNotFoundError``, ``NotMcapError``."""
    _check_file(path)
    with open(path, "rb") as f:
        size = f.seek(0, io.SEEK_END)
        f.seek(0)
        if f.read(MAGIC_BYTES) != MCAP0_MAGIC:
            raise NotMcapError(path, "not an MCAP file (no MCAP magic at its start)")
        position = MAGIC_BYTES
        while position + RECORD_PREFIX.size <= size:
            f.seek(position)
            opcode, length = RECORD_PREFIX.unpack(f.read(RECORD_PREFIX.size))
            end = position + RECORD_PREFIX.size + length
            if end > size:
                break
            if opcode == OP_FOOTER:
                f.seek(end)
                if f.read(MAGIC_BYTES) == MCAP0_MAGIC:
                    return Extent(size, end + MAGIC_BYTES, footer=True)
                break
            position = end
        return Extent(size, position, footer=False)


class _Bounded(io.RawIOBase):
    """A read-only view of the first ``limit`` bytes of a file."""

    def __init__(self, f: io.BufferedReader, limit: int) -> None:
        self._f = f
        self._left = limit

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int:
        view = memoryview(buffer)
        n = min(len(view), self._left)
        if n <= 0:
            return 0
        got = self._f.readinto(view[:n])
        self._left -= got
        return got


@dataclass
class RawRecording:
    """The records of a recording in file order: header, metadata and messages by topic."""

    path: Path
    extent: Extent
    header: Header | None = None
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)


def iter_messages(path: Path, raw: RawRecording | None = None) -> Iterator[tuple[str, Message]]:
    """Every message of ``path`` as (topic, record), in file order, up to the last whole record.

    Fills ``raw`` (header, metadata, extent) as it goes. Raises ``NotMcapError`` and
    ``CorruptRecordingError`` (damage before the file's end); a cut file is no error.
    """
    extent = scan(path)
    raw = raw if raw is not None else RawRecording(path, extent)
    raw.extent = extent
    topics: dict[int, str] = {}
    with open(path, "rb") as f:
        reader = StreamReader(io.BufferedReader(_Bounded(f, extent.complete_bytes)), validate_crcs=True)
        records = reader.records
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except EndOfFile:
                if extent.truncated:
                    return  # the whole records end where the cut begins
                raise CorruptRecordingError(path, "the MCAP records end before the footer") from None
            except (McapError, ValueError, struct.error, zstandard.ZstdError, RuntimeError) as exc:
                raise CorruptRecordingError(
                    path, f"damaged MCAP record: {type(exc).__name__}: {exc}"
                ) from None
            if isinstance(record, Header):
                raw.header = record
                if record.profile != schemas.PROFILE:
                    raise NotCranifsmRecordingError(
                        path,
                        f"MCAP profile {record.profile!r}, not {schemas.PROFILE!r}: not a cranifsm recording",
                    )
            elif isinstance(record, Metadata):
                raw.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Message):
                yield topics.get(record.channel_id, ""), record
            elif isinstance(record, Channel):
                topics[record.id] = record.topic


@dataclass(frozen=True)
class RecordedFault:
    code: str
    state: str
    t_s: float
    detail: str


@dataclass
class Recording:
    """A recording as the report uses it. ``outcome`` fields mirror ``Procedure`` (the summary reads
    ``state``, ``states_visited``, ``faults``, ``milling_started_s`` and ``bone_contact_s``)."""

    path: Path
    extent: Extent
    start: dict[str, Any]
    end: dict[str, Any] | None
    record: RunRecord
    metadata: dict[str, dict[str, str]]
    state: str = State.IDLE.value
    states_visited: list[str] = field(default_factory=lambda: [State.IDLE.value])
    faults: list[RecordedFault] = field(default_factory=list)
    milling_started_s: float | None = None
    bone_contact_s: float | None = None

    @property
    def truncated(self) -> bool:
        """The run's end message is missing: the process was stopped before it finished the recording
        and the ticks after the cut are lost. (A file cut after its end message, in its summary, has
        every message: ``extent.truncated`` alone says that.)"""
        return self.end is None


def _decode(path: Path, message: Message) -> dict[str, Any]:
    try:
        value = orjson.loads(message.data)
    except orjson.JSONDecodeError as exc:
        raise CorruptRecordingError(path, f"a message is not JSON: {exc}") from None
    if not isinstance(value, dict):
        raise CorruptRecordingError(path, "a message is not a JSON object")
    return value


def load(path: Path, on_tick: Callable[[dict[str, Any], dict[str, Any]], None] | None = None) -> Recording:
    """Read a whole recording (a cut one as far as it goes). ``on_tick(start, tick)`` sees every tick
    message with the run's start message.

    Raises ``RecordingNotFoundError``, ``NotMcapError``, ``NotCranifsmRecordingError``,
    ``UnsupportedRecordingError`` and ``CorruptRecordingError``.
    """
    path = Path(path)
    raw = RawRecording(path, Extent(0, 0, False))
    start: dict[str, Any] | None = None
    end: dict[str, Any] | None = None
    record = RunRecord()
    add_row = record.add_row
    events: list[dict[str, Any]] = []
    for topic, message in iter_messages(path, raw):
        if topic == schemas.TOPIC_TICK:
            if start is None:
                break
            tick = _decode(path, message)
            try:
                add_row(record_row(tick))
            except (KeyError, TypeError, ValueError) as exc:
                raise CorruptRecordingError(path, f"a tick message lacks a field or a value: {exc}") from None
            if on_tick is not None:
                on_tick(start, tick)
        elif topic == schemas.TOPIC_EVENT:
            events.append(_decode(path, message))
        elif topic == schemas.TOPIC_RUN:
            run = _decode(path, message)
            if run.get("kind") == schemas.RUN_START:
                start = run
                version = run.get("format_version")
                if not isinstance(version, int) or version > schemas.FORMAT_VERSION:
                    raise UnsupportedRecordingError(
                        path,
                        f"recording format {version!r}; this cranifsm reads up to {schemas.FORMAT_VERSION}",
                    )
            elif run.get("kind") == schemas.RUN_END:
                end = run
    if raw.header is None:
        raise NotCranifsmRecordingError(path, "no MCAP header: not a cranifsm recording")
    if start is None:
        raise NotCranifsmRecordingError(
            path, f"no run start message on {schemas.TOPIC_RUN}: not a cranifsm recording"
        )
    recording = Recording(path, raw.extent, start, end, record, raw.metadata)
    _replay_events(recording, events)
    return recording


def _replay_events(recording: Recording, events: list[dict[str, Any]]) -> None:
    """The procedure's outcome as its events tell it, the way ``Procedure`` itself builds it."""
    for e in events:
        event, values, t_s = e.get("event"), e.get("values") or {}, float(e.get("t_s") or 0.0)
        recording.record.add_event(str(event), t_s, values)
        if event == "state_entered":
            state = values["state"]
            recording.state = state
            recording.states_visited.append(state)
            if state == State.MILLING:
                recording.milling_started_s = t_s
                recording.bone_contact_s = None
        elif event == "bone_contact":
            recording.bone_contact_s = t_s
        elif event == "fault_latched":
            recording.faults.append(RecordedFault(values["code"], values["state"], t_s, values["detail"]))
        elif event == "fault_further":
            recording.faults.append(
                RecordedFault(values["code"], e["procedure_state"], t_s, values["detail"])
            )
