"""A recording gives back what the run held: the tick table bit for bit, the event log, the outcome;
every tick message follows its schema; MCAP's own readers read the file; chunks stay within 1 s."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import orjson
import pytest
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
from recrig import PERIOD_S

from cranifsm.recording import schemas
from cranifsm.recording.reader import iter_messages, load
from cranifsm.recording.tick_message import RECORD_COLUMNS
from cranifsm.results.table import COLUMNS
from cranifsm.runtime.execute import RunResult

pytestmark = pytest.mark.timeout(120)


def _json(value: Any) -> Any:
    """A value as it comes back from JSON (NaN as None)."""
    return orjson.loads(orjson.dumps(value, option=orjson.OPT_SERIALIZE_NUMPY))


def test_record_columns_follow_the_tick_table() -> None:
    assert tuple(RECORD_COLUMNS) == COLUMNS


def test_tick_table_comes_back_bit_for_bit(fault_run: tuple[RunResult, Path]) -> None:
    result, path = fault_run
    recorded = load(path).record.arrays()
    live = result.record.arrays()
    assert recorded.keys() == live.keys()
    assert live["t_s"].size > 4000
    for column in COLUMNS:
        assert np.array_equal(recorded[column], live[column], equal_nan=True), column
    assert np.isnan(live["feed_n"]).any(), "the run should have had NaN forces (sensor_nan)"


def test_event_log_and_outcome_come_back(fault_run: tuple[RunResult, Path]) -> None:
    result, path = fault_run
    recording = load(path)
    live = [(e.event, e.t_s, _json(e.values)) for e in result.record.events]
    assert [(e.event, e.t_s, e.values) for e in recording.record.events] == live
    proc = result.procedure
    assert recording.state == proc.state == "fault"
    assert recording.states_visited == proc.states_visited
    assert [(f.code, f.state, f.t_s, f.detail) for f in recording.faults] == [
        (f.code, f.state, f.t_s, f.detail) for f in proc.faults
    ]
    assert len(recording.faults) >= 2, "a latched fault and a further one"
    assert recording.milling_started_s == proc.milling_started_s
    assert recording.end is not None and recording.end["final_state"] == "fault"
    assert recording.end["ticks"] == live_ticks(result)
    assert not recording.truncated and not recording.extent.truncated


def live_ticks(result: RunResult) -> int:
    return len(result.record.columns["t_s"])


def _matches(schema: dict[str, Any], value: Any) -> bool:
    kinds = schema["type"] if isinstance(schema["type"], list) else [schema["type"]]
    checks = {
        "null": value is None,
        "boolean": isinstance(value, bool),
        "integer": isinstance(value, int) and not isinstance(value, bool),
        "number": isinstance(value, int | float) and not isinstance(value, bool),
        "string": isinstance(value, str),
        "array": isinstance(value, list) and all(_matches(schema["items"], item) for item in value or [])
        if "items" in schema
        else isinstance(value, list),
        "object": isinstance(value, dict),
    }
    return any(checks[k] for k in kinds)


def test_every_tick_message_follows_its_schema(fault_run: tuple[RunResult, Path]) -> None:
    _, path = fault_run
    properties = schemas.TICK_SCHEMA["properties"]
    seen_trip = seen_null_force = seen_hold = False
    stages = set()
    ticks = 0
    for topic, message in iter_messages(path):
        if topic != schemas.TOPIC_TICK:
            continue
        tick = orjson.loads(message.data)
        ticks += 1
        assert tuple(tick) == schemas.TICK_FIELD_NAMES
        for name, value in tick.items():
            assert _matches(properties[name], value), (name, value)
        assert message.log_time == round(tick["t_s"] * 1e9)
        assert message.sequence == tick["tick"]
        seen_trip |= bool(tick["trips"])
        seen_null_force |= tick["feed_n"] is None
        seen_hold |= tick["gate_qd_rad_s"] is None and tick["latched"] is not None
        # No acknowledgement in this run: the gate is latched exactly while a fault is.
        assert tick["gate_mode"] == ("latched" if tick["latched"] is not None else "normal")
        stages.add((tick["state"], tick["stage"]))
    assert ticks > 4000
    assert seen_trip and seen_null_force and seen_hold
    assert {("positioning", "moving"), ("insertion", "descending"), ("engagement", "settling")} <= stages


def test_run_start_metadata_and_versions(fault_run: tuple[RunResult, Path]) -> None:
    result, path = fault_run
    recording = load(path)
    start = recording.start
    assert start["format_version"] == schemas.FORMAT_VERSION
    assert {"cranifsm", "python", "numpy", "mcap"} <= start["versions"].keys()
    assert start["request"]["vref_mm_s"] == 0.2
    assert start["request"]["controller"] == "hybrid"
    assert start["species"] == "dog"
    assert start["period_s"] == PERIOD_S
    assert start["setpoints"]["feed_magnitude_n"] == result.procedure.setpoints.feed_magnitude_n
    meta = recording.metadata
    assert set(meta) == {
        schemas.METADATA_RUN,
        schemas.METADATA_VERSIONS,
        schemas.METADATA_PROFILE,
        schemas.METADATA_HARDWARE,
        schemas.METADATA_SCENARIO,
    }
    assert meta[schemas.METADATA_PROFILE]["toml"] == Path(start["request"]["profile"]).read_text()
    assert "sensor_nan" in meta[schemas.METADATA_SCENARIO]["toml"]
    assert json.loads(meta[schemas.METADATA_SCENARIO]["resolved_json"])["faults"][0]["kind"] == "sensor_nan"


def test_mcap_libraries_seeking_reader_reads_it(fault_run: tuple[RunResult, Path]) -> None:
    result, path = fault_run
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        topics = {c.id: c.topic for c in summary.channels.values()}
        counts = {topics[i]: n for i, n in summary.statistics.channel_message_counts.items()}
        assert counts[schemas.TOPIC_TICK] == live_ticks(result)
        assert counts[schemas.TOPIC_EVENT] == counts[schemas.TOPIC_LOG] == len(result.record.events)
        assert counts[schemas.TOPIC_RUN] == 2
        assert {s.name for s in summary.schemas.values()} == {
            "cranifsm.Run",
            "cranifsm.Tick",
            "cranifsm.Event",
            "foxglove.Log",
        }
        # An indexed time query: the ticks of one second of loop time.
        second = list(
            reader.iter_messages(
                topics=[schemas.TOPIC_TICK], starting_at=10 * 10**9, ending_before=11 * 10**9
            )
        )
        assert len(second) == round(1.0 / PERIOD_S)
        # Chunks hold at most 1 s of loop time (the crash-safety bound).
        spans_s = [(c.message_end_time - c.message_start_time) / 1e9 for c in summary.chunk_indexes]
        assert len(spans_s) > 20
        assert max(spans_s) <= 1.0 - PERIOD_S + 1e-9
        assert all(c.compression == "zstd" for c in summary.chunk_indexes)
        assert sum(1 for _ in reader.iter_metadata()) == 5


def test_stream_reader_checks_the_chunk_crcs(fault_run: tuple[RunResult, Path]) -> None:
    _, path = fault_run
    with open(path, "rb") as f:
        messages = sum(1 for r in StreamReader(f, validate_crcs=True).records if isinstance(r, Message))
    assert messages > 4000


def test_a_nan_is_written_as_null_and_read_back_as_nan(fault_run: tuple[RunResult, Path]) -> None:
    _, path = fault_run
    for topic, message in iter_messages(path):
        if topic == schemas.TOPIC_TICK and b'"feed_n":null' in message.data:
            assert b"NaN" not in message.data  # strict JSON (Foxglove's parser rejects NaN)
            break
    else:
        pytest.fail("no tick with a null feed force")
    assert math.isnan(load(path).record.arrays()["feed_n"][-1])


def test_other_mcap_files_are_not_taken_for_recordings(tmp_path: Path) -> None:
    from cranifsm.recording.errors import NotCranifsmRecordingError

    path = tmp_path / "other.mcap"
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.NONE)
        w.start(profile="ros2", library="test")
        w.finish()
    with pytest.raises(NotCranifsmRecordingError, match="ros2"):
        load(path)


@pytest.mark.parametrize(
    ("data", "reason"),
    [(b"[1, 2]", "a message is not a JSON object"), (b"{not json", "a message is not JSON")],
    ids=["list", "garbage"],
)
def test_a_run_message_that_is_no_json_object_is_corrupt(tmp_path: Path, data: bytes, reason: str) -> None:
    from cranifsm.recording.errors import CorruptRecordingError

    path = tmp_path / "odd.mcap"
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.NONE)
        w.start(profile=schemas.PROFILE, library="test")
        schema_id = w.register_schema("run", schemas.SCHEMA_ENCODING, b"{}")
        channel_id = w.register_channel(schemas.TOPIC_RUN, schemas.MESSAGE_ENCODING, schema_id)
        w.add_message(channel_id, log_time=0, data=data, publish_time=0)
        w.finish()
    with pytest.raises(CorruptRecordingError, match=reason):
        load(path)
