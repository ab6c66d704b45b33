"""The open MCAP chunk: message records appended in the control tick, as cheaply as Python allows.

MCAP's own Python writer builds a message record through a dozen calls (~5 µs each message on the
reference machine); here one ``struct.pack`` frames it and the bytes go onto a ``bytearray``. The
records are MCAP's (spec: Message, opcode 0x05; Message Index, 0x07; Chunk, 0x06), byte for byte what
``mcap.records`` writes (tests compare them).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from typing import Final

OP_CHUNK: Final = 0x06
OP_MESSAGE: Final = 0x05
OP_MESSAGE_INDEX: Final = 0x07

MESSAGE_HEADER: Final = struct.Struct("<BQHIQQ")
"""opcode, record length, channel id, sequence, log time, publish time; the data follows."""
MESSAGE_FIELDS_BYTES: Final = 2 + 4 + 8 + 8
RECORD_PREFIX_BYTES: Final = 1 + 8
"""Every MCAP record starts with its opcode (1 byte) and its length (8 bytes)."""


@dataclass
class ClosedChunk:
    """A chunk's uncompressed records and what its Chunk, Message Index and Chunk Index records need.

    ``index``: channel id → flat list of (log time, offset into ``records``) pairs, in order.
    """

    records: bytes | bytearray
    message_start_time: int
    message_end_time: int
    index: dict[int, list[int]] = field(default_factory=dict)

    @property
    def message_count(self) -> int:
        return sum(len(entries) // 2 for entries in self.index.values())


class ChunkBuilder:
    """Appends message records to the open chunk; ``close`` hands it over and opens a new one."""

    def __init__(self) -> None:
        self._records = bytearray()
        self._index: dict[int, list[int]] = {}
        self._start = 0
        self._end = 0
        self.messages = 0

    def add(self, channel_id: int, sequence: int, log_time: int, publish_time: int, data: bytes) -> None:
        """Append one Message record (times in ns; ``sequence`` < 2**32)."""
        records = self._records
        offset = len(records)
        records += MESSAGE_HEADER.pack(
            OP_MESSAGE, MESSAGE_FIELDS_BYTES + len(data), channel_id, sequence, log_time, publish_time
        )
        records += data
        entries = self._index.get(channel_id)
        if entries is None:
            entries = self._index[channel_id] = []
        entries.append(log_time)
        entries.append(offset)
        if self.messages == 0:
            self._start = self._end = log_time
        elif log_time > self._end:
            self._end = log_time
        elif log_time < self._start:
            self._start = log_time
        self.messages += 1

    def close(self) -> ClosedChunk | None:
        """The chunk as it stands (None when it holds no message), and a new empty one opened."""
        if self.messages == 0:
            return None
        # The bytearray itself is handed over (no copy): this builder never touches it again.
        chunk = ClosedChunk(self._records, self._start, self._end, self._index)
        self._records = bytearray()
        self._index = {}
        self.messages = 0
        return chunk


def message_index_record(channel_id: int, entries: list[int]) -> bytes:
    """A Message Index record: ``entries`` is the flat (log time, offset) list of one channel."""
    count = len(entries)
    return struct.pack(f"<BQHI{count}Q", OP_MESSAGE_INDEX, 2 + 4 + 8 * count, channel_id, 8 * count, *entries)


def chunk_record_prefix(
    message_start_time: int,
    message_end_time: int,
    uncompressed_size: int,
    uncompressed_crc: int,
    compression: str,
    data_length: int,
) -> bytes:
    """A Chunk record up to its data (the ``data_length`` compressed bytes that follow it)."""
    name = compression.encode()
    length = 8 + 8 + 8 + 4 + 4 + len(name) + 8 + data_length
    return (
        struct.pack(
            "<BQQQQII",
            OP_CHUNK,
            length,
            message_start_time,
            message_end_time,
            uncompressed_size,
            uncompressed_crc,
            len(name),
        )
        + name
        + struct.pack("<Q", data_length)
    )
