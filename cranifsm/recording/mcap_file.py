"""``McapFile``: an MCAP file written in order, with closed chunks compressed and written by one worker
thread so that the control tick never waits for zstd or the disk.

``start`` writes, synchronously, the magic, the header, the schemas and channels and the metadata
records, and flushes them to the OS. ``submit`` queues a closed chunk (returns at once); the worker
compresses it (zstd, the GIL released), writes the Chunk record and its Message Index records and
flushes the file to the OS: a chunk is on the OS's side a few ms after it was closed. ``finish``
drains the queue and writes the Data End record, the summary section (schemas, channels, statistics,
chunk and metadata indexes, summary offsets) and the footer, then fsyncs and closes the file.

The worker holds the GIL only between its GIL-free calls (a queue get, a few ``struct.pack``): tens of
µs per chunk. Records that are not on the hot path use ``mcap.records``.
"""

from __future__ import annotations

import contextlib
import os
import queue
import struct
import threading
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Final

import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC

from cranifsm.recording.chunk_builder import ClosedChunk, chunk_record_prefix, message_index_record

COMPRESSION: Final = "zstd"
ZSTD_LEVEL: Final = 1
"""zstd level 1: it shrinks the tick JSON five- to sixfold, as well as level 3 does, and faster."""
_STOP: Final = None


class RecordingWriteError(OSError):
    """The worker could not write a chunk (disk full, file gone …): raised by ``finish`` and seen by
    ``McapFile.error`` as soon as it happened."""


@dataclass(frozen=True)
class ChannelSpec:
    topic: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    message_encoding: str


