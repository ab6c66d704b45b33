"""A recording cut anywhere (a killed process, a full disk) reads back as far as its last closed
chunk; damage before the end and files that are no recordings are refused with their own error."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from recrig import PERIOD_S

from cranifsm.recording import schemas
from cranifsm.recording.errors import (
    CorruptRecordingError,
    NotCranifsmRecordingError,
    NotMcapError,
    RecordingNotFoundError,
    UnsupportedRecordingError,
)
from cranifsm.recording.reader import load, scan
from cranifsm.recording.writer import Recorder
from cranifsm.reports.report import summary_of
from cranifsm.runtime.execute import RunResult

pytestmark = pytest.mark.timeout(120)


def _chunks(path: Path) -> list[tuple[int, int, list[float]]]:
    """Each chunk as (start offset, end offset, t_s of its ticks), read with mcap's own reader only."""
    data = path.read_bytes()
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    tick_channel = next(c.id for c in summary.channels.values() if c.topic == schemas.TOPIC_TICK)
    out = []
    for index in summary.chunk_indexes:
        start, end = index.chunk_start_offset, index.chunk_start_offset + index.chunk_length
        ticks = [
            r.log_time / 1e9
            for r in _records(data[start:end])
            if isinstance(r, Message) and r.channel_id == tick_channel
        ]
        out.append((start, end, ticks))
    return out


def _records(data: bytes) -> list[object]:
    """The records of a byte range that holds whole records only (mcap's reader raises at its end)."""
    out = []
    records = StreamReader(io.BytesIO(data), skip_magic=True).records
    while True:
        try:
            out.append(next(records))
        except EndOfFile:
            return out


def _cut(source: Path, size: int, target: Path) -> Path:
    target.write_bytes(source.read_bytes()[:size])
    return target


def test_a_file_cut_anywhere_reads_back_to_its_last_whole_chunk(
    short_run: tuple[RunResult, Path], tmp_path: Path
) -> None:
    _, path = short_run
    chunks = _chunks(path)
    assert len(chunks) >= 4  # the start chunk and three of ticks (3 s)
    start_chunk_end = chunks[0][1]
    file_size = path.stat().st_size
    cuts = {file_size - 1, file_size - 8, chunks[-1][1], chunks[-1][1] + 1}
    for start, end, _ in chunks:
        cuts |= {start, start + 1, start + 9, (start + end) // 2, end - 1, end, end + 1}
    cut_path = tmp_path / "cut.mcap"
    checked = 0
    for size in sorted(c for c in cuts if start_chunk_end <= c < file_size):
        recording = load(_cut(path, size, cut_path))
        expected = [t for start, end, ticks in chunks if end <= size for t in ticks]
        got = recording.record.columns["t_s"]
        assert [round(t, 9) for t in got] == [round(t, 9) for t in expected], size
        assert recording.extent.truncated and recording.extent.complete_bytes <= size
        checked += 1
    assert checked > 20


def test_a_cut_file_keeps_its_events_and_is_marked_cut_short(
    short_run: tuple[RunResult, Path], tmp_path: Path
) -> None:
    result, path = short_run
    chunks = _chunks(path)
    cut = _cut(path, chunks[2][1] + 5, tmp_path / "cut.mcap")  # inside the third chunk's message index
    recording = load(cut)
    assert recording.truncated and recording.end is None
    assert [round(t, 9) for t in recording.record.columns["t_s"]] == chunks[1][2] + chunks[2][2]
    assert recording.states_visited[:2] == ["idle", "positioning"]
    assert [e.event for e in recording.record.events][:2] == [e.event for e in result.record.events][:2]


def test_a_cut_recording_is_summarized_as_far_as_it_goes(
    short_run: tuple[RunResult, Path], tmp_path: Path
) -> None:
    _, path = short_run
    cut = _cut(path, _chunks(path)[2][1], tmp_path / "cut.mcap")
    summary = summary_of(load(cut))
    assert summary["recording_truncated"] is True
    assert summary["overruns"] is None and summary["wall_s"] is None and summary["speedup"] is None
    assert summary["ticks"] == 2 * round(1.0 / PERIOD_S)  # two chunks of ticks
    assert summary["final_state"] == "positioning"
    whole = summary_of(load(path))
    assert "recording_truncated" not in whole and whole["overruns"] == 0


def test_a_newer_format_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "future.mcap"
    recorder = Recorder(path, PERIOD_S)
    recorder.start({"format_version": schemas.FORMAT_VERSION + 1}, {})
    recorder.finish({})
    with pytest.raises(UnsupportedRecordingError, match="recording format"):
        load(path)


def test_a_file_cut_before_its_run_start_is_no_recording(
    short_run: tuple[RunResult, Path], tmp_path: Path
) -> None:
    _, path = short_run
    first_chunk_start = _chunks(path)[0][0]
    with pytest.raises(NotCranifsmRecordingError, match="no run start"):
        load(_cut(path, first_chunk_start + 20, tmp_path / "cut.mcap"))


def test_the_scan_finds_the_footer_of_a_whole_file(short_run: tuple[RunResult, Path]) -> None:
    _, path = short_run
    extent = scan(path)
    assert extent.footer and extent.complete_bytes == extent.file_bytes == path.stat().st_size


def test_damage_inside_the_file_is_an_error_not_a_cut(
    short_run: tuple[RunResult, Path], tmp_path: Path
) -> None:
    _, path = short_run
    start, end, _ = _chunks(path)[1]
    data = bytearray(path.read_bytes())
    middle = (start + end) // 2
    data[middle : middle + 16] = bytes(16)  # zeros over compressed tick data
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    with pytest.raises(CorruptRecordingError, match="damaged MCAP record"):
        load(damaged)


def test_missing_and_foreign_files(tmp_path: Path) -> None:
    with pytest.raises(RecordingNotFoundError, match="no such file"):
        load(tmp_path / "none.mcap")
    with pytest.raises(RecordingNotFoundError, match="not a regular file"):
        load(tmp_path)
    text = tmp_path / "notes.mcap"
    text.write_text("hello\n")
    with pytest.raises(NotMcapError, match="no MCAP magic"):
        load(text)
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(NotMcapError):
        load(empty)
