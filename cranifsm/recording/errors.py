"""Why a recording cannot be read. Each ``str()`` is one line that names the file and the reason; the
command line prints it and exits 2 (bad input)."""

from __future__ import annotations

from pathlib import Path

from cranifsm.errors import CranifsmError


class RecordingError(CranifsmError):
    """Base class: ``path`` is the file, ``reason`` why it cannot be used."""

    def __init__(self, path: Path | str, reason: str) -> None:
        self.path = Path(path)
        self.reason = reason
        super().__init__(f"{path}: {reason}")


class RecordingNotFoundError(RecordingError):
    """There is no such file (or it is not a regular file)."""


class NotMcapError(RecordingError):
    """The file does not start with the MCAP magic (or is too short to)."""


class NotCranifsmRecordingError(RecordingError):
    """A valid MCAP file, but not written by cranifsm: another header profile, or no run start."""


class UnsupportedRecordingError(RecordingError):
    """A cranifsm recording of a newer format version than this reader knows."""


class CorruptRecordingError(RecordingError):
    """The file's records are damaged before its end (a bad CRC, a record that does not parse): not a
    truncation, which the reader recovers from."""


class RecordingWriteError(RecordingError):
    """The recording cannot be written from its start (the file cannot be created or take its header:
    a full disk, a read-only mount). Raised before the run's first tick, so nothing has moved."""