class McapFile:
    """One MCAP file being written; channel ids are 1.. in the order of ``channels``. ``worker`` False
    writes each chunk in ``submit`` itself (for measurements and tests; the recorder uses the thread)."""

    def __init__(self, path: Path, worker: bool = True) -> None:
        self.path = Path(path)
        self._use_worker = worker
        self._file: IO[bytes] = open(self.path, "wb")  # noqa: SIM115 (open until finish)
        self._queue: queue.SimpleQueue[ClosedChunk | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._work, name="cranifsm-recording", daemon=True)
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._message_counts: dict[int, int] = {}
        self._start_time: int | None = None
        self._end_time = 0
        self._compressor = zstandard.ZstdCompressor(level=ZSTD_LEVEL)
        self.error: BaseException | None = None
        """Set by the worker when a write failed; nothing more is written after it."""
        self._finished = False

    # ------------------------------------------------------------------ caller's side
    def start(
        self, profile: str, library: str, channels: Sequence[ChannelSpec], metadata: dict[str, dict[str, str]]
    ) -> dict[str, int]:
        """Write the file's beginning and start the worker; returns topic → channel id."""
        b = RecordBuilder()
        Header(profile=profile, library=library).write(b)
        ids: dict[str, int] = {}
        for number, spec in enumerate(channels, start=1):
            schema = Schema(
                id=number, name=spec.schema_name, encoding=spec.schema_encoding, data=spec.schema_data
            )
            channel = Channel(
                id=number,
                topic=spec.topic,
                message_encoding=spec.message_encoding,
                schema_id=number,
                metadata={},
            )
            schema.write(b)
            channel.write(b)
            self._schemas.append(schema)
            self._channels.append(channel)
            ids[spec.topic] = number
        for name, data in metadata.items():
            before = b.count  # the builder's bytes start right after the magic
            Metadata(name=name, metadata=data).write(b)
            self._metadata_indexes.append(
                MetadataIndex(offset=len(MCAP0_MAGIC) + before, length=b.count - before, name=name)
            )
        try:
            self._file.write(MCAP0_MAGIC + b.end())
            self._file.flush()
        except OSError:
            with contextlib.suppress(OSError):  # closing flushes again, into the same full disk
                self._file.close()
            raise
        if self._use_worker:
            self._thread.start()
        return ids

    def submit(self, chunk: ClosedChunk) -> None:
        """Queue a closed chunk for the worker (returns at once)."""
        if self._use_worker:
            self._queue.put(chunk)
        else:
            self._write_or_keep_error(chunk)

    def finish(self) -> None:
        """Drain the worker, write the summary and footer, fsync and close. Raises
        ``RecordingWriteError`` if any chunk could not be written (the file is closed all the same)."""
        if self._finished:
            return
        self._finished = True
        try:
            if self._thread.is_alive():
                self._queue.put(_STOP)
                self._thread.join()
            if self.error is not None:
                raise RecordingWriteError(f"{self.path}: {self.error}") from self.error
            self._write_summary()
            self._file.flush()
            os.fsync(self._file.fileno())
        finally:
            self._file.close()

    # ------------------------------------------------------------------ worker's side
    def _work(self) -> None:
        while True:
            chunk = self._queue.get()
            if chunk is _STOP:
                return
            self._write_or_keep_error(chunk)

    def _write_or_keep_error(self, chunk: ClosedChunk) -> None:
        if self.error is not None:
            return  # nothing more is written after a failure
        try:
            self._write_chunk(chunk)
        except BaseException as exc:  # reported through .error and finish
            self.error = exc

    def _write_chunk(self, chunk: ClosedChunk) -> None:
        records = chunk.records
        compressed = self._compressor.compress(records)
        crc = zlib.crc32(records)
        start = self._file.tell()
        prefix = chunk_record_prefix(
            chunk.message_start_time, chunk.message_end_time, len(records), crc, COMPRESSION, len(compressed)
        )
        index_records = [
            (channel, message_index_record(channel, entries)) for channel, entries in chunk.index.items()
        ]
        chunk_length = len(prefix) + len(compressed)
        index_offsets: dict[int, int] = {}
        position = start + chunk_length
        for channel, record in index_records:
            index_offsets[channel] = position
            position += len(record)
        self._file.write(prefix)
        self._file.write(compressed)
        self._file.write(b"".join(record for _, record in index_records))
        self._file.flush()
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=chunk.message_start_time,
                message_end_time=chunk.message_end_time,
                chunk_start_offset=start,
                chunk_length=chunk_length,
                message_index_offsets=index_offsets,
                message_index_length=position - start - chunk_length,
                compression=COMPRESSION,
                compressed_size=len(compressed),
                uncompressed_size=len(records),
            )
        )
        for channel, entries in chunk.index.items():
            self._message_counts[channel] = self._message_counts.get(channel, 0) + len(entries) // 2
        if self._start_time is None or chunk.message_start_time < self._start_time:
            self._start_time = chunk.message_start_time
        self._end_time = max(self._end_time, chunk.message_end_time)

    # ------------------------------------------------------------------ the end
    def _write_summary(self) -> None:
        b = RecordBuilder()
        DataEnd(data_section_crc=0).write(b)
        data_end = b.end()
        self._file.write(data_end)
        summary_start = self._file.tell()
        groups: list[tuple[int, int, int]] = []

        def group(opcode: int, records: Sequence[object]) -> None:
            if not records:
                return
            before = b.count
            for record in records:
                record.write(b)  # type: ignore[attr-defined]
            groups.append((opcode, summary_start + before, b.count - before))

        group(Opcode.SCHEMA, self._schemas)
        group(Opcode.CHANNEL, self._channels)
        statistics = Statistics(
            message_count=sum(self._message_counts.values()),
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=0,
            metadata_count=len(self._metadata_indexes),
            chunk_count=len(self._chunk_indexes),
            message_start_time=self._start_time or 0,
            message_end_time=self._end_time,
            channel_message_counts=dict(self._message_counts),
        )
        group(Opcode.STATISTICS, [statistics])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + b.count
        for opcode, group_start, group_length in groups:
            SummaryOffset(group_opcode=opcode, group_start=group_start, group_length=group_length).write(b)
        summary = b.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(
            struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start), crc
        )
        footer = RecordBuilder()
        Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc).write(
            footer
        )
        self._file.write(summary + footer.end() + MCAP0_MAGIC)
