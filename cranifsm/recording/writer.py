"""``Recorder``: writes one run to an MCAP file as it happens (topics and schemas in ``schemas``).

Layout: the magic and header (profile ``cranifsm``), the schemas and channels, the metadata records
(request, versions, profile, hardware profile, scenario), then chunks: the first holds the run's start
message and is closed at once; the next ones hold ticks and events and are closed when
``ChunkPolicy`` says (at most 1 s of loop time, 0.5 s of wall time). ``finish`` adds the run's end
message, MCAP's summary and the footer. A process killed at any point leaves a file whose closed
chunks a reader recovers (``reader``); there is no fsync before ``finish``: a killed process loses
nothing the OS has, a power cut may lose what the OS had not yet written to disk.

In the control tick a tick costs one dict display (``tick_message``), one ``orjson.dumps`` and one
framed append to the open chunk (``chunk_builder``); closing a chunk hands it to ``McapFile``'s worker
thread, which compresses and writes it. Recording must never stop the procedure: a failed write is
logged once (``recording_failed``) and ends the recording; the run goes on.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Final

import orjson

from cranifsm import __version__
from cranifsm.logs import logger
from cranifsm.loop.tick import TickOutcome
from cranifsm.recording import schemas
from cranifsm.recording.chunk_builder import ChunkBuilder
from cranifsm.recording.chunking import ChunkPolicy
from cranifsm.recording.mcap_file import ChannelSpec, McapFile
from cranifsm.recording.tick_message import tick_message

JSON_OPTIONS: Final = orjson.OPT_SERIALIZE_NUMPY
NS_PER_S: Final = 1_000_000_000
UINT32: Final = 1 << 32
LIBRARY: Final = f"cranifsm {__version__}"

ERROR_EVENTS: Final = frozenset({"fault_latched", "fault_further", "fault_after_end"})
WARNING_EVENTS: Final = frozenset({"acknowledge_refused"})


def _json_fallback(value: Any) -> Any:
    """Event values the encoder does not know (enums, paths …) are written as their text."""
    return str(value)


def encode(message: dict[str, Any]) -> bytes:
    """One message as JSON bytes: exact floats (shortest repr), non-finite numbers as null."""
    return orjson.dumps(message, default=_json_fallback, option=JSON_OPTIONS)


def _ns(t_s: float) -> int:
    return max(0, round(t_s * NS_PER_S))


def log_level(event: str) -> int:
    """The ``foxglove.Log`` level of an event."""
    if event in ERROR_EVENTS:
        return schemas.LOG_ERROR
    if event in WARNING_EVENTS:
        return schemas.LOG_WARNING
    return schemas.LOG_INFO


def event_messages(
    t_s: float, event: str, procedure_state: str, values: dict[str, Any]
) -> tuple[bytes, bytes]:
    """An event's ``/cranifsm/event`` message and its ``/cranifsm/log`` line, encoded."""
    log_ns = _ns(t_s)
    message = {"t_s": t_s, "event": event, "procedure_state": procedure_state, "values": values}
    line = {
        "timestamp": {"sec": log_ns // NS_PER_S, "nsec": log_ns % NS_PER_S},
        "level": log_level(event),
        "message": " ".join([event, *(f"{k}={v}" for k, v in values.items())]),
        "name": "cranifsm.procedure",
        "file": "",
        "line": 0,
    }
    return encode(message), encode(line)


class Recorder:
    """Writes one run's recording to ``path`` (created or replaced; the directory must exist).

    Call ``start`` once, then ``tick`` for every tick and ``event`` for every event, then ``finish``
    (also after an error: the file is then complete, with the error in its end message). ``worker``
    False compresses and writes each chunk in the tick that closes it (measurements and tests only).
    """

    def __init__(
        self, path: Path, period_s: float, *, policy: ChunkPolicy | None = None, worker: bool = True
    ) -> None:
        self.path = Path(path)
        self.period_s = period_s
        self.policy = policy or ChunkPolicy()
        self.failed: str | None = None
        """Why the recording stopped early (the failed write's error), None while it is whole."""
        self.chunks_closed = 0
        self.ticks = 0
        self._log = logger("cranifsm.recording")
        self._file = McapFile(self.path, worker=worker)
        self._chunk = ChunkBuilder()
        self._channels: dict[str, int] = {}
        self._tick_channel = 0
        self._event_sequence = 0
        self._finished = False

    def start(self, run_start: dict[str, Any], metadata: dict[str, dict[str, str]]) -> None:
        """Header, channels, metadata and the run's start message, written and flushed to the OS."""
        specs = [
            ChannelSpec(
                topic,
                schema["title"],
                schemas.SCHEMA_ENCODING,
                schemas.schema_bytes(schema),
                schemas.MESSAGE_ENCODING,
            )
            for topic, schema in schemas.SCHEMAS.items()
        ]
        self._channels = self._file.start(schemas.PROFILE, LIBRARY, specs, metadata)
        self._tick_channel = self._channels[schemas.TOPIC_TICK]
        message = {"kind": schemas.RUN_START, "format_version": schemas.FORMAT_VERSION, **run_start}
        self._chunk.add(self._channels[schemas.TOPIC_RUN], 0, 0, time.time_ns(), encode(message))
        self.close_chunk()

    def tick(self, outcome: TickOutcome) -> None:
        """Record one tick's outcome (``tick_message``); close the chunk when due. ``add_tick``'s body
        inlined: this runs in every control tick."""
        if self.failed is not None:
            return
        t_s = outcome.inputs.t_s
        log_ns = round(t_s * NS_PER_S) if t_s > 0.0 else 0  # ``_ns``
        publish_ns = time.time_ns()  # taken before the message is built, as ``add_tick``'s caller did
        data = encode(tick_message(outcome))
        self._chunk.add(self._tick_channel, outcome.tick % UINT32, log_ns, publish_ns, data)
        self.ticks += 1
        if self.policy.due(t_s, self.period_s):
            self.close_chunk()

    def add_tick(self, tick: int, t_s: float, publish_ns: int, data: bytes) -> None:
        """Record one tick's encoded message (``tick``: its index; ``publish_ns``: Unix ns when it was
        taken); close the chunk when due. ``tick`` is this, once encoded: what the recording process
        (``recording.process``) receives."""
        if self.failed is not None:
            return
        self._chunk.add(self._tick_channel, tick % UINT32, _ns(t_s), publish_ns, data)
        self.ticks += 1
        if self.policy.due(t_s, self.period_s):
            self.close_chunk()

    def event(self, t_s: float, event: str, procedure_state: str, values: dict[str, Any]) -> None:
        """Record one event of the run's log, on ``/cranifsm/event`` and as a line on ``/cranifsm/log``."""
        if self.failed is not None:
            return
        message, line = event_messages(t_s, event, procedure_state, values)
        self.add_event(t_s, time.time_ns(), message, line)

    def add_event(self, t_s: float, publish_ns: int, message: bytes, line: bytes) -> None:
        """Record one event's encoded messages (``event_messages``)."""
        if self.failed is not None:
            return
        log_ns = _ns(t_s)
        self._event_sequence += 1
        sequence = self._event_sequence % UINT32
        self._chunk.add(self._channels[schemas.TOPIC_EVENT], sequence, log_ns, publish_ns, message)
        self._chunk.add(self._channels[schemas.TOPIC_LOG], sequence, log_ns, publish_ns, line)

    def close_chunk(self) -> None:
        """Close the open chunk now and hand it to the writer thread (returns at once)."""
        chunk = self._chunk.close()
        self.policy.closed()
        if chunk is None:
            return
        if self._file.error is not None:
            self._fail(self._file.error)
            return
        self._file.submit(chunk)
        self.chunks_closed += 1

    def finish(self, run_end: dict[str, Any]) -> None:
        """Write the run's end message, MCAP's summary and footer; fsync and close the file. Once only;
        a write error is logged (the chunks already written stay readable)."""
        if self._finished:
            return
        self._finished = True
        if self.failed is None:
            message = {"kind": schemas.RUN_END, **run_end}
            self._chunk.add(
                self._channels[schemas.TOPIC_RUN],
                1,
                _ns(run_end.get("t_s", 0.0)),
                time.time_ns(),
                encode(message),
            )
            self.close_chunk()
        try:
            self._file.finish()
        except OSError as exc:
            self._fail(exc)

    def _fail(self, exc: BaseException) -> None:
        if self.failed is None:
            self.failed = f"{type(exc).__name__}: {exc}"
            self._log.error("recording_failed", path=str(self.path), error=self.failed)
